"""Host forward and differential inverse kinematics of the UR10e flange (MuJoCo + mink).

The kinematic model is the scene's arm alone (``ArmSceneConfig(tools=False, task=False)``):
the same bodies, joints and flange sites as the full scene, without free bodies, so q is (6,).
The controlled frame is the quick-change ``tool_coupling`` site; a tool's TCP is a fixed
transform from it (``ArmScene.tcp_offset``). IK is mink's QP differential IK (daqp) with the
joint limits as constraints, iterated to convergence, restarted from a few seeds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from bttamp.sim import arm_constants as K
from bttamp.sim.arm import ArmSceneConfig, build_arm_spec

__all__ = ["ArmKinematics", "IKResult", "pose_error", "se3"]

_SEEDS = (
    K.HOME_Q,
    np.array([-1.5708, -1.2, 2.0, -2.4, -1.5708, 0.0]),
    np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]),
    np.array([1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]),
    np.array([-0.7, -1.9, 2.2, -1.9, -1.5708, 0.0]),
)


_TOL = (1e-4, math.radians(0.05))  # (m, rad) default IK acceptance


class IKResult(NamedTuple):
    """Outcome of ``ArmKinematics.ik``.

    Attributes:
      q: (6,) joint angles, rad (the best found, also when not ok).
      ok: residual within tolerance.
      pos_err: m, rot_err: rad, residual of the best solution.
      reason: why not ok ("" when ok).
    """

    q: np.ndarray
    ok: bool
    pos_err: float
    rot_err: float
    reason: str = ""


def se3(pos, R) -> np.ndarray:
    """(4, 4) homogeneous transform from (3,) position and (3, 3) rotation."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, pos
    return T


def pose_error(T: np.ndarray, T_ref: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation angle rad) of ``T`` against ``T_ref``."""
    dR = T_ref[:3, :3].T @ T[:3, :3]
    ang = math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(dR) - 1.0))))
    return float(np.linalg.norm(T[:3, 3] - T_ref[:3, 3])), ang


class ArmKinematics:
    """FK, Jacobians and IK of the flange coupling frame (base = world frame).

    Args:
      tol: (m, rad) IK acceptance tolerance.
      max_iters: differential IK iterations per seed.
    """

    def __init__(self, tol=_TOL, max_iters: int = 200):
        import mink  # the host IK only (JAX users of this package need not install it)

        self._mink = mink
        spec = build_arm_spec(ArmSceneConfig(tools=False, task=False))
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.site = self.model.site(K.COUPLING_SITE).id
        self.lower = self.model.jnt_range[:6, 0].copy()
        self.upper = self.model.jnt_range[:6, 1].copy()
        self.tol, self.max_iters = tol, max_iters
        self._cfg = mink.Configuration(self.model)
        self._task = mink.FrameTask(K.COUPLING_SITE, "site", position_cost=1.0,
                                    orientation_cost=0.3, lm_damping=1e-6)  # fmt: skip
        self._limits = [mink.ConfigurationLimit(self.model)]

    def fk(self, q: np.ndarray, site: int | None = None) -> np.ndarray:
        """(4, 4) world pose of the coupling site (or ``site``) at joint angles (6,) rad."""
        self.data.qpos[:6] = q
        mujoco.mj_kinematics(self.model, self.data)
        s = self.site if site is None else site
        return se3(self.data.site_xpos[s].copy(), self.data.site_xmat[s].reshape(3, 3).copy())

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, 6) geometric Jacobian [linear; angular] of the coupling site, world frame."""
        self.data.qpos[:6] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        jp, jr = np.zeros((3, 6)), np.zeros((3, 6))
        mujoco.mj_jacSite(self.model, self.data, jp, jr, self.site)
        return np.vstack([jp, jr])

    def within_limits(self, q) -> bool:
        return bool(np.all(q >= self.lower - 1e-9) and np.all(q <= self.upper + 1e-9))

    def ik(self, T_target: np.ndarray, q0: np.ndarray | None = None) -> IKResult:
        """Joint angles putting the coupling site at ``T_target`` (4, 4), world frame.

        Tries ``q0`` (default home) first, then fixed seeds; returns the first solution within
        ``tol``, else the best residual with ``ok=False`` and the reason (never raises for an
        unreachable pose).
        """
        T_target = np.asarray(T_target, float)
        mink = self._mink
        target = mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(T_target[:3, :3]), T_target[:3, 3]
        )
        self._task.set_target(target)
        seeds = ([np.asarray(q0, float)] if q0 is not None else []) + list(_SEEDS)
        best = None
        for seed in seeds:
            q, dp, da = self._solve(np.clip(seed, self.lower, self.upper), T_target)
            if best is None or dp + 0.1 * da < best[1] + 0.1 * best[2]:
                best = (q, dp, da)
            if dp <= self.tol[0] and da <= self.tol[1]:
                return IKResult(q, True, dp, da)
        q, dp, da = best
        return IKResult(q, False, dp, da, f"pose unreachable: best residual {dp * 1e3:.1f} mm, "
                        f"{math.degrees(da):.2f} deg after {len(seeds)} seeds")  # fmt: skip

    def _solve(self, q, T_target):
        cfg = self._cfg
        cfg.update(q)
        for _ in range(self.max_iters):
            v = self._mink.solve_ik(
                cfg, [self._task], 1.0, "daqp", damping=1e-4, limits=self._limits
            )
            cfg.integrate_inplace(v, 1.0)
            dp, da = pose_error(self.fk(cfg.q), T_target)
            if dp <= 0.1 * self.tol[0] and da <= 0.1 * self.tol[1]:
                break
            if np.linalg.norm(v) < 1e-10:
                break
        q = cfg.q.copy()
        return (q, *pose_error(self.fk(q), T_target))
