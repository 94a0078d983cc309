"""bttamp.manipulation."""
