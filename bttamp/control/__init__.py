"""bttamp.control."""
