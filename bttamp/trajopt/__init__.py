"""bttamp.trajopt."""
