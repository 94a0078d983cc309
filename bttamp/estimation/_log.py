"""A proprioceptive log (IMU, encoders, contact, ground truth) and the filter inputs it gives.

A rollout of any controller (C MuJoCo or MJX) writes a :class:`ProprioLog` at the IMU rate;
:func:`log_inputs` turns it into :class:`RiekfInputs` through the leg kinematics, so every
estimator runs from the same arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.estimation._kinematics import LegChain, legs_kinematics
from bttamp.estimation._riekf import RiekfInputs


class ProprioLog(NamedTuple):
    """Sensor and ground-truth samples at the IMU rate (T rows; NumPy or JAX arrays)."""

    t: np.ndarray  # (T,) s, sample time (end of the interval)
    dt: np.ndarray  # (T,) s, interval the IMU sample covers
    gyro: np.ndarray  # (T, 3) rad/s, measured (noise and bias included), IMU frame
    accel: np.ndarray  # (T, 3) m/s^2, measured specific force, IMU frame
    encoders: np.ndarray  # (T, 2, 7) rad, measured leg angles in LEG_JOINTS order
    contact: np.ndarray  # (T, 2) bool, foot contact flags
    R: np.ndarray  # (T, 3, 3) true IMU orientation, body to world
    v: np.ndarray  # (T, 3) m/s, true IMU velocity, world
    p: np.ndarray  # (T, 3) m, true IMU position, world


def log_inputs(chain: LegChain, log: ProprioLog, encoder_std: float):
    """Filter inputs from a log: leg FK of every sample, with J_c Cov J_c^T (eq. 4.27).

    Args:
      chain: leg chain of the robot.
      log: the log.
      encoder_std: encoder noise the filter assumes, rad (Cov(w^alpha) = std^2 I).

    Returns:
      (RiekfInputs (T, ...) float32, foot Jacobians (T, 2, 3, 7) m/rad).
    """
    q = jnp.asarray(log.encoders, jnp.float32)
    q_cov = jnp.eye(7, dtype=jnp.float32) * encoder_std**2
    pos, rot, cov, jac = jax.jit(jax.vmap(lambda qq: legs_kinematics(chain, qq, q_cov)))(q)
    f = lambda x: jnp.asarray(x, jnp.float32)
    inputs = RiekfInputs(
        dt=f(log.dt),
        gyro=f(log.gyro),
        accel=f(log.accel),
        contact=jnp.asarray(log.contact, bool),
        foot_pos=pos,
        foot_rot=rot,
        foot_cov=cov,
    )
    return inputs, jac
