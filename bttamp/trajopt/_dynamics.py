"""Rigid-body kinematics and dynamics of a :class:`KinematicTree` as casadi expressions.

Thesis eq. 2.9 (and the dynamics row of eq. 3.5) writes the floating-base dynamics as
``M(q) qdd + C(q, qd) qd + G(q) = J(q)^T lambda + S tau``. This module builds, for any tree
copied from MuJoCo (free, ball, hinge and slide joints, several joints per body):

- ``kinematics``: world body frames and every dof's motion axis (a spatial vector);
- ``rnea``: inverse dynamics ``M qdd + C qd + G`` (+ armature ``qdd``), Featherstone's recursive
  Newton-Euler algorithm in world-frame (origin-referenced) spatial vectors;
- ``crba``: the joint-space mass matrix ``M`` (+ armature on its diagonal), the composite rigid
  body algorithm;
- ``passive_force``: springs ``-K (q - q_spring)`` and dampers ``-D qd`` (MuJoCo's
  ``qfrc_passive``), kept apart from ``rnea`` so callers choose to include them;
- point positions, velocities, Jacobians and ``Jdot qd`` terms for contact and loop constraints.

Spatial vectors are pairs of casadi 3-vectors: motion ``(omega, v_O)`` and force
``(moment about the origin, force)``, both in world coordinates, ``v_O`` being the velocity of
the body point passing through the world origin (Featherstone, *Rigid Body Dynamics
Algorithms*, 2008, ch. 2 and 5). MuJoCo conventions are kept (see ``_tree``). Inputs may be
casadi SX/MX or numbers; outputs are casadi expressions of the same kind.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from bttamp.trajopt._tree import JOINT_BALL, JOINT_FREE, JOINT_HINGE, JOINT_SLIDE, KinematicTree

__all__ = ["Kinematics", "kinematics", "rnea", "crba", "passive_force", "point_position"]
__all__ += ["body_motion", "point_jacobian", "point_velocity_acceleration", "com_position_velocity"]
__all__ += ["quat_to_mat"]


class Kinematics(NamedTuple):
    """World-frame kinematics at one configuration."""

    R: list  # (nbody,) of (3, 3) body orientations
    p: list  # (nbody,) of (3,) body origins, m
    S: list  # (nv,) of (omega-part (3,), v_O-part (3,)) dof motion axes
    fixed_in_world: list  # (nv,) bool: True for a free joint's translations (Sdot = 0)


def quat_to_mat(quat):
    """(4,) quaternion (w, x, y, z), normalised here as MuJoCo does -> (3, 3) rotation."""
    if isinstance(quat, ca.SX | ca.MX | ca.DM):
        quat = quat / ca.norm_2(quat)
    else:
        quat = np.asarray(quat, float) / np.linalg.norm(quat)
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return _mat(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _mat(rows):
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def _axis_angle(axis: np.ndarray, angle):
    """Rodrigues' formula: rotation by ``angle`` (rad) about unit ``axis`` (3,)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * ca.DM(k) + (1 - ca.cos(angle)) * ca.DM(k @ k)


def kinematics(tree: KinematicTree, q) -> Kinematics:
    """Body frames and dof axes at configuration ``q`` ((nq,), MuJoCo ``qpos`` layout).

    Follows MuJoCo's ``mj_kinematics``: a body frame is its parent's frame times
    (body_pos, body_quat), then each of its joints in order rotates (or slides) it about the
    joint anchor; a free joint sets the frame from ``q`` directly.
    """
    q = ca.vec(q) if isinstance(q, ca.SX | ca.MX) else ca.DM(np.asarray(q, float))
    R, p = [ca.DM.eye(3)], [ca.DM.zeros(3)]
    S: list = [None] * tree.nv
    world: list = [False] * tree.nv
    for b in range(1, tree.nbody):
        par = tree.body_parent[b]
        Rb = R[par] @ quat_to_mat(tree.body_quat[b])
        pb = p[par] + R[par] @ ca.DM(tree.body_pos[b])
        for j in tree.body_joints[b]:
            Rb, pb = _apply_joint(tree, j, q, Rb, pb, S, world)
        R.append(Rb)
        p.append(pb)
    return Kinematics(R, p, S, world)


