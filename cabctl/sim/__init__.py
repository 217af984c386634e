"""cabctl.sim."""
