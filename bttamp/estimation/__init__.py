"""bttamp.estimation."""
