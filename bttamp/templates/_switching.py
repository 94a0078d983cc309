"""One walking step between keyframes: sagittal contact-switch timing and lateral matching (§3.3.1).

Sagittal: the CoM leaves the current keyframe state on the current foot's tangent manifold and must
arrive at the next keyframe state on the next foot's manifold. With a common omega, the manifolds
v^2 = E0 + omega^2 x^2 and v^2 = E1 + omega^2 (x - l)^2 (x relative to the current foot, l the step
length) intersect at the contact switch

    x_switch = (E1 - E0 + omega^2 l^2) / (2 omega^2 l).

t1 (first half, current foot) and t2 (second half, next foot) are then found by numerical
integration of dt = dx / xdot(x) along each manifold, as §3.3.1 describes: a cosine change of
variables removes the square-root singularity of turning points at the ends, then 32-point
Gauss-Legendre. The closed form of _pipm.time_to_position is the independent check.

Lateral: the switch happens at the same instant in both directions, so the lateral CoM is
propagated t1 on the current foot, and the next lateral foot is chosen so that t2 later the
lateral CoM reaches the intended lateral keyframe (eq. 3.3).
"""

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from bttamp.templates._pipm import orbital_energy, pipm_flow

_GL_X, _GL_W = np.polynomial.legendre.leggauss(32)


def segment_time(delta_a, delta_b, energy, omega):
    """Time to travel from delta_a to delta_b on the PIPM manifold of orbital energy `energy`, s.

    t = | integral_{delta_a}^{delta_b} d delta / sqrt(E + omega^2 delta^2) |, by quadrature after
    delta(u) = delta_a + (delta_b - delta_a)(1 - cos(pi u)) / 2, u in [0, 1]. The segment must not
    cross a turning point (see segment_feasible); turning points at the ends are fine.
    """
    dt = jnp.result_type(delta_a, delta_b, energy, float)
    delta_a, delta_b, energy = (jnp.asarray(x, dt) for x in (delta_a, delta_b, energy))
    delta_a, delta_b, energy = jnp.broadcast_arrays(delta_a, delta_b, energy)
    lead = (1,) * delta_a.ndim
    x = 0.5 * (jnp.asarray(_GL_X, dtype=dt).reshape(lead + (-1,)) + 1.0)  # nodes on [0, 1]
    w = 0.5 * jnp.asarray(_GL_W, dtype=dt).reshape(lead + (-1,))
    span = (delta_b - delta_a)[..., None]
    d = delta_a[..., None] + span * 0.5 * (1.0 - jnp.cos(jnp.pi * x))
    jac = jnp.abs(span) * 0.5 * jnp.pi * jnp.sin(jnp.pi * x)
    v2 = energy[..., None] + (omega * d) ** 2
    f = jac / jnp.sqrt(jnp.maximum(v2, jnp.finfo(dt).tiny))
    return jnp.sum(w * f, axis=-1)


def segment_feasible(delta_a, delta_b, energy, omega):
    """True when the CoM can move monotonically from delta_a to delta_b at this orbital energy.

    E > 0: always (the velocity never vanishes). E <= 0: both ends on one side of the foot and
    outside the forbidden band |delta| < sqrt(-E)/omega (E = 0 excludes delta = 0: infinite time).
    """
    r2 = -energy / omega**2
    same_side = delta_a * delta_b > 0.0
    outside = (delta_a**2 >= r2) & (delta_b**2 >= r2)
    return jnp.where(energy > 0.0, True, same_side & outside)


class Switch(NamedTuple):
    """Contact switch of one walking step (sagittal)."""

    x: jnp.ndarray  # () CoM at the switch relative to the current foot, m
    v: jnp.ndarray  # () CoM velocity at the switch, m/s
    t1: jnp.ndarray  # () time from the current keyframe to the switch, s
    t2: jnp.ndarray  # () time from the switch to the next keyframe, s
    feasible: jnp.ndarray  # () bool


def sagittal_switch(delta0, v0, delta1, v1, step_length, omega):
    """Sagittal contact switch and timing (t1, t2) between two keyframe states (§3.3.1).

    Args:
      delta0, v0: current keyframe state relative to the current foot, m and m/s.
      delta1, v1: next keyframe state relative to the next foot, m and m/s.
      step_length: next foot minus current foot, m (nonzero). omega: omega_asym, 1/s.
    Returns: Switch. Infeasible when the manifolds do not meet between the two states, the CoM
      would have to reverse within a half step, or either half never ends (t1, t2 are then 0).
    """
    e0 = orbital_energy(delta0, v0, omega)
    e1 = orbital_energy(delta1, v1, omega)
    w2 = omega**2
    ok_l = step_length != 0.0
    l_safe = jnp.where(ok_l, step_length, 1.0)
    x = (e1 - e0 + w2 * l_safe**2) / (2.0 * w2 * l_safe)  # manifold intersection
    v2 = e0 + w2 * x**2
    d1 = x - delta0
    d2 = delta1 - (x - l_safe)
    heading = jnp.sign(d1)
    same_heading = (heading == jnp.sign(d2)) & (heading != 0.0)
    moving = (v0 * heading >= 0.0) & (v1 * heading >= 0.0)
    feas1 = segment_feasible(delta0, x, e0, omega)
    feas2 = segment_feasible(x - l_safe, delta1, e1, omega)
    feasible = ok_l & (v2 > 0.0) & same_heading & moving & feas1 & feas2
    t1 = jnp.where(feasible, segment_time(delta0, x, e0, omega), 0.0)
    t2 = jnp.where(feasible, segment_time(x - l_safe, delta1, e1, omega), 0.0)
    v = heading * jnp.sqrt(jnp.maximum(v2, 0.0))
    return Switch(x=x, v=v, t1=t1, t2=t2, feasible=feasible)


