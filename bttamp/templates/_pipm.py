"""Prismatic inverted pendulum (PIPM) on a piecewise-linear CoM surface (thesis §3.2.1, eq. 3.2).

With the CoM on the plane h_s = a (x - p_foot^x) + h_apex above the stance foot and no torque about
the CoM (eq. 3.1 with tau = 0), the horizontal dynamics are linear and decoupled per axis:

    x'' = omega^2 (x - p_foot^x),   y'' = omega^2 (y - p_foot^y),   z'' = a x''      (eq. 3.2)

with omega = omega_asym = sqrt(g / h_apex). Per axis, write delta = (CoM - foot) and v = CoM
velocity. The solution is delta(t) = (xi e^{omega t} + eta e^{-omega t}) / 2 with the divergent and
convergent components xi = delta + v/omega, eta = delta - v/omega; the orbital energy
E = v^2 - omega^2 delta^2 = -omega^2 xi eta is conserved (Zhao, Fernandez and Sentis, IJRR 2017).

Two apex notions are used:
- sagittal apex: the CoM passes over the foot (delta = 0), velocity sign(xi) sqrt(E), needs E > 0;
- lateral apex: the velocity vanishes (v = 0), offset sign(xi) sqrt(-E) / omega, needs E < 0.

All functions are elementwise over broadcastable arrays (jit/vmap friendly). Times are in s,
positions in m, velocities in m/s, omega in 1/s.
"""

from typing import NamedTuple

import jax.numpy as jnp

GRAVITY = 9.81  # m/s^2


def pipm_omega(h_apex, g=GRAVITY):
    """omega_asym = sqrt(g / h_apex), 1/s (eq. 3.2). h_apex: CoM height above the foot at apex, m."""
    return jnp.sqrt(g / h_apex)  # eq. 3.2


def surface_height(x_com, p_foot, slope, h_apex):
    """CoM height of the piecewise-linear surface h_s = a (x - p_foot^x) + h_apex (§3.2.1), m.

    Args:
      x_com: sagittal CoM position, m. p_foot: (3,) foot position (x, y, z), m.
      slope: surface slope a, dimensionless. h_apex: CoM height over the foot at apex, m.
    Returns: CoM z in the world (p_foot^z + h_s), m.
    """
    return p_foot[..., 2] + slope * (x_com - p_foot[..., 0]) + h_apex  # §3.2.1 surface


def pipm_acceleration(p_com, p_foot, omega, slope):
    """CoM acceleration of the PIPM (eq. 3.2).

    Args:
      p_com: (..., 3) CoM position, m. p_foot: (..., 3) stance foot position, m.
      omega: omega_asym, 1/s. slope: surface slope a.
    Returns: (..., 3) acceleration, m/s^2.
    """
    w2 = omega**2
    ax = w2 * (p_com[..., 0] - p_foot[..., 0])  # eq. 3.2, row 1
    ay = w2 * (p_com[..., 1] - p_foot[..., 1])  # eq. 3.2, row 2
    return jnp.stack([ax, ay, slope * ax], axis=-1)  # eq. 3.2, row 3: z'' = a omega^2 (x - p)


def pipm_flow(delta, v, omega, t):
    """Closed-form solution of one horizontal axis of eq. 3.2 after time t.

    Args: delta: CoM minus foot, m. v: CoM velocity, m/s. omega: 1/s. t: time, s (may be < 0).
    Returns: (delta(t), v(t)).
    """
    c, s = jnp.cosh(omega * t), jnp.sinh(omega * t)
    return delta * c + v * s / omega, delta * omega * s + v * c  # eq. 3.2 solution


def pipm_flow_3d(p_com, v_com, p_foot, omega, slope, t):
    """Closed-form 3D PIPM motion (eq. 3.2): x, y hyperbolic, z = z0 + a (x(t) - x0).

    Args:
      p_com, v_com: (..., 3) CoM position (m) and velocity (m/s). p_foot: (..., 3) foot, m.
      omega: 1/s. slope: a. t: (...) time, s.
    Returns: (p(t), v(t)), each (..., 3).
    """
    d = p_com[..., :2] - p_foot[..., :2]
    tt = jnp.asarray(t)[..., None]
    dn, vn = pipm_flow(d, v_com[..., :2], jnp.asarray(omega)[..., None], tt)
    z = p_com[..., 2] + slope * (dn[..., 0] - d[..., 0])  # z'' = a x''  (eq. 3.2, row 3)
    vz = v_com[..., 2] + slope * (vn[..., 0] - v_com[..., 0])
    p = jnp.concatenate([p_foot[..., :2] + dn, z[..., None]], axis=-1)
    return p, jnp.concatenate([vn, vz[..., None]], axis=-1)


def divergent_components(delta, v, omega):
    """(xi, eta) = (delta + v/omega, delta - v/omega), m; xi grows as e^{omega t}, eta decays."""
    return delta + v / omega, delta - v / omega


def orbital_energy(delta, v, omega):
    """PIPM orbital energy E = v^2 - omega^2 delta^2, m^2/s^2, conserved by eq. 3.2."""
    return v**2 - (omega * delta) ** 2  # first integral of eq. 3.2


