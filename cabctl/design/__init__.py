"""cabctl.design."""
