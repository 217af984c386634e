"""cabctl.cab."""
