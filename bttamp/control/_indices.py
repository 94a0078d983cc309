"""Static index tables of the menagerie Cassie that the controllers look up by name.

Built once on the host from a ``mujoco.MjModel``; every field is a NumPy array so the
tables are constants inside ``jax.jit``. Leg index 0 is the left leg, 1 the right leg.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from bttamp.sim import cassie_constants as names

_MOTOR_JOINTS = ("hip-roll", "hip-yaw", "hip-pitch", "knee", "foot")


class CassieIndices(NamedTuple):
    """Ids and constants of the Cassie model used by the walking controllers.

    Shapes are given per field; ``2`` is the leg axis (left, right).
    """

    nv: int
    pelvis_body: int
    mass: float  # total mass, kg
    motor_dof: np.ndarray  # (2, 5) int: dof of hip roll, yaw, pitch, knee, foot per leg
    motor_qpos: np.ndarray  # (2, 5) int: qpos address of the same joints
    motor_act: np.ndarray  # (2, 5) int: actuator id driving each of those joints
    spring_dof: np.ndarray  # (2, 2) int: shin and heel-spring dofs per leg
    spring_qpos: np.ndarray  # (2, 2) int: their qpos addresses
    spring_stiffness: np.ndarray  # (2, 2) N m/rad
    spring_ref: np.ndarray  # (2, 2) spring rest angles, rad
    hip_body: np.ndarray  # (2,) int: hip-pitch bodies (their origin is the leg's hip point)
    foot_body: np.ndarray  # (2,) int
    foot_geom: np.ndarray  # (2,) int: the foot capsule colliders
    foot_point: np.ndarray  # (2, 3): capsule centre in the foot frame, m
    foot_axis: np.ndarray  # (2, 3): capsule axis (heel to toe) in the foot frame, unit
    foot_radius: float  # capsule radius, m
    eq_body: np.ndarray  # (4, 2) int: bodies of the 4 connect equalities
    eq_planar_joint: np.ndarray  # (4,) int: hinge whose axis is the loop's redundant row, or -1
    rod_dof: np.ndarray  # (2,) int: first dof of each achilles-rod ball joint
    follower_dof: np.ndarray  # (12,) int: tarsus, rod (3), foot-crank, plantar-rod dofs
    rod_axis: np.ndarray  # (2, 3): achilles-rod axis in the rod frame (its free spin)
    eq_anchor: np.ndarray  # (4, 2, 3): anchors in their bodies' frames, m
    body_dof_mask: np.ndarray  # (nbody, nv) bool: dof moves the body (ancestor dofs)
    gear: np.ndarray  # (nu,) motor gear ratios (joint torque = gear * ctrl)
    ctrl_range: np.ndarray  # (nu, 2) motor torque limits, N m


def cassie_indices(model: mujoco.MjModel) -> CassieIndices:
    """Looks up the tables of :class:`CassieIndices` by element name in ``model``.

    Raises:
      ValueError: a named element is missing, an equality is not a ``connect``, or a
        motor does not drive its named joint.
    """
    legs = names.LEGS

    def jid(name):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise ValueError(f"Cassie model has no joint {name!r}")
        return j

    def bid(name):
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            raise ValueError(f"Cassie model has no body {name!r}")
        return b

    joints = np.array([[jid(f"{leg}-{j}") for j in _MOTOR_JOINTS] for leg in legs])
    act = np.zeros_like(joints)
    for a in range(model.nu):
        hit = np.argwhere(joints == model.actuator_trnid[a, 0])
        if hit.size == 0:
            raise ValueError(f"actuator {model.actuator(a).name!r} drives no Cassie motor joint")
        act[tuple(hit[0])] = a
    springs = np.array([[jid(f"{leg}-shin"), jid(f"{leg}-heel-spring")] for leg in legs])
    feet = np.array([bid(b) for b in names.FOOT_BODIES])
    geoms = []
    for f in feet:
        ids = np.flatnonzero(
            (model.geom_bodyid == f) & ((model.geom_contype | model.geom_conaffinity) > 0)
        )
        if ids.size != 1 or model.geom_type[ids[0]] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            raise ValueError(f"foot body {model.body(f).name!r} needs exactly one capsule collider")
        geoms.append(ids[0])
    foot_point, foot_axis = [], []
    for g in geoms:
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        foot_point.append(model.geom_pos[g].copy())
        axis = rot.reshape(3, 3)[:, 2]
        foot_axis.append(axis)
    if model.neq != 4 or np.any(model.eq_type != mujoco.mjtEq.mjEQ_CONNECT):
        raise ValueError("Cassie model must have exactly 4 connect equalities (closed loops)")
    # The plantar loop is planar (all hinge axes along the foot joint), so the component of
    # its connect residual along that axis is identically zero: a redundant row.
    planar = np.full(model.neq, -1)
    for k in range(model.neq):
        for leg in legs:
            if model.eq_obj1id[k] == bid(f"{leg}-plantar-rod"):
                planar[k] = jid(f"{leg}-foot")
    # The achilles rods are ball-jointed at one end and connected at the other: their spin
    # about their own axis is unconstrained (a null direction of the loop Jacobian).
    rod_dof, rod_axis = [], []
    for leg in legs:
        j = jid(f"{leg}-achilles-rod")
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_BALL:
            raise ValueError(f"joint {leg}-achilles-rod must be a ball joint")
        k = int(np.flatnonzero(model.eq_obj1id == model.jnt_bodyid[j])[0])
        a = model.eq_data[k, :3]
        rod_dof.append(model.jnt_dofadr[j])
        rod_axis.append(a / np.linalg.norm(a))
    nbody = model.nbody
    mask = np.zeros((nbody, model.nv), bool)
    for b in range(nbody):
        chain, c = set(), b
        while c > 0:
            chain.add(c)
            c = model.body_parentid[c]
        mask[b] = np.isin(model.dof_bodyid, list(chain))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(names.HOME_KEY).id)
    mujoco.mj_forward(model, data)
    # Orient each capsule axis heel to toe: +x of the world at the home keyframe.
    for leg in range(2):
        world_axis = data.xmat[feet[leg]].reshape(3, 3) @ foot_axis[leg]
        if world_axis[0] < 0:
            foot_axis[leg] = -foot_axis[leg]
    return CassieIndices(
        nv=model.nv,
        pelvis_body=bid(names.PELVIS_BODY),
        mass=float(model.body_subtreemass[bid(names.PELVIS_BODY)]),
        motor_dof=model.jnt_dofadr[joints],
        motor_qpos=model.jnt_qposadr[joints],
        motor_act=act,
        spring_dof=model.jnt_dofadr[springs],
        spring_qpos=model.jnt_qposadr[springs],
        spring_stiffness=model.jnt_stiffness[springs],
        spring_ref=model.qpos_spring[model.jnt_qposadr[springs]],
        hip_body=np.array([bid(f"{leg}-hip-pitch") for leg in legs]),
        foot_body=feet,
        foot_geom=np.array(geoms),
        foot_point=np.array(foot_point),
        foot_axis=np.array(foot_axis),
        foot_radius=float(model.geom_size[geoms[0], 0]),
        eq_body=np.stack([model.eq_obj1id, model.eq_obj2id], axis=1),
        eq_planar_joint=planar,
        follower_dof=np.concatenate(
            [
                np.concatenate(
                    [
                        [model.jnt_dofadr[jid(f"{leg}-tarsus")]],
                        model.jnt_dofadr[jid(f"{leg}-achilles-rod")] + np.arange(3),
                        [model.jnt_dofadr[jid(f"{leg}-foot-crank")]],
                        [model.jnt_dofadr[jid(f"{leg}-plantar-rod")]],
                    ]
                )
                for leg in legs
            ]
        ),
        rod_dof=np.array(rod_dof),
        rod_axis=np.array(rod_axis),
        eq_anchor=model.eq_data[:, :6].reshape(4, 2, 3).copy(),
        body_dof_mask=mask,
        gear=model.actuator_gear[:, 0].copy(),
        ctrl_range=model.actuator_ctrlrange.copy(),
    )