def _apply_joint(tree, j, q, Rb, pb, S, world):
    """Moves frame (Rb, pb) by joint j; writes its dof axes into S (in place)."""
    qa, da, typ = tree.jnt_qposadr[j], tree.jnt_dofadr[j], tree.jnt_type[j]
    if typ == JOINT_FREE:
        Rb, pb = quat_to_mat(q[qa + 3 : qa + 7]), q[qa : qa + 3]
        for k in range(3):
            S[da + k] = (ca.DM.zeros(3), ca.DM(np.eye(3)[k]))
            world[da + k] = True
            S[da + 3 + k] = (Rb[:, k], ca.cross(pb, Rb[:, k]))
        return Rb, pb
    anchor = pb + Rb @ ca.DM(tree.jnt_pos[j])
    axis = Rb @ ca.DM(tree.jnt_axis[j])
    if typ == JOINT_HINGE:
        Rb = Rb @ _axis_angle(tree.jnt_axis[j], q[qa] - tree.qpos0[qa])
        S[da] = (axis, ca.cross(anchor, axis))
    elif typ == JOINT_SLIDE:
        S[da] = (ca.DM.zeros(3), axis)
        return Rb, pb + axis * (q[qa] - tree.qpos0[qa])
    elif typ == JOINT_BALL:
        Rb = Rb @ quat_to_mat(q[qa : qa + 4])
        for k in range(3):
            S[da + k] = (Rb[:, k], ca.cross(anchor, Rb[:, k]))
    else:
        raise ValueError(f"joint {tree.joint_names[j]!r}: unsupported joint type {typ}")
    return Rb, anchor - Rb @ ca.DM(tree.jnt_pos[j])


def _cross_motion(V, S):
    """Spatial motion cross product V x S (Featherstone crm)."""
    return (ca.cross(V[0], S[0]), ca.cross(V[0], S[1]) + ca.cross(V[1], S[0]))


def _cross_force(V, h):
    """Spatial force cross product V x* h (Featherstone crf)."""
    return (ca.cross(V[0], h[0]) + ca.cross(V[1], h[1]), ca.cross(V[0], h[1]))


def _body_inertia_world(tree, kin, b):
    """(mass, world centre of mass (3,), world inertia about the com (3, 3)) of body b."""
    c = kin.p[b] + kin.R[b] @ ca.DM(tree.body_ipos[b])
    Ri = kin.R[b] @ quat_to_mat(tree.body_iquat[b])
    return tree.body_mass[b], c, Ri @ ca.diag(ca.DM(tree.body_inertia[b])) @ Ri.T


def _inertia_times(m, c, Ic, V):
    """Spatial momentum (L_O, p) = I V of a body with mass m, com c, inertia Ic about c."""
    mom = m * (V[1] + ca.cross(V[0], c))
    return (Ic @ V[0] + ca.cross(c, mom), mom)


def _motion_pass(tree, kin, v, a, gravity: bool):
    """Forward pass: body spatial velocities V and accelerations A (world frame).

    With ``gravity`` the base accelerates at ``-g`` (Featherstone's gravity trick).
    """
    zero = ca.DM.zeros(3)
    g = ca.DM(-tree.gravity) if gravity else zero
    V, A = [(zero, zero)], [(zero, g)]
    for b in range(1, tree.nbody):
        Vb, Ab = V[tree.body_parent[b]], A[tree.body_parent[b]]
        for j in tree.body_joints[b]:
            dofs = range(tree.jnt_dofadr[j], tree.jnt_dofadr[j] + _ndof(tree.jnt_type[j]))
            for d in dofs:
                Vb = (Vb[0] + kin.S[d][0] * v[d], Vb[1] + kin.S[d][1] * v[d])
            for d in dofs:  # Sdot = V_after x S for axes fixed in the moving frame
                Sd = (zero, zero) if kin.fixed_in_world[d] else _cross_motion(Vb, kin.S[d])
                Ab = (
                    Ab[0] + kin.S[d][0] * a[d] + Sd[0] * v[d],
                    Ab[1] + kin.S[d][1] * a[d] + Sd[1] * v[d],
                )
        V.append(Vb)
        A.append(Ab)
    return V, A


