"""Parallel force/position compliance control (thesis §5.5, eq. 5.6-5.10).

Pure functions of arrays (NumPy or ``jax.numpy`` inputs both work). Wrenches are (6,) =
(force N, torque N m); twists (6,) = (linear m/s, angular rad/s); all in one frame (the
caller's, usually the world/base frame). Here lambda is the wrench the tool applies on the
environment, which is what a tared wrist F/T sensor reads (``arm_mechanisms.ft_raw`` minus its
tare): pressing down on a table reads a downward force.

    a_x = K_px (x_d - x) + K_dx (xdot_d - xdot)                       (5.6)
    lambda_hat = G(q) + lambda_e                                       (5.7)
    a_f = K_pf (lambda_d - lambda_hat) + K_df (lambdadot_d - lambdadot_hat)  (5.8)
    pi_cmd = a_x + a_f                                                 (5.9)

``pi_cmd`` is a twist command; a joint-velocity command follows from differential IK and is
integrated by the UR's ``speedj`` (``compliant_step``). The gains are diagonal, so an axis with
``K_px = 0`` is purely force controlled and its force error integrates to zero.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "ComplianceGains",
    "compliance_twist",
    "payload_gravity_wrench",
    "pose_error6",
    "wrench_to_object",
]


class ComplianceGains(NamedTuple):
    """Diagonal gains, each (6,): kp_x 1/s, kd_x 1, kp_f m/(N s) | rad/(N m s), kd_f m/N | rad/(N m)."""

    kp_x: np.ndarray
    kd_x: np.ndarray
    kp_f: np.ndarray
    kd_f: np.ndarray


def skew(p):
    """(3, 3) cross-product matrix [p x]."""
    return np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])


def pose_error6(T_d: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(6,) error x_d - x of two (4, 4) poses: position difference and rotation vector of
    R_d R^T, both in the common frame."""
    dR = T_d[:3, :3] @ T[:3, :3].T
    c = np.clip(0.5 * (np.trace(dR) - 1.0), -1.0, 1.0)
    ang = np.arccos(c)
    w = 0.5 * np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
    s = np.sin(ang)
    rot = w * (ang / s) if s > 1e-9 else w
    return np.concatenate([T_d[:3, 3] - T[:3, 3], rot])


def compliance_twist(gains, x_err, xdot_err, lam_d, lam_hat, lamdot_d, lamdot_hat):
    """Twist command pi_cmd (6,) of the parallel force/position controller, eq. 5.6-5.9.

    Args:
      gains: ``ComplianceGains``.
      x_err: (6,) x_d - x (``pose_error6``); xdot_err: (6,) xdot_d - xdot.
      lam_d, lam_hat: (6,) desired and estimated wrench (eq. 5.7); lamdot_*: their rates.
    """
    a_x = gains.kp_x * x_err + gains.kd_x * xdot_err  # (5.6)
    a_f = gains.kp_f * (lam_d - lam_hat) + gains.kd_f * (lamdot_d - lamdot_hat)  # (5.8)
    return a_x + a_f  # (5.9)


def payload_gravity_wrench(mass: float, com: np.ndarray, R: np.ndarray, g=(0, 0, -9.81)):
    """G(q) of eq. 5.7 for a tare taken with the payload pose ``R`` = I: the change of the
    payload's weight wrench, sensor frame, when the sensor's rotation (world) is ``R`` (3, 3).

    Args: mass kg; com (3,) payload centre of mass in the sensor frame, m.
    Returns (6,): to add to a tared reading so that only contact wrenches remain.
    """
    f0 = mass * np.asarray(g, float)  # weight in the sensor frame at tare (R = I)
    f = R.T @ (mass * np.asarray(g, float))
    df = f - f0  # a tared reading holds -(weight change): add it back
    return np.concatenate([df, np.cross(com, df)])


def wrench_to_object(lam_e: np.ndarray, R_obj: np.ndarray, p_grasp: np.ndarray) -> np.ndarray:
    """Wrench at a point of a grasped object, eq. 5.10.

        lambda_obj = [[R^T, 0], [R^T [p x], R^T]] lambda_e

    Args:
      lam_e: (6,) wrench (force, torque about the sensor origin), sensor frame.
      R_obj: (3, 3) rotation of the object frame relative to the sensor (end-effector) frame.
      p_grasp: (3,) position of the sensor origin relative to the object point, sensor frame
        (with this sign the torque about the object point is tau + p x f).
    Returns:
      (6,) force and torque about the object point, object frame.
    """
    f, tau = lam_e[:3], lam_e[3:]
    return np.concatenate([R_obj.T @ f, R_obj.T @ skew(p_grasp) @ f + R_obj.T @ tau])  # (5.10)
