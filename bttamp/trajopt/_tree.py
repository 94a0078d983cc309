"""The kinematic tree of a compiled MuJoCo model, as plain numpy arrays.

A :class:`KinematicTree` holds what rigid-body dynamics needs from ``mujoco.MjModel``
(body frames, inertias, joints, dof structure, armature, damping, springs, actuator gears),
so that :mod:`bttamp.trajopt._dynamics` can build casadi expressions from it without touching
MuJoCo again. Conventions are MuJoCo's: quaternions (w, x, y, z); a free joint's qvel is the
body-origin linear velocity in the world frame then the angular velocity in the body frame; a
ball joint's qvel is the angular velocity in the child body frame; hinge and slide angles are
measured from ``qpos0`` (the joint's ``ref``).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

__all__ = ["KinematicTree", "tree_from_mujoco", "JOINT_FREE", "JOINT_BALL", "JOINT_SLIDE"]
__all__ += ["JOINT_HINGE"]

JOINT_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
JOINT_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
JOINT_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
JOINT_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)


class KinematicTree(NamedTuple):
    """Arrays of one MuJoCo kinematic tree (world is body 0; a parent precedes its children)."""

    body_names: tuple[str, ...]  # (nbody,)
    body_parent: np.ndarray  # (nbody,) int, parent body id
    body_pos: np.ndarray  # (nbody, 3) m, frame offset in the parent frame
    body_quat: np.ndarray  # (nbody, 4) frame orientation in the parent frame, (w, x, y, z)
    body_ipos: np.ndarray  # (nbody, 3) m, centre of mass in the body frame
    body_iquat: np.ndarray  # (nbody, 4) principal inertia frame in the body frame
    body_mass: np.ndarray  # (nbody,) kg
    body_inertia: np.ndarray  # (nbody, 3) kg m^2, principal moments about the centre of mass
    body_joints: tuple[tuple[int, ...], ...]  # (nbody,) joint ids of each body, in order
    joint_names: tuple[str, ...]  # (njnt,)
    jnt_type: np.ndarray  # (njnt,) int, JOINT_*
    jnt_qposadr: np.ndarray  # (njnt,) int
    jnt_dofadr: np.ndarray  # (njnt,) int
    jnt_pos: np.ndarray  # (njnt, 3) m, anchor in the body frame
    jnt_axis: np.ndarray  # (njnt, 3) unit axis in the body frame
    jnt_range: np.ndarray  # (njnt, 2) rad or m (0, 0 where unlimited)
    jnt_limited: np.ndarray  # (njnt,) bool
    jnt_stiffness: np.ndarray  # (njnt,) N m/rad or N/m
    qpos0: np.ndarray  # (nq,) reference configuration (hinge/slide zero)
    qpos_spring: np.ndarray  # (nq,) spring rest configuration
    dof_parent: np.ndarray  # (nv,) int, parent dof (-1 at the root)
    dof_body: np.ndarray  # (nv,) int
    dof_armature: np.ndarray  # (nv,) kg m^2 or kg, rotor inertia added to M's diagonal
    dof_damping: np.ndarray  # (nv,) N m s/rad, viscous passive force -damping * qvel
    actuator_names: tuple[str, ...]  # (nu,)
    actuator_dof: np.ndarray  # (nu,) int, the dof each (joint-transmission) motor drives
    actuator_gear: np.ndarray  # (nu,) joint torque per unit control
    actuator_ctrlrange: np.ndarray  # (nu, 2) control range (motor torque, N m)
    gravity: np.ndarray  # (3,) m/s^2, world frame

    @property
    def nbody(self) -> int:
        return len(self.body_names)

    @property
    def nq(self) -> int:
        return len(self.qpos0)

    @property
    def nv(self) -> int:
        return len(self.dof_body)

    def body_id(self, name: str) -> int:
        """The id of body ``name``; raises ValueError listing the known bodies."""
        if name not in self.body_names:
            raise ValueError(f"unknown body {name!r}; known bodies: {', '.join(self.body_names)}")
        return self.body_names.index(name)

    def joint_id(self, name: str) -> int:
        """The id of joint ``name``; raises ValueError listing the known joints."""
        if name not in self.joint_names:
            raise ValueError(f"unknown joint {name!r}; known joints: {', '.join(self.joint_names)}")
        return self.joint_names.index(name)


def tree_from_mujoco(m: mujoco.MjModel) -> KinematicTree:
    """Copies the kinematic tree of ``m`` into a :class:`KinematicTree`.

    Raises:
      ValueError: an actuator has a non-joint transmission, or a body precedes its parent
        (neither happens for compiled menagerie models).
    """
    nb = m.nbody
    if np.any(m.body_parentid[1:] >= np.arange(1, nb)):
        raise ValueError("tree_from_mujoco: body order does not put parents first")
    bad = [i for i in range(m.nu) if m.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_JOINT]
    if bad:
        raise ValueError(f"tree_from_mujoco: actuators {bad} do not use a joint transmission")
    name = lambda obj, i: mujoco.mj_id2name(m, obj, i) or f"#{i}"
    joints = tuple(
        tuple(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])) for b in range(nb)
    )
    act_jnt = m.actuator_trnid[:, 0]
    return KinematicTree(
        body_names=tuple(name(mujoco.mjtObj.mjOBJ_BODY, i) for i in range(nb)),
        body_parent=m.body_parentid.copy(),
        body_pos=m.body_pos.copy(),
        body_quat=m.body_quat.copy(),
        body_ipos=m.body_ipos.copy(),
        body_iquat=m.body_iquat.copy(),
        body_mass=m.body_mass.copy(),
        body_inertia=m.body_inertia.copy(),
        body_joints=joints,
        joint_names=tuple(name(mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)),
        jnt_type=m.jnt_type.copy(),
        jnt_qposadr=m.jnt_qposadr.copy(),
        jnt_dofadr=m.jnt_dofadr.copy(),
        jnt_pos=m.jnt_pos.copy(),
        jnt_axis=m.jnt_axis.copy(),
        jnt_range=m.jnt_range.copy(),
        jnt_limited=m.jnt_limited.astype(bool).copy(),
        jnt_stiffness=m.jnt_stiffness.copy(),
        qpos0=m.qpos0.copy(),
        qpos_spring=m.qpos_spring.copy(),
        dof_parent=m.dof_parentid.copy(),
        dof_body=m.dof_bodyid.copy(),
        dof_armature=m.dof_armature.copy(),
        dof_damping=m.dof_damping.copy(),
        actuator_names=tuple(name(mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)),
        actuator_dof=m.jnt_dofadr[act_jnt].copy(),
        actuator_gear=m.actuator_gear[:, 0].copy(),
        actuator_ctrlrange=m.actuator_ctrlrange.copy(),
        gravity=m.opt.gravity.copy(),
    )