def _ndof(jtype) -> int:
    return {JOINT_FREE: 6, JOINT_BALL: 3}.get(int(jtype), 1)


def rnea(tree: KinematicTree, q, v, a, *, kin: Kinematics | None = None, gravity: bool = True):
    """Inverse dynamics ``M(q) a + C(q, v) v + G(q)`` with armature, (nv,) N m or N.

    Args:
      tree: the kinematic tree.
      q: (nq,) configuration; v: (nv,) velocity; a: (nv,) acceleration (MuJoCo layouts).
      kin: kinematics at q, if already computed.
      gravity: include G(q) (MuJoCo's ``qfrc_bias`` is ``rnea(q, v, 0)``).

    Passive forces are not included (``passive_force``), as in MuJoCo's ``mj_rne``.
    """
    kin = kinematics(tree, q) if kin is None else kin
    V, A = _motion_pass(tree, kin, v, a, gravity)
    f = [(ca.DM.zeros(3), ca.DM.zeros(3))] * tree.nbody
    for b in range(1, tree.nbody):
        m, c, Ic = _body_inertia_world(tree, kin, b)
        IA, IV = _inertia_times(m, c, Ic, A[b]), _inertia_times(m, c, Ic, V[b])
        VxIV = _cross_force(V[b], IV)
        f[b] = (IA[0] + VxIV[0], IA[1] + VxIV[1])
    for b in range(tree.nbody - 1, 0, -1):  # accumulate subtree forces
        par = tree.body_parent[b]
        f[par] = (f[par][0] + f[b][0], f[par][1] + f[b][1])
    tau = [
        ca.dot(kin.S[d][0], f[tree.dof_body[d]][0])
        + ca.dot(kin.S[d][1], f[tree.dof_body[d]][1])
        + tree.dof_armature[d] * a[d]
        for d in range(tree.nv)
    ]
    return ca.vertcat(*tau)


def _inertia6(m, c, Ic):
    """6x6 spatial inertia at the world origin, motion vectors ordered (omega, v_O)."""
    cx = ca.skew(c)
    return ca.vertcat(
        ca.horzcat(Ic + m * cx @ cx.T, m * cx), ca.horzcat(m * cx.T, m * ca.DM.eye(3))
    )


def crba(tree: KinematicTree, q, *, kin: Kinematics | None = None):
    """Joint-space mass matrix M(q) (nv, nv), armature on the diagonal (MuJoCo ``mj_fullM``).

    Composite rigid-body algorithm: ``M[i, j] = S_j^T Ic_{body(i)} S_i`` for every dof j on the
    path from dof i to the root, Ic being the composite inertia of body(i)'s subtree.
    """
    kin = kinematics(tree, q) if kin is None else kin
    Ic = [ca.DM.zeros(6, 6)] + [
        _inertia6(*_body_inertia_world(tree, kin, b)) for b in range(1, tree.nbody)
    ]
    for b in range(tree.nbody - 1, 0, -1):
        Ic[tree.body_parent[b]] = Ic[tree.body_parent[b]] + Ic[b]
    S6 = [ca.vertcat(*s) for s in kin.S]
    M = [[0] * tree.nv for _ in range(tree.nv)]
    for i in range(tree.nv):
        F = Ic[tree.dof_body[i]] @ S6[i]
        j = i
        while j >= 0:
            M[i][j] = M[j][i] = ca.dot(S6[j], F)
            j = tree.dof_parent[j]
        M[i][i] = M[i][i] + tree.dof_armature[i]
    return ca.vertcat(*[ca.horzcat(*row) for row in M])


