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
    alip_omega,
    alip_propagate,
    foot_placement,
    foot_placement_vz,
    lateral_momentum_desired,
    momentum_aligned,
    sagittal_momentum_desired,
)

__all__ = [
    "alip_desired_momentum",
    "alip_first_step_time",
    "alip_footstep",
    "alip_footstep_curve",
    "alip_step_time",
    "heuristic_footstep",
]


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


def alip_first_step_time(
    offset: jax.Array, width: float, period: float, height: float
) -> jax.Array:
    """() duration of the first step from standing (s) that ends on the lateral ALIP orbit.

    Standing still with the CoM ``offset`` (m, > 0) to the side of the stance foot, the
    lateral momentum grows as ``L(t) = m h w sinh(w t) offset`` (eq. 4.2 from L = 0); the
    eq. 4.6 orbit of step width W and period T ends each step at
    ``|L^d| = (1/2) m h W w tanh(w T / 2)``. The two meet at
    ``t_1 = asinh(W tanh(w T / 2) / (2 offset)) / w``: a longer first step leaves more lateral
    momentum than the orbit holds, which the next footstep must take out (a crossing step,
    clipped at ``min_width``). Cassie's home stance (offset 0.144 m, W 0.2 m, T 0.42 s,
    h 0.85 m) gives 0.12 s = 0.29 T.
    """
    w = alip_omega(height)
    return jnp.arcsinh(width * jnp.tanh(w * period / 2) / (2 * offset)) / w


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
    return _footstep_from_switch_state(
        x_end, l_end, v_des, next_stance_sign, period, width, mass, height, mean_speed, v_z
    )


def _footstep_from_switch_state(
    x_end, l_end, v_des, next_stance_sign, period, width, mass, height, mean_speed, v_z
):
    """(2,) footstep relative to the stance contact point from the ALIP state at the switch
    (``x_end`` (2,) m, ``l_end`` (2,) per-axis momenta): affine in (x_end, l_end) per axis."""
    l_des = alip_desired_momentum(v_des, next_stance_sign, period, width, mass, height, mean_speed)
    # stance -> foot = (stance -> CoM at the switch) + (CoM -> foot), eq. 4.5 (4.8 with v_z).
    if v_z is None:
        return x_end + foot_placement(l_end, l_des, period, mass, height)
    return x_end + foot_placement_vz(l_end, l_des, period, v_z, x_end, mass, height)


