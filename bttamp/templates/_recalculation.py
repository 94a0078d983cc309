"""Position-guard Riemannian recalculation of the next apex (thesis §3.3.5, eq. 3.4).

Eq. 3.4 solved for the apex velocity is the PIPM orbital-energy identity. On the trajectory through
the apex (p_foot, pdot_apex), omega^2 (p - p_foot)^2 = pdot^2 - pdot_apex^2, so the tangent manifold
written in product form, sigma' = pdot_apex^2 (p' - p_foot)^2, satisfies

    pdot_apex^4 - pdot'^2 pdot_apex^2 + omega^2 sigma' = 0,
    pdot_apex^2 = (pdot'^2 +- sqrt(pdot'^4 - 4 omega^2 sigma')) / 2                    (eq. 3.4)

Root choice: the two roots are E = pdot'^2 - omega^2 delta'^2 (the true apex speed squared) and
omega^2 delta'^2; E is the '+' root exactly when pdot'^2 >= 2 omega^2 delta'^2 (the state is
nearer the apex than the line |v| = sqrt(2) omega |delta|), otherwise the '-' root.

Position guard: the contact switch is triggered when the CoM reaches the planned switch position
x_switch (a guard on position). A push moves the CoM to a new tangent manifold of the current
foot; it reaches the guard with a new velocity, and eq. 3.4 about the (unchanged) next foot gives
the next apex. Outcomes are result codes, never NaN:

    RECOVERABLE = 0; SWITCH_NOT_REACHED = 1 (the CoM turns back before the guard);
    NEGATIVE_DISCRIMINANT = 2 (pdot'^4 < 4 omega^2 sigma': no apex on that manifold);
    APEX_NOT_REACHED = 3 (the selected root is negative: the CoM never passes over the next foot).
"""

from typing import NamedTuple

import jax.numpy as jnp

from bttamp.templates._pipm import time_to_position

RECOVERABLE = 0
SWITCH_NOT_REACHED = 1
NEGATIVE_DISCRIMINANT = 2
APEX_NOT_REACHED = 3


def manifold_product_form(delta, v, omega):
    """sigma' = pdot_apex^2 delta^2 = delta^2 (v^2 - omega^2 delta^2) of the state's manifold, m^4/s^2."""
    return delta**2 * (v**2 - (omega * delta) ** 2)  # eq. 3.4's sigma' through (delta, v)


def apex_speed_eq34(v, sigma, omega, root):
    """Apex speed from eq. 3.4 with an explicit root, and a result code.

    Args:
      v: CoM velocity at the recalculation instant, m/s. sigma: tangent manifold sigma', m^4/s^2.
      omega: 1/s. root: +1 or -1, the sign in front of the inner square root.
    Returns: (speed >= 0 in m/s, code) with code RECOVERABLE, NEGATIVE_DISCRIMINANT or
      APEX_NOT_REACHED; speed is 0 when the code is not RECOVERABLE. The '-' root is computed as
      omega^2 sigma' / ('+' root) (same value, no cancellation), and a discriminant within
      32 eps of zero counts as zero (it is an exact square when sigma' comes from the state).
    """
    v2 = jnp.asarray(v) ** 2
    w2s = omega**2 * sigma
    disc = v2**2 - 4.0 * w2s  # eq. 3.4 discriminant
    # rounding tolerance: when sigma' comes from the state, disc is a perfect square (>= 0)
    tol = 32.0 * jnp.finfo(jnp.result_type(disc)).eps * (v2**2 + 4.0 * jnp.abs(w2s))
    ok_disc = disc >= -tol
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    big = 0.5 * (v2 + sq)  # the '+' root of eq. 3.4
    small = jnp.where(big > 0.0, w2s / jnp.where(big > 0.0, big, 1.0), 0.5 * (v2 - sq))  # '-' root
    u = jnp.where(root > 0.0, big, small)  # eq. 3.4 (Vieta form of the '-' root: no cancellation)
    ok_u = u > 0.0
    code = jnp.where(
        ~ok_disc, NEGATIVE_DISCRIMINANT, jnp.where(ok_u, RECOVERABLE, APEX_NOT_REACHED)
    )
    speed = jnp.where(ok_disc & ok_u, jnp.sqrt(jnp.where(ok_u, u, 1.0)), 0.0)
    return speed, code.astype(jnp.int32)


def eq34_root(delta, v, omega):
    """The root of eq. 3.4 that is the true apex speed: +1 if v^2 >= 2 omega^2 delta^2 else -1."""
    return jnp.where(v**2 >= 2.0 * (omega * delta) ** 2, 1.0, -1.0)


class Recalculation(NamedTuple):
    """Result of the position-guard recalculation."""

    p_apex: jnp.ndarray  # () next apex position = next foot, relative to the current foot, m
    v_apex: jnp.ndarray  # () next apex velocity, m/s (0 unless code == RECOVERABLE)
    v_switch: jnp.ndarray  # () CoM velocity at the guard, m/s
    t_switch: jnp.ndarray  # () time from now to the guard, s (inf if not reached)
    code: jnp.ndarray  # () int32 result code (RECOVERABLE, ...)


def recalculate_apex(delta, v, x_switch, step_length, omega):
    """Position-guard recalculation of the next apex after a push (eq. 3.4).

    Args:
      delta: CoM minus current stance foot after the push (sagittal), m.
      v: CoM velocity after the push, m/s.
      x_switch: guard position of the contact switch, relative to the current foot, m.
      step_length: next foot minus current foot, m. omega: omega_asym, 1/s.
    Returns: Recalculation; the CoM is over the next foot (p_apex = step_length) with v_apex.
    """
    t_s, v_s, reached = time_to_position(delta, v, x_switch, omega)
    d_next = x_switch - step_length
    sigma = manifold_product_form(d_next, v_s, omega)
    speed, code = apex_speed_eq34(v_s, sigma, omega, eq34_root(d_next, v_s, omega))
    heading = jnp.where(v_s >= 0.0, 1.0, -1.0)
    toward = d_next * v_s <= 0.0  # the next foot is ahead of the CoM at the guard
    code = jnp.where(reached, jnp.where(toward, code, APEX_NOT_REACHED), SWITCH_NOT_REACHED)
    ok = code == RECOVERABLE
    return Recalculation(
        p_apex=jnp.broadcast_to(step_length, speed.shape).astype(speed.dtype),
        v_apex=jnp.where(ok, heading * speed, 0.0),
        v_switch=v_s,
        t_switch=t_s,
        code=code.astype(jnp.int32),
    )
