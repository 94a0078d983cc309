"""bttamp.templates."""
