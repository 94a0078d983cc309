"""Stance-foot indices shared by keyframes (definition 3.3.2) and ALIP (eq. 4.6)."""

import jax.numpy as jnp

LEFT = 0
RIGHT = 1


def stance_sign(stance):
    """+1 for RIGHT stance (the CoM is to the +y side of the right foot), -1 for LEFT."""
    return jnp.where(jnp.asarray(stance) == RIGHT, 1.0, -1.0)
