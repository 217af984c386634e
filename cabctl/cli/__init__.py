"""cabctl.cli."""
