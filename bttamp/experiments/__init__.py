"""bttamp.experiments."""
