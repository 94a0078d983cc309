"""bttamp.synthesis."""