def alip_footstep_curve(
    com_rel: jax.Array,
    ang: jax.Array,
    v_des: jax.Array,
    next_stance_sign: jax.Array,
    period: float,
    width: float,
    mass: float,
    height: float,
    mean_speed: bool = True,
    v_z: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The ALIP footstep of :func:`alip_footstep` as a function of the time left, closed form.

    With ``z = exp(w t_left)`` (``w = sqrt(g / h)``) the footstep of each axis is

        p(z) = a z + b / z + c,

    because the state at the switch is ``x(t) = A z + B / z``, ``L(t) = m h w (A z - B / z)``
    (eq. 4.2; ``A, B = (x_c +- L / (m h w)) / 2``, the divergent and convergent components)
    and eq. 4.5 / 4.8 are affine in ``(x(t), L(t))`` per axis: ``p = alpha x + beta L + c``,
    so ``a = (alpha + beta m h w) A`` and ``b = (alpha - beta m h w) B``. ``alpha, beta`` are
    read off the footstep law itself (a JVP: exact, the law is affine), so the curve is the
    one :func:`alip_footstep` evaluates, whichever of eq. 4.5 / 4.8 it uses.

    Args: as :func:`alip_footstep` without ``t_left``.

    Returns:
      (a, b, c), each (2,) per axis (x, y) of the heading frame, m.
    """
    law = lambda x, l: _footstep_from_switch_state(  # noqa: E731
        x, l, v_des, next_stance_sign, period, width, mass, height, mean_speed, v_z
    )
    zero, one = jnp.zeros(2), jnp.ones(2)
    c = law(zero, zero)
    alpha = jax.jvp(lambda x: law(x, zero), (zero,), (one,))[1]  # elementwise per axis
    beta = jax.jvp(lambda l: law(zero, l), (zero,), (one,))[1]
    mhw = mass * height * alip_omega(height)
    lp = momentum_aligned(ang)
    big_a = 0.5 * (com_rel + lp / mhw)
    big_b = 0.5 * (com_rel - lp / mhw)
    return (alpha + beta * mhw) * big_a, (alpha - beta * mhw) * big_b, c


def alip_step_time(
    curve: tuple[jax.Array, jax.Array, jax.Array],
    t_left: jax.Array,
    t_min: float,
    lo: jax.Array,
    hi: jax.Array,
    height: float,
    tol: float = 0.0,
) -> jax.Array:
    """Step-timing adaptation: the time left to touch-down that keeps the footstep reachable.

    The footstep of the current step, ``p(t) = a e^{w t} + b e^{-w t} + c`` per axis
    (:func:`alip_footstep_curve`), must lie in ``[lo, hi]`` (the reachable range of the swing
    leg about the stance foot). When ``p(t_left)`` is outside it by more than ``tol``, the step
    ends sooner: the returned time is the largest ``t`` in ``[t_min, t_left]`` with
    ``p(t) in [lo, hi]`` (the last crossing of a bound going back from ``t_left``: a root of
    ``a z^2 + (c - q) z + b = 0``, ``q = lo`` or ``hi``, ``z = e^{w t}``); when there is none,
    the ``t`` of that interval closest to reachable (an end or the stationary point
    ``z = sqrt(b / a)``). Otherwise ``t_left`` (the timing is left alone), also when
    ``t_left <= t_min``. Only shortens.

    The idea is the DCM / ALIP step-timing adaptation of Khadiv et al. ("Walking control based
    on step timing adaptation", IEEE T-RO 2020: the step time as a decision variable through
    ``tau = e^{w T}``, the footstep linear in it for the DCM) and of Gibson, Dosunmu-Ogunbanwo
    and Grizzle (ALIP step-time / foot placement adaptation, 2022); here the end-of-next-step
    momentum target of eq. 4.5 / 4.8 adds the convergent term ``b / z``, so the bound is a
    quadratic in ``z`` instead of linear, solved in closed form.

    Args:
      curve: (a, b, c), each (k,), from :func:`alip_footstep_curve` (one or both axes).
      t_left: () nominal time left in the step, s.
      t_min: () shortest time left the adaptation may choose, s.
      lo, hi: (k,) reachable footstep range per axis, m (lo < hi).
      height: ALIP h, m (w = sqrt(g / h)).
      tol: violation of ``[lo, hi]`` at ``t_left`` below which the timing is kept, m.

    Returns:
      (k,) time left per axis, s, in ``[min(t_min, t_left), t_left]``.
    """
    a, b, c = curve
    w = alip_omega(height)
    t_left = jnp.asarray(t_left, a.dtype)
    z_nom = jnp.broadcast_to(jnp.exp(w * t_left), a.shape)
    z_min = jnp.broadcast_to(jnp.exp(w * jnp.minimum(t_min, t_left)), a.shape)
    p = lambda z: a * z + b / z + c  # noqa: E731
    violation = lambda z: jnp.maximum(p(z) - hi, 0.0) + jnp.maximum(lo - p(z), 0.0)  # noqa: E731

    def roots(q):  # a z^2 + (c - q) z + b = 0, the stable form of the quadratic formula
        k = c - q
        disc = k * k - 4.0 * a * b
        sq = jnp.sqrt(jnp.maximum(disc, 0.0))
        u = -0.5 * (k + jnp.where(k >= 0, sq, -sq))
        tiny = 1e-12
        r1 = jnp.where(jnp.abs(a) > tiny, u / jnp.where(jnp.abs(a) > tiny, a, 1.0), jnp.nan)
        r2 = jnp.where(jnp.abs(u) > tiny, b / jnp.where(jnp.abs(u) > tiny, u, 1.0), jnp.nan)
        real = disc >= 0
        return jnp.where(real, r1, jnp.nan), jnp.where(real, r2, jnp.nan)

    cands = jnp.stack([*roots(lo), *roots(hi)])  # (4, k)
    ok = jnp.isfinite(cands) & (cands >= z_min) & (cands <= z_nom)
    z_root = jnp.max(jnp.where(ok, cands, -jnp.inf), axis=0)
    has_root = jnp.any(ok, axis=0)
    # No crossing in [z_min, z_nom]: the whole interval is out of range on one side; take the
    # point of least violation (ends, or the stationary point of p where a b > 0).
    z_star = jnp.sqrt(jnp.where(a * b > 0, b / jnp.where(a * b > 0, a, 1.0), 1.0))
    z_star = jnp.clip(z_star, z_min, z_nom)
    ends = jnp.stack([z_nom, z_star, z_min])  # ties keep the later touch-down
    best = jnp.take_along_axis(ends, jnp.argmin(violation(ends), axis=0)[None], axis=0)[0]
    z_new = jnp.where(has_root, z_root, best)
    adapt = (violation(z_nom) > tol) & (t_left > t_min)
    return jnp.where(adapt, jnp.log(jnp.clip(z_new, z_min, z_nom)) / w, t_left)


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
