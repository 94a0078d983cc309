"""bttamp.bt."""
