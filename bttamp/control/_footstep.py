"""Footstep placement: ALIP (thesis eq. 4.1-4.8) and a fixed Raibert-style heuristic.

ALIP state per axis, about the stance contact point, heading frame:

* sagittal: (x_c, L^y) with ``d x_c/dt = L^y/(m h)`` and ``d L^y/dt = m g x_c`` (eq. 4.1);
* lateral: (y_c, -L^x), the same dynamics with ``L^x = -m h v_y`` (thesis: L^x from
  ``-m g y_c``).

This module holds the few ALIP lines the controller needs; ``bttamp.templates`` (issue 4)
owns the template models and the two should be unified once it lands.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

GRAVITY = 9.81


def alip_predict(
    x: jax.Array, ang: jax.Array, dt: jax.Array, mass: float, height: float
) -> tuple[jax.Array, jax.Array]:
    """ALIP flow over ``dt`` seconds (eq. 4.2).

    Args:
      x: CoM position relative to the contact point along the axis, m (any shape).
      ang: angular momentum about the contact point (L^y, or -L^x laterally), kg m^2/s.
      dt: horizon, s.
      mass: robot mass, kg. height: CoM height h, m.
    """
    w = jnp.sqrt(GRAVITY / height)
    c, s = jnp.cosh(w * dt), jnp.sinh(w * dt)
    return c * x + s * ang / (mass * height * w), mass * height * w * s * x + c * ang


def alip_step_offset(
    ang_end: jax.Array, ang_des: jax.Array, period: float, mass: float, height: float
) -> jax.Array:
    """CoM position relative to the next foot at touch-down that reaches ``ang_des``.

    Eq. 4.4-4.5: with momentum kept through contact (eq. 4.3),
    ``L(T_{k+1}^-) = m h w sinh(wT) x_c(T_k^+) + cosh(wT) L(T_k^-)``; solving for
    x_c(T_k^+) gives the placement. The foot goes to ``CoM(T_k^-) - x_c(T_k^+)``.
    """
    w = jnp.sqrt(GRAVITY / height)
    return (ang_des - jnp.cosh(w * period) * ang_end) / (mass * height * w * jnp.sinh(w * period))


def alip_lateral_momentum(width: float, period: float, mass: float, height: float) -> float:
    """Magnitude of the periodic lateral momentum at the end of a step, eq. 4.6."""
    w = (GRAVITY / height) ** 0.5
    s, c = jnp.sinh(w * period), jnp.cosh(w * period)
    return 0.5 * mass * height * width * w * s / (1.0 + c)


def alip_footstep(
    com_rel: jax.Array,
    ang: jax.Array,
    t_left: jax.Array,
    v_des: jax.Array,
    next_stance_sign: jax.Array,
    period: float,
    width: float,
    mass: float,
    height: float,
) -> jax.Array:
    """Next footstep relative to the current stance contact point, heading frame (eq. 4.2-4.6).

    Args:
      com_rel: (2,) CoM minus stance contact point (x, y) in the heading frame, m.
      ang: (2,) angular momentum about the contact point, heading frame (L^x, L^y).
      t_left: time to the end of the current step, s.
      v_des: (2,) commanded velocity (x, y) in the heading frame, m/s.
      next_stance_sign: +1 when the next stance foot is the right one, -1 for the left.
      period: step duration T, s. width: step width W, m.

    Returns:
      (2,) footstep (x, y) relative to the current stance contact point, m.
    """
    state_x = jnp.stack([com_rel[0], com_rel[1]])
    state_l = jnp.stack([ang[1], -ang[0]])
    x_end, l_end = alip_predict(state_x, state_l, t_left, mass, height)
    l_des = mass * height * v_des + jnp.stack(
        [0.0, next_stance_sign * alip_lateral_momentum(width, period, mass, height)]
    )
    return x_end - alip_step_offset(l_end, l_des, period, mass, height)


def heuristic_footstep(
    com_rel: jax.Array,
    com_vel: jax.Array,
    t_left: jax.Array,
    v_des: jax.Array,
    next_stance_sign: jax.Array,
    period: float,
    width: float,
    gain: float,
) -> jax.Array:
    """Raibert-style fixed heuristic: neutral point plus velocity feedback, heading frame.

    ``p = CoM(T) + v T / 2 + k (v - v_des)`` sagittally and ``-/+ W / 2`` laterally, where
    the CoM at the end of the step is extrapolated at constant velocity.
    """
    com_end = com_rel + com_vel * t_left
    lateral = jnp.stack([0.0, -next_stance_sign * 0.5 * width])
    return com_end + com_vel * period / 2 + gain * (com_vel - v_des) + lateral
