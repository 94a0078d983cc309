"""N-step capturability of the linear inverted pendulum (Koolen et al., IJRR 2012).

Instantaneous capture point (ICP) xi = r + rdot / omega relative to the stance ankle, with a
circular foot of radius r_max (the CoP reach), maximum step length l_max (ankle to ankle), first
step after t_f and later steps every dt_s. The state is N-step capturable iff |xi| <= d_N:

    d_0 = r_max,   d_N = (d_{N-1} - r_max + l_max) e^{-omega dt} + r_max     (Koolen et al. 2012)

(holding the CoP at the foot edge toward the ICP for the step time, stepping l_max toward it).
Unrolled, with b = e^{-omega dt_s} and the first step after t_f:

    d_N = r_max + l_max e^{-omega t_f} (1 - b^N) / (1 - b),    d_inf = r_max + l_max e^{-omega t_f} / (1 - b).

A push that adds Delta v along u moves the ICP by Delta v u / omega, so the largest recoverable
velocity change is the s >= 0 solving |xi + s u / omega| = d_N. The step-length limit is isotropic
(a disc), as in Koolen's model; crossing-leg limits are not modelled.
Units: m, s, m/s, 1/s.
"""

from typing import NamedTuple

import jax.numpy as jnp

from bttamp.templates._stance import stance_sign


class CaptureParams(NamedTuple):
    """Physical limits of the N-step capturability bound."""

    omega: float  # LIP omega = sqrt(g / h), 1/s
    foot_radius: float  # r_max: CoP reach from the ankle, m
    step_length_max: float  # l_max: reachable ankle-to-ankle step, m
    step_time: float  # dt_s: minimum duration of a step, s


def capture_radius(n_steps, params: CaptureParams, first_step_time=None):
    """d_N, the radius of the N-step capture region about the stance ankle, m.

    n_steps: number of steps N >= 0 (jnp.inf for the infinite-step region). first_step_time: time
    until the first step can land, s (default params.step_time).
    """
    t_f = params.step_time if first_step_time is None else first_step_time
    b = jnp.exp(-params.omega * params.step_time)
    geom = (1.0 - jnp.power(b, jnp.asarray(n_steps, dtype=jnp.result_type(b)))) / (1.0 - b)
    return params.foot_radius + params.step_length_max * jnp.exp(-params.omega * t_f) * geom


def max_push_dv(icp, direction, radius, omega):
    """Largest velocity change along `direction` after which the ICP stays within `radius`.

    Args: icp: (..., 2) ICP relative to the stance ankle, m. direction: (..., 2) unit push
      direction. radius: d_N, m. omega: 1/s.
    Returns: (dv m/s, capturable bool); dv = 0 where the unpushed state is not capturable.
    """
    cu = jnp.sum(icp * direction, axis=-1)
    c2 = jnp.sum(icp**2, axis=-1)
    disc = cu**2 - c2 + radius**2
    capturable = c2 <= radius**2
    s = -cu + jnp.sqrt(jnp.maximum(disc, 0.0))
    return jnp.where(capturable, omega * s, 0.0), capturable


def lip_orbit_state(phase, step_time, step_length, step_width, omega, stance):
    """CoM (position, velocity), each (..., 2), relative to the stance foot on the period-one orbit.

    Sagittal x = A sinh(omega (t - T/2)) with x(T) = l/2; lateral y = s d cosh(omega (t - T/2))
    with y(0) = y(T) = s W/2, s = stance_sign(stance); t = phase T, phase in [0, 1].
    """
    tau = omega * (phase * step_time - 0.5 * step_time)
    half = 0.5 * omega * step_time
    a = 0.5 * step_length / jnp.sinh(half)
    d = stance_sign(stance) * 0.5 * step_width / jnp.cosh(half)
    pos = jnp.stack([a * jnp.sinh(tau), d * jnp.cosh(tau)], axis=-1)
    vel = jnp.stack([a * omega * jnp.cosh(tau), d * omega * jnp.sinh(tau)], axis=-1)
    return pos, vel


def capture_envelope(
    phase,
    push_angle,
    n_steps,
    params: CaptureParams,
    gait_step_time,
    step_length,
    step_width,
    stance,
    min_first_step_time=0.0,
):
    """Largest recoverable CoM velocity change by push direction and gait phase, m/s.

    The nominal state is the period-one LIP orbit (lip_orbit_state) at `phase` of a step of
    duration gait_step_time; the first recovery step lands when the current step ends,
    t_f = max((1 - phase) gait_step_time, min_first_step_time); later steps every params.step_time.

    Args: phase: in [0, 1]. push_angle: push direction in the ground plane, rad (0 = +x).
      n_steps: N (jnp.inf allowed). stance: LEFT or RIGHT. Others as named, SI units.
    Returns: (dv, capturable) broadcast over the inputs.
    """
    pos, vel = lip_orbit_state(phase, gait_step_time, step_length, step_width, params.omega, stance)
    icp = pos + vel / params.omega
    t_f = jnp.maximum((1.0 - phase) * gait_step_time, min_first_step_time)
    radius = capture_radius(n_steps, params, first_step_time=t_f)
    u = jnp.stack([jnp.cos(push_angle), jnp.sin(push_angle)], axis=-1)
    return max_push_dv(icp, u, radius, params.omega)