def lateral_foot_placement(y_switch, v_switch, omega, t2, v_apex=0.0):
    """Next lateral foot so that the lateral velocity is v_apex exactly t2 after the switch (eq. 3.3).

    From v(t2) = (y_s - p) omega sinh(omega t2) + v_s cosh(omega t2) = v_apex:
        p = y_s + (v_s cosh(omega t2) - v_apex) / (omega sinh(omega t2)).
    For v_apex = 0 (lateral apex, definition 3.3.3) the factor is coth(omega t2) =
    (e^{2 omega t2} + 1)/(e^{2 omega t2} - 1): the reciprocal of the factor printed in eq. 3.3, which
    instead brings the CoM over the foot at t2 (lateral_foot_placement_eq33). Positions in the world
    lateral axis, m; velocities m/s; t2 > 0, s.
    """
    c, s = jnp.cosh(omega * t2), jnp.sinh(omega * t2)
    return y_switch + (v_switch * c - v_apex) / (omega * s)  # eq. 3.3 (velocity-matched form)


def lateral_foot_placement_eq33(y_switch, v_switch, omega, t2):
    """Eq. 3.3 as printed: p = y_s + (e^{2 omega t2} - 1) v_s / ((e^{2 omega t2} + 1) omega).

    (e^{2wt} - 1)/(e^{2wt} + 1) = tanh(omega t2); with this foot the lateral CoM is exactly over the
    foot (delta = 0) t2 after the switch, with velocity v_s / cosh(omega t2).
    """
    return y_switch + jnp.tanh(omega * t2) * v_switch / omega  # eq. 3.3


class LateralMatch(NamedTuple):
    """Lateral keyframe matching under the sagittal timing (§3.3.1)."""

    y_switch: jnp.ndarray  # () lateral CoM at the switch, relative to the current foot, m
    v_switch: jnp.ndarray  # () lateral CoM velocity at the switch, m/s
    foot: jnp.ndarray  # () next lateral foot relative to the current foot, m
    delta_next: jnp.ndarray  # () lateral CoM minus next foot at the next keyframe, m
    v_next: jnp.ndarray  # () lateral CoM velocity at the next keyframe, m/s


def lateral_match(delta0, v0, t1, t2, omega, v_apex=0.0):
    """Propagate the lateral CoM t1 to the switch, place the next foot (eq. 3.3), propagate t2.

    Args: delta0, v0: lateral state relative to the current foot at the current keyframe (world
      lateral axis), m and m/s. t1, t2: sagittal timing, s. omega: 1/s. v_apex: intended lateral
      velocity at the next keyframe, m/s.
    """
    y_s, v_s = pipm_flow(delta0, v0, omega, t1)
    foot = lateral_foot_placement(y_s, v_s, omega, t2, v_apex)  # eq. 3.3
    d1, v1 = pipm_flow(y_s - foot, v_s, omega, t2)
    return LateralMatch(y_s, v_s, foot, d1, v1)


def lateral_step(delta0, v0, t1, t2, foot, omega):
    """Lateral state at the next keyframe for a given next foot (relative to the current foot)."""
    y_s, v_s = pipm_flow(delta0, v0, omega, t1)
    d1, v1 = pipm_flow(y_s - foot, v_s, omega, t2)
    return LateralMatch(y_s, v_s, jnp.broadcast_to(foot, y_s.shape), d1, v1)


class PeriodicGait(NamedTuple):
    """Period-one PIPM walking with sagittal apex over the foot and lateral apex at v = 0."""

    step_time: jnp.ndarray  # () t1 + t2, s
    lateral_offset: jnp.ndarray  # () lateral apex distance from the stance foot, m
    lateral_switch_speed: jnp.ndarray  # () |lateral velocity| at the switch, m/s


def periodic_gait(omega, v_apex, step_length, step_width):
    """Steady gait with apex speed v_apex, step length l and foot-to-foot width W (eq. 3.2).

    The switch is at l/2 by symmetry: delta(t) = (v_apex/omega) sinh(omega t) gives
    T = 2 asinh(omega l / (2 v_apex)) / omega; the lateral CoM is at W/2 at each switch, so the
    lateral apex offset is (W/2) / cosh(omega T / 2).
    """
    t_half = jnp.arcsinh(omega * step_length / (2.0 * v_apex)) / omega
    offset = 0.5 * step_width / jnp.cosh(omega * t_half)
    return PeriodicGait(2.0 * t_half, offset, offset * omega * jnp.sinh(omega * t_half))