def passive_force(tree: KinematicTree, q, v):
    """Spring and damper forces ``-K (q - q_spring) - D v`` (nv,), MuJoCo's ``qfrc_passive``.

    Raises:
      ValueError: a free or ball joint has a spring (not needed for Cassie, not implemented).
    """
    out = [-tree.dof_damping[d] * v[d] for d in range(tree.nv)]
    for j, k in enumerate(tree.jnt_stiffness):
        if k == 0:
            continue
        if tree.jnt_type[j] not in (JOINT_HINGE, JOINT_SLIDE):
            raise ValueError(f"joint {tree.joint_names[j]!r}: springs on free/ball joints")
        qa, da = tree.jnt_qposadr[j], tree.jnt_dofadr[j]
        out[da] = out[da] - k * (q[qa] - tree.qpos_spring[qa])
    return ca.vertcat(*out)


def point_position(kin: Kinematics, body: int, point):
    """World position (3,) of ``point`` (3,), given in the frame of ``body``."""
    return kin.p[body] + kin.R[body] @ ca.DM(np.asarray(point, float))


def _dof_chain(tree: KinematicTree, body: int) -> list[int]:
    """Dofs that move ``body``, deepest first."""
    while body > 0 and not tree.body_joints[body]:
        body = tree.body_parent[body]
    if body == 0:
        return []
    j = tree.body_joints[body][-1]
    d = tree.jnt_dofadr[j] + _ndof(tree.jnt_type[j]) - 1
    chain = []
    while d >= 0:
        chain.append(d)
        d = tree.dof_parent[d]
    return chain


def point_jacobian(tree: KinematicTree, kin: Kinematics, body: int, point):
    """Translational and rotational Jacobians (3, nv) each of a body point (MuJoCo ``mj_jac``)."""
    P = point_position(kin, body, point)
    jp = [ca.DM.zeros(3)] * tree.nv
    jr = [ca.DM.zeros(3)] * tree.nv
    for d in _dof_chain(tree, body):
        jp[d] = kin.S[d][1] + ca.cross(kin.S[d][0], P)
        jr[d] = kin.S[d][0]
    return ca.horzcat(*jp), ca.horzcat(*jr)


def point_velocity_acceleration(
    tree: KinematicTree, q, v, a, body: int, point, kin=None, motion=None
):
    """World velocity (3,) and classical acceleration (3,) of a body point, gravity excluded.

    With ``a = 0`` the acceleration is the ``Jdot v`` term of the point's Jacobian.
    ``motion`` is ``body_motion(tree, kin, v, a)``, to share one pass between points.
    """
    kin = kinematics(tree, q) if kin is None else kin
    V, A = body_motion(tree, kin, v, a) if motion is None else motion
    P = point_position(kin, body, point)
    vel = V[body][1] + ca.cross(V[body][0], P)
    acc = A[body][1] + ca.cross(A[body][0], P) + ca.cross(V[body][0], vel)
    return vel, acc


def body_motion(tree: KinematicTree, kin: Kinematics, v, a, gravity: bool = False):
    """Body spatial velocities and accelerations, lists of (omega, v_O) pairs (world frame)."""
    return _motion_pass(tree, kin, v, a, gravity)


def com_position_velocity(tree: KinematicTree, q, v, kin=None):
    """Whole-body centre of mass (3,) m and its velocity (3,) m/s."""
    kin = kinematics(tree, q) if kin is None else kin
    V, _ = _motion_pass(tree, kin, v, ca.DM.zeros(tree.nv), gravity=False)
    mtot = float(np.sum(tree.body_mass))
    c_sum, v_sum = ca.DM.zeros(3), ca.DM.zeros(3)
    for b in range(1, tree.nbody):
        m, c, _ = _body_inertia_world(tree, kin, b)
        c_sum = c_sum + m * c
        v_sum = v_sum + m * (V[b][1] + ca.cross(V[b][0], c))
    return c_sum / mtot, v_sum / mtot
