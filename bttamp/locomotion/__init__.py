"""bttamp.locomotion."""
