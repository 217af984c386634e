"""cabctl.core."""
