"""Joint-space and Cartesian trajectory generation (thesis §5.5 "Cartesian and Joint Control").

Time scalings s(t) in [0, 1] with their derivatives, limit-respecting durations, and the
paths they time: straight joint segments, SE(3) segments (position linear, rotation along the
geodesic R_0 exp(s log(R_0^T R_1))) and the re-anchoring of a recorded trajectory at new start
and end transforms (Replay Move). NumPy, host side; all times in s, angles in rad, lengths in m.

| scaling | s(t), t in [0, T] | peak s' | peak s'' |
| --- | --- | --- | --- |
| quintic | 10 u^3 - 15 u^4 + 6 u^5, u = t / T | 15 / (8 T) | 10 / (sqrt(3) T^2) |
| trapezoidal | accelerate a, cruise v, decelerate a | v | a |
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "JointTrajectory",
    "CartesianPath",
    "quintic",
    "quintic_duration",
    "trapezoid",
    "trapezoid_duration",
    "joint_trajectory",
    "cartesian_path",
    "reanchor",
    "so3_exp",
    "so3_log",
]

_QUINTIC_V = 15.0 / 8.0  # peak of ds/du
_QUINTIC_A = 10.0 / math.sqrt(3.0)  # peak of |d2s/du2|


def quintic(t, T: float):
    """Minimum-jerk scaling: (s, s', s'') at times ``t`` (any shape) for duration ``T`` > 0."""
    u = np.clip(np.asarray(t, float) / T, 0.0, 1.0)
    s = u**3 * (10 - 15 * u + 6 * u**2)
    ds = 30 * u**2 * (1 - u) ** 2 / T
    dds = 60 * u * (1 - u) * (1 - 2 * u) / T**2
    return s, ds, dds


def quintic_duration(distance, v_max, a_max) -> float:
    """Shortest T with |q'| <= v_max and |q''| <= a_max for a quintic over ``distance``.

    Args: distance, v_max, a_max: (n,) per axis (or scalars); the slowest axis sets T.
    """
    d = np.abs(np.asarray(distance, float))
    t_v = _QUINTIC_V * d / np.asarray(v_max, float)
    t_a = np.sqrt(_QUINTIC_A * d / np.asarray(a_max, float))
    return float(np.max(np.maximum(t_v, t_a), initial=0.0))


def trapezoid_duration(v: float, a: float) -> float:
    """Duration of the unit trapezoidal profile (s from 0 to 1) with peak speed v and accel a;
    a triangle when 1 < v^2 / a."""
    if v * v >= a:  # never reaches v: triangle with peak sqrt(a)
        return 2.0 / math.sqrt(a)
    return 1.0 / v + v / a


def trapezoid(t, v: float, a: float):
    """Unit trapezoidal scaling (s, s', s'') at ``t`` for peak speed v (1/s), accel a (1/s^2)."""
    t = np.asarray(t, float)
    v = min(v, math.sqrt(a))  # triangle
    ta = v / a
    T = 1.0 / v + ta
    tc = np.clip(t, 0.0, T)
    acc = tc < ta
    dec = tc > T - ta
    td = T - tc
    s = np.where(acc, 0.5 * a * tc**2, np.where(dec, 1.0 - 0.5 * a * td**2, v * (tc - 0.5 * ta)))
    ds = np.where(acc, a * tc, np.where(dec, a * td, v))
    dds = np.where(acc, a, np.where(dec, -a, 0.0)) * (t >= 0) * (t <= T)
    return s, ds, dds


class JointTrajectory(NamedTuple):
    """A straight joint-space segment q0 -> q1 timed by a scaling.

    Attributes:
      q0, q1: (n,) start and end, rad.
      duration: s.
      profile: "quintic" or "trapezoid".
      v, a: unit-scaling peak speed (1/s) and accel (1/s^2) of the trapezoid (unused for quintic).
    """

    q0: np.ndarray
    q1: np.ndarray
    duration: float
    profile: str
    v: float = 0.0
    a: float = 0.0

    def sample(self, t):
        """(q, qdot, qddot) at time ``t`` (scalar or (m,)) -> each (..., n)."""
        if self.duration <= 0.0:
            z = np.zeros_like(self.q0)
            return self.q1 + 0 * np.asarray(t, float)[..., None], z, z
        if self.profile == "quintic":
            s, ds, dds = quintic(t, self.duration)
        else:
            s, ds, dds = trapezoid(t, self.v, self.a)
        dq = self.q1 - self.q0
        s, ds, dds = (np.asarray(x)[..., None] for x in (s, ds, dds))
        return self.q0 + s * dq, ds * dq, dds * dq


def joint_trajectory(q0, q1, v_max, a_max, profile: str = "trapezoid") -> JointTrajectory:
    """The fastest synchronised straight segment q0 -> q1 within per-joint limits.

    Every joint follows the same scaling s(t), so the path is the straight line in joint space
    and all joints arrive together; the joint with the largest |dq| / limit sets the speed.

    Args:
      q0, q1: (n,) rad. v_max, a_max: (n,) or scalar, rad/s and rad/s^2.
      profile: "trapezoid" or "quintic".
    """
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    dq = np.abs(q1 - q0)
    if profile == "quintic":
        return JointTrajectory(q0, q1, quintic_duration(dq, v_max, a_max), profile)
    if profile != "trapezoid":
        raise ValueError(f"joint_trajectory: profile {profile!r}; known 'trapezoid', 'quintic'")
    big = dq > 1e-12
    if not np.any(big):
        return JointTrajectory(q0, q1, 0.0, profile, 1.0, 1.0)
    v = float(np.min((np.broadcast_to(v_max, dq.shape) / np.where(big, dq, 1))[big]))
    a = float(np.min((np.broadcast_to(a_max, dq.shape) / np.where(big, dq, 1))[big]))
    return JointTrajectory(q0, q1, trapezoid_duration(v, a), profile, min(v, math.sqrt(a)), a)


def so3_exp(w) -> np.ndarray:
    """(3, 3) rotation exp([w x]) of a rotation vector (3,) (Rodrigues)."""
    w = np.asarray(w, float)
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-9:
        return np.eye(3) + K
    return np.eye(3) + math.sin(th) / th * K + (1 - math.cos(th)) / th**2 * K @ K


def so3_log(R) -> np.ndarray:
    """(3,) rotation vector of a rotation matrix (angle in [0, pi])."""
    c = np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)
    th = math.acos(c)
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return w
    if math.pi - th < 1e-6:  # near pi: axis from the symmetric part
        axis = np.sqrt(np.maximum(0.0, (np.diag(R) + 1.0) / 2.0))
        i = int(np.argmax(axis))
        axis[[j for j in range(3) if j != i]] *= np.sign(R[i, [j for j in range(3) if j != i]])
        return th * axis / np.linalg.norm(axis)
    return w * th / math.sin(th)