class Apex(NamedTuple):
    """An apex of one PIPM axis reached in forward time."""

    delta: jnp.ndarray  # () CoM minus foot at the apex, m
    v: jnp.ndarray  # () CoM velocity at the apex, m/s
    t: jnp.ndarray  # () time from now to the apex, s (inf when not reached)
    valid: jnp.ndarray  # () bool, apex reached at t >= 0


def _apex(xi, eta, ratio, omega):
    valid = ratio >= 1.0
    safe = jnp.where(valid, ratio, 1.0)
    t = jnp.where(valid, jnp.log(safe) / (2.0 * omega), jnp.inf)
    return valid, t, jnp.sqrt(safe)


def sagittal_apex(delta, v, omega):
    """Next instant the CoM passes over the foot (delta = 0), from the closed form of eq. 3.2.

    delta(t) = 0  <=>  e^{2 omega t} = -eta / xi; the apex velocity is omega xi e^{omega t}
    = sign(xi) sqrt(E). Not reached (valid False, t = inf) when E <= 0 or the apex is past.
    """
    xi, eta = divergent_components(delta, v, omega)
    safe_xi = jnp.where(xi == 0.0, 1.0, xi)
    valid, t, s = _apex(xi, eta, jnp.where(xi == 0.0, -1.0, -eta / safe_xi), omega)
    v_apex = jnp.where(valid, omega * xi * s, 0.0)
    return Apex(jnp.zeros_like(v_apex), v_apex, t, valid)


def lateral_apex(delta, v, omega):
    """Next instant the CoM velocity vanishes (v = 0), from the closed form of eq. 3.2.

    v(t) = 0  <=>  e^{2 omega t} = eta / xi; the apex offset is xi e^{omega t} = sign(xi) sqrt(-E)/omega.
    Not reached (valid False, t = inf) when E >= 0 or the apex is past.
    """
    xi, eta = divergent_components(delta, v, omega)
    safe_xi = jnp.where(xi == 0.0, 1.0, xi)
    valid, t, s = _apex(xi, eta, jnp.where(xi == 0.0, -1.0, eta / safe_xi), omega)
    d_apex = jnp.where(valid, xi * s, 0.0)
    return Apex(d_apex, jnp.zeros_like(d_apex), t, valid)


def time_between_states(delta0, v0, delta1, v1, omega):
    """Time from state 0 to state 1 on the same PIPM trajectory (closed form of eq. 3.2).

    Uses xi(t) = xi0 e^{omega t} or eta(t) = eta0 e^{-omega t}, whichever pair is larger (better
    conditioned). The states must lie on one trajectory (equal orbital energy, same branch).
    Returns (t, valid) with valid False when the needed ratio is not positive.
    """
    xi0, eta0 = divergent_components(delta0, v0, omega)
    xi1, eta1 = divergent_components(delta1, v1, omega)
    use_xi = jnp.abs(xi0 * xi1) >= jnp.abs(eta0 * eta1)
    num = jnp.where(use_xi, xi1, eta0)
    den = jnp.where(use_xi, xi0, eta1)
    ratio = jnp.where(den == 0.0, -1.0, num / jnp.where(den == 0.0, 1.0, den))
    valid = ratio > 0.0
    t = jnp.where(valid, jnp.log(jnp.where(valid, ratio, 1.0)) / omega, jnp.inf)
    return t, valid


def time_to_position(delta0, v0, delta1, omega):
    """First time t >= 0 at which one PIPM axis reaches the offset delta1 (closed form of eq. 3.2).

    With s = e^{omega t}: xi s^2 - 2 delta1 s + eta = 0; the smallest root s >= 1 is taken (stable
    quadratic formula). Returns (t, v_at_arrival, valid); t = inf and valid False when never reached.
    """
    xi, eta = divergent_components(delta0, v0, omega)
    disc = delta1**2 - xi * eta  # = (v at delta1 / omega)^2, by energy conservation
    ok = disc >= 0.0
    sq = jnp.sqrt(jnp.where(ok, disc, 0.0))
    q = delta1 + jnp.where(delta1 >= 0.0, sq, -sq)
    r1 = jnp.where(xi != 0.0, q / jnp.where(xi != 0.0, xi, 1.0), -1.0)
    r2 = jnp.where(q != 0.0, eta / jnp.where(q != 0.0, q, 1.0), -1.0)
    big = jnp.asarray(jnp.inf, dtype=jnp.result_type(r1))
    c1 = jnp.where(ok & (r1 >= 1.0), r1, big)
    c2 = jnp.where(ok & (r2 >= 1.0), r2, big)
    s = jnp.minimum(c1, c2)
    valid = jnp.isfinite(s)
    s_safe = jnp.where(valid, s, 1.0)
    t = jnp.where(valid, jnp.log(s_safe) / omega, jnp.inf)
    v1 = jnp.where(valid, 0.5 * omega * (xi * s_safe - eta / s_safe), 0.0)
    return t, v1, valid
