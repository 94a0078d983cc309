"""Footstep placement for the walking controller: ALIP (thesis eq. 4.1-4.8) and a heuristic.

The ALIP model itself lives in :mod:`bttamp.templates` (``alip_propagate`` eq. 4.2,
``foot_placement`` eq. 4.5, ``lateral_momentum_desired`` eq. 4.6,
``sagittal_momentum_desired``); this module only maps the controller's heading-frame
quantities onto it. ALIP state per axis, about the stance contact point, heading frame:

* sagittal: (x_c, L^y);
* lateral: (y_c, -L^x) (``bttamp.templates.momentum_aligned``), the same dynamics.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from bttamp.templates import (
    LEFT,
    RIGHT,
    alip_propagate,
    foot_placement,
    foot_placement_vz,
    lateral_momentum_desired,
    momentum_aligned,
    sagittal_momentum_desired,
)

__all__ = ["alip_desired_momentum", "alip_footstep", "heuristic_footstep"]


def alip_desired_momentum(
    v_des: jax.Array,
    next_stance_sign: jax.Array,
    period: float,
    width: float,
    mass: float,
    height: float,
    mean_speed: bool = True,
) -> jax.Array:
    """(2,) desired end-of-next-step momentum (L^y, -L^x) in the heading frame.

    Sagittal: the period-one ALIP orbit whose *step-average* speed is ``v_des[0]``
    (``templates.sagittal_momentum_desired``) when ``mean_speed``, else ``m h v`` (the
    end-of-step speed is ``v_des[0]``; the step average is then about 0.9 v for T = 0.35 s).
    Lateral: the eq. 4.6 orbit of step width W plus ``m h v_y``.

    Args:
      next_stance_sign: +1 when the next stance foot is the right one, -1 for the left.
    """
    # eq. 4.6; the step that ends at T_{k+1} stands on the current swing leg.
    stance_next = jnp.where(next_stance_sign > 0, RIGHT, LEFT)
    lx_orbit = lateral_momentum_desired(width, period, stance_next, mass, height)
    if mean_speed:
        ly = sagittal_momentum_desired(v_des[0], period, mass, height)
    else:
        ly = mass * height * v_des[0]
    # (L^x, L^y) with L^x = -m h v_y, then paired with the (x, y) axes.
    l_xy = jnp.stack([lx_orbit - mass * height * v_des[1], ly])
    return momentum_aligned(l_xy)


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
    mean_speed: bool = True,
    v_z: jax.Array | None = None,
) -> jax.Array:
    """Next footstep relative to the current stance contact point, heading frame (eq. 4.2-4.6).

    The CoM state is propagated to the end of the current step (eq. 4.2), the momentum is
    carried through the switch (eq. 4.3) and eq. 4.5 places the foot so that the next step
    ends at the desired momentum of :func:`alip_desired_momentum`.

    Args:
      com_rel: (2,) CoM minus stance contact point (x, y) in the heading frame, m.
      ang: (2,) angular momentum (L^x, L^y) about the contact point, heading frame, kg m^2/s.
      t_left: time to the end of the current step, s.
      v_des: (2,) commanded velocity (x, y) in the heading frame, m/s.
      next_stance_sign: +1 when the next stance foot is the right one, -1 for the left.
      period: step duration T, s. width: step width W, m. mass: kg. height: ALIP h, m.
      v_z: CoM vertical velocity, m/s, standing in for v_z(T_k^-): when given, the momentum
        transfer of eq. 4.7 and the placement of eq. 4.8 (both axes) replace eq. 4.3/4.5.

    Returns:
      (2,) footstep (x, y) relative to the current stance contact point, m.
    """
    x_end, l_end = alip_propagate(com_rel, momentum_aligned(ang), t_left, mass, height)
    l_des = alip_desired_momentum(v_des, next_stance_sign, period, width, mass, height, mean_speed)
    # stance -> foot = (stance -> CoM at the switch) + (CoM -> foot), eq. 4.5 (4.8 with v_z).
    if v_z is None:
        return x_end + foot_placement(l_end, l_des, period, mass, height)
    return x_end + foot_placement_vz(l_end, l_des, period, v_z, x_end, mass, height)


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