def _interp_pose(T0, T1, s):
    """Pose at fraction s of the decoupled SE(3) segment T0 -> T1 (4, 4)."""
    T = np.eye(4)
    T[:3, :3] = T0[:3, :3] @ so3_exp(s * so3_log(T0[:3, :3].T @ T1[:3, :3]))
    T[:3, 3] = T0[:3, 3] + s * (T1[:3, 3] - T0[:3, 3])
    return T


class CartesianPath(NamedTuple):
    """A timed SE(3) trajectory.

    Attributes:
      times: (m,) s, increasing, times[0] = 0.
      poses: (m, 4, 4) world poses.
    """

    times: np.ndarray
    poses: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def cartesian_path(T0, T1, v_max: float, w_max: float, a_max: float, alpha_max: float,
                   dt: float = 0.02) -> CartesianPath:  # fmt: skip
    """A quintic-timed straight SE(3) segment T0 -> T1 sampled every ``dt``.

    Args:
      T0, T1: (4, 4) poses. v_max m/s, w_max rad/s, a_max m/s^2, alpha_max rad/s^2: limits of
        the linear and angular speed and acceleration (the slower of the two sets the time).
    """
    d = np.array([np.linalg.norm(T1[:3, 3] - T0[:3, 3]),
                  np.linalg.norm(so3_log(T0[:3, :3].T @ T1[:3, :3]))])  # fmt: skip
    T = quintic_duration(d, [v_max, w_max], [a_max, alpha_max])
    n = max(2, int(math.ceil(T / dt)) + 1)
    times = np.linspace(0.0, T, n)
    s = quintic(times, T)[0] if T > 0 else np.ones(n)
    return CartesianPath(times, np.stack([_interp_pose(T0, T1, si) for si in s]))


def reanchor(path: CartesianPath, T_start=None, T_end=None) -> CartesianPath:
    """Re-anchors a recorded trajectory at new start and/or end transforms (Replay Move).

    With corrections D_0 = T_start T_0^-1 and D_N = T_end T_N^-1 (identity where not given),
    pose i becomes D(s_i) T_i with D(s) the decoupled SE(3) interpolation D_0 -> D_N and s_i
    the time fraction. So the new path starts at T_start, ends at T_end, and a rigid shift
    (D_0 = D_N) moves the whole recording rigidly (thesis §5.5: "changing the starting T_0,a or
    ending T_N,a transform").
    """
    P = path.poses
    D0 = np.eye(4) if T_start is None else np.asarray(T_start, float) @ np.linalg.inv(P[0])
    DN = np.eye(4) if T_end is None else np.asarray(T_end, float) @ np.linalg.inv(P[-1])
    if T_end is None:
        DN = D0
    if T_start is None:
        D0 = DN
    s = path.times / max(path.duration, 1e-12)
    return CartesianPath(path.times.copy(),
                         np.stack([_interp_pose(D0, DN, si) @ Ti for si, Ti in zip(s, P, strict=True)]))  # fmt: skip
