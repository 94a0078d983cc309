"""Baselines of thesis Fig. 4.2-4.4: IMU dead reckoning and (low-passed) kinematic velocity.

Both are pure JAX scans over a log at the IMU rate. The quaternion EKF baseline is host-side
(filterpy) and lives in ``_qekf.py``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from bttamp.estimation._lie import gamma2, left_jacobian, so3_exp
from bttamp.estimation._riekf import GRAVITY


class Trajectory(NamedTuple):
    """Estimated IMU trajectory, (T, ...) world frame."""

    R: jax.Array  # (T, 3, 3)
    v: jax.Array  # (T, 3) m/s
    p: jax.Array  # (T, 3) m


def dead_reckoning(R0, v0, p0, dt, gyro, accel) -> Trajectory:
    """Strapdown integration of raw IMU samples (no bias, no correction).

    The same exact zero-order-hold integration as the RIEKF mean (eq. 4.21), so any difference
    from the RIEKF is the correction.

    Args:
      R0 (3, 3), v0 (3,) m/s, p0 (3,) m: initial state. dt (T,) s; gyro (T, 3) rad/s;
      accel (T, 3) m/s^2 specific force, IMU frame.
    """
    g = jnp.asarray(GRAVITY, R0.dtype)

    def body(c, u):
        R, v, p = c
        h, w, a = u
        phi = w * h
        v_new = v + R @ (left_jacobian(phi) @ a) * h + g * h
        p_new = p + v * h + R @ (gamma2(phi) @ a) * h**2 + 0.5 * g * h**2
        c = (R @ so3_exp(phi), v_new, p_new)
        return c, c

    _, (R, v, p) = jax.lax.scan(body, (R0, v0, p0), (dt, gyro, accel))
    return Trajectory(R, v, p)


def kinematic_velocity(R, gyro, contact, foot_pos, foot_jac, dq, v_hold=None):
    """World velocity of the IMU from the stance legs: v = -R (omega x h_p + J_c dq).

    Averaged over the feet in contact; with no foot in contact the last value is held.

    Args:
      R: (T, 3, 3) orientation used to rotate into the world (e.g. dead-reckoned).
      gyro: (T, 3) rad/s; contact: (T, 2) bool; foot_pos: (T, 2, 3) m, h_p;
      foot_jac: (T, 2, 3, 7) m/rad, dh_p/dq; dq: (T, 2, 7) rad/s encoder rates.
      v_hold: (3,) m/s before the first contact; zeros if None.

    Returns:
      (T, 3) m/s.
    """
    v_body = -(jnp.cross(gyro[:, None, :], foot_pos) + jnp.einsum("tkij,tkj->tki", foot_jac, dq))
    w = contact.astype(v_body.dtype)
    n = w.sum(-1, keepdims=True)
    v_mean = jnp.einsum("tk,tki->ti", w, v_body) / jnp.maximum(n, 1.0)
    v_world = jnp.einsum("tij,tj->ti", R, v_mean)

    def hold(last, u):
        v, any_contact = u
        out = jnp.where(any_contact, v, last)
        return out, out

    v0 = jnp.zeros(3, v_world.dtype) if v_hold is None else v_hold
    _, v = jax.lax.scan(hold, v0, (v_world, n[:, 0] > 0))
    return v


def low_pass(x, dt, tau):
    """First-order low-pass y' = (x - y) / tau, discretised y += dt/(tau+dt) (x - y); y_0 = x_0.

    Args:
      x: (T, ...) signal; dt: (T,) s; tau: time constant, s (0 passes x through).
    """

    def body(y, u):
        xi, h = u
        y = y + h / (tau + h) * (xi - y)
        return y, y

    _, y = jax.lax.scan(body, x[0], (x, dt))
    return y


def integrate_position(p0, v, dt):
    """Dead-reckoned position p_k = p_{k-1} + v_k dt_k, (T, 3) m."""
    return p0 + jnp.cumsum(v * dt[:, None], axis=0)


def finite_difference(q, dt):
    """Backward difference of encoder angles (T, ...) -> (T, ...) rad/s (first row zero)."""
    dq = (q[1:] - q[:-1]) / dt[1:].reshape(-1, *([1] * (q.ndim - 1)))
    return jnp.concatenate([jnp.zeros_like(q[:1]), dq])
