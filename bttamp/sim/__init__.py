"""bttamp.sim."""
