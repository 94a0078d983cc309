"""Blind search trajectories of the insertion search phase (thesis §5.5, eq. 5.12-5.15).

All return offsets from the search origin p_0 in the hole frame (position m, and for the tilt
a rotation vector rad). Pure functions of arrays: ``numpy`` on the host, ``jax.numpy`` inside
jit (pass ``xp``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["archimedes_steps", "lissajous", "rodrigues", "spiral", "tilt"]


def rodrigues(v, beta, xp=np):
    """Q_rod of eq. 5.13: rotation by ``beta`` rad about the unit axis ``v`` (3,).

        Q = I + sin(beta) [v x] + (1 - cos(beta)) [v x]^2                     (5.13)

    Returns (..., 3, 3) for ``beta`` of shape (...).
    """
    v = xp.asarray(v, dtype=float)
    K = xp.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    b = xp.asarray(beta)[..., None, None]
    return xp.eye(3) + xp.sin(b) * K + (1.0 - xp.cos(b)) * (K @ K)  # (5.13)


def spiral(d_beta, d_r, v_search=(0.0, 0.0, 1.0), beta0=0.0, r0=0.0, xp=np):
    """Planar spiral normal to ``v_search`` (eq. 5.12-5.14), one point per step.

        beta_{i+1} = beta_i + d_beta_i,  r_{i+1} = r_i + d_r_i                 (5.14)
        p_{i+1} = r_{i+1} Q_rod(beta_{i+1}) (I_1 + I_2)                        (5.12)

    With v_search = z the point lies at radius sqrt(2) r_i, angle beta_i + pi/4.

    Args:
      d_beta: (n,) angle steps rad (a scalar is one constant step, broadcast by ``d_r``).
      d_r: (n,) radius steps m.
      v_search: (3,) unit search direction (the spiral's normal).
    Returns:
      (n, 3) points p_1..p_n, m.
    """
    d_beta, d_r = xp.broadcast_arrays(xp.asarray(d_beta, float), xp.asarray(d_r, float))
    beta = beta0 + xp.cumsum(d_beta)  # (5.14)
    r = r0 + xp.cumsum(d_r)  # (5.14)
    i12 = xp.array([1.0, 1.0, 0.0])  # I_1 + I_2
    return r[:, None] * (rodrigues(v_search, beta, xp) @ i12)  # (5.12)


def archimedes_steps(pitch: float, ds: float, r_max: float, r0: float = 0.0):
    """Step sequences (d_beta, d_r) for eq. 5.14 giving an Archimedean spiral of ``pitch`` m per
    turn traced at a constant arc step ``ds`` m, out to radius ``r_max`` m (radii of the points,
    i.e. ``sqrt(2) r_i``). Host only (the length is data dependent).

    The point radius is rho = sqrt(2) r, so rho = pitch beta / (2 pi) needs
    d_r = pitch d_beta / (2 pi sqrt(2)), and an arc step ds needs d_beta = ds / rho
    (to first order, rho >> pitch; at the centre the step is capped to ``ds / pitch`` rad).
    """
    rho, out = float(r0), []
    while rho < r_max:
        db = ds / max(rho, pitch / (2 * np.pi))
        out.append(db)
        rho += pitch * db / (2 * np.pi)
    db = np.array(out)
    return db, pitch * db / (2 * np.pi * np.sqrt(2))


def lissajous(t, eta, sigma, omega, delta, xp=np):
    """Lissajous search, eq. 5.15, per axis: p_i = eta_i t^sigma_i sin(Omega_i t + delta_i).

    Args:
      t: (n,) s; eta, sigma, omega, delta: (k,) per axis (unit scale, time exponent,
        rad/s, rad).
    Returns:
      (n, k) offsets.
    """
    t = xp.asarray(t, float)[:, None]
    return eta * t**sigma * xp.sin(omega * t + delta)  # (5.15)


def tilt(t, angle, omega, xp=np):
    """Tilt search: the plug tilted by ``angle`` rad about a horizontal axis that turns at
    ``omega`` rad/s, so the leading edge sweeps a circle and dips into the hole when over it.

    Returns (n, 3) rotation vectors (rad) about the tip.
    """
    t = xp.asarray(t, float)
    ph = omega * t
    return angle * xp.stack([xp.cos(ph), xp.sin(ph), xp.zeros_like(ph)], axis=-1)
