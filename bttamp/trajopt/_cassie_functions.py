"""Casadi functions of the rigid Cassie TO model that the OWS NLP evaluates at stage points.

For a stance leg, contact is a flat line foot: the toe point is fixed in 3D and the heel in
height and lateral position (5 rows; the foot is aligned with the world x axis), so the
contact force is ``(f_toe_x, f_toe_y, f_toe_z)`` at the toe and ``(f_heel_z, f_heel_y)`` at the
heel. The achilles rods are the loop rows ``|p_a - p_b|^2 - L^2``.

The dynamics row of thesis eq. 3.5 / eq. 2.9 in inverse form, with armature and damping:

    M(q) a + C(q, v) v + G(q) - qfrc_passive(q, v) - B u - J_c^T lam_c - J_l^T lam_l = 0,
    J_c a + Jdot_c v = 0,  J_l a + Jdot_l v = 0.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from bttamp.trajopt._cassie_model import FOOT_HEEL, FOOT_TOE, LEGS, CassieTOModel
from bttamp.trajopt._dynamics import (
    body_motion,
    com_position_velocity,
    kinematics,
    passive_force,
    point_jacobian,
    point_position,
    point_velocity_acceleration,
    rnea,
)

__all__ = ["CassieFunctions", "CollisionPair", "DEFAULT_COLLISION_PAIRS", "cassie_functions"]
__all__ += ["N_CONTACT", "N_LOOP"]

N_CONTACT = 5  # rows of one foot's contact: toe x, y, z; heel z, y
N_LOOP = 2  # one achilles rod per leg


class CollisionPair(NamedTuple):
    """One self-collision point pair of eq. 3.6-3.7, a point on each leg."""

    name: str
    point_left: tuple[str, tuple[float, float, float]]  # (left-leg body, point in its frame, m)
    point_right: tuple[str, tuple[float, float, float]]  # (right-leg body, point, m)
    l_min: float  # m, minimum allowed distance between the two points


def _pair(name, body_l, pt_l, body_r, pt_r, l_min):
    return CollisionPair(name, (body_l, pt_l), (body_r, pt_r), l_min)


# Points on each leg's bodies (left frames; the right model mirrors local z, and these points
# have z = 0). l_min = the two capsule radii there plus a 2-3 cm margin.
_MID_SHIN = (0.22, -0.012, 0.0)  # shin capsule (0.17,-0.023)-(0.38,0), radius 0.027
_MID_TARSUS = (0.22, -0.04, 0.0)  # tarsus capsule (0.208,-0.04)-(0.43,-0.04), radius 0.02
_HEEL_EDGE = (0.11943, -0.00866, 0.0)  # heel-spring tip, where the achilles rod attaches
DEFAULT_COLLISION_PAIRS = (
    _pair("mid-shin", "left-shin", _MID_SHIN, "right-shin", _MID_SHIN, 0.09),
    _pair("mid-tarsus", "left-tarsus", _MID_TARSUS, "right-tarsus", _MID_TARSUS, 0.07),
    _pair("toe", "left-foot", FOOT_TOE, "right-foot", FOOT_TOE, 0.07),
    _pair("heel-spring", "left-heel-spring", _HEEL_EDGE, "right-heel-spring", _HEEL_EDGE, 0.07),
    _pair("shin-tarsus", "left-shin", _MID_SHIN, "right-tarsus", _MID_TARSUS, 0.08),
    _pair("tarsus-shin", "left-tarsus", _MID_TARSUS, "right-shin", _MID_SHIN, 0.08),
    _pair("toe-tarsus", "left-foot", FOOT_TOE, "right-tarsus", _MID_TARSUS, 0.07),
    _pair("tarsus-toe", "left-tarsus", _MID_TARSUS, "right-foot", FOOT_TOE, 0.07),
)


class CassieFunctions(NamedTuple):
    """Stage-point functions (casadi.Function) of the rigid Cassie model."""

    dynamics: dict  # leg -> f(q, v, a, u, lam_c, lam_l) -> (nv + N_CONTACT + N_LOOP,)
    impact: dict  # leg -> f(q, v_minus, v_plus, Lam_c, Lam_l) -> (nv + N_CONTACT + N_LOOP,)
    contact_pos: dict  # leg -> f(q) -> (N_CONTACT,) toe xyz, heel z, heel y (world, m)
    contact_vel: dict  # leg -> f(q, v) -> (N_CONTACT,) J_c v
    loop_pos: ca.Function  # f(q) -> (N_LOOP,) |p_a - p_b|^2 - L^2, m^2
    loop_vel: ca.Function  # f(q, v) -> (N_LOOP,) J_l v
    com: ca.Function  # f(q, v) -> (com (3,), com velocity (3,))
    feet: ca.Function  # f(q) -> (3, 4) toe and heel of LEGS[0], then of LEGS[1] (world, m)
    collision: ca.Function  # f(q) -> (npairs,) eq. 3.7: l_min^2 - |l|^2 (<= 0 is safe)
    collision_distance: ca.Function  # f(q) -> (npairs,) |l| (eq. 3.6), m
    actuator_limit: np.ndarray  # (nu,) N m joint torque limit, gear * ctrl limit
    nq: int
    nv: int
    nu: int


def cassie_functions(
    model: CassieTOModel, pairs: tuple[CollisionPair, ...] = DEFAULT_COLLISION_PAIRS
) -> CassieFunctions:
    """Builds the stage-point functions (a second or two of casadi graph building)."""
    if not 1 <= len(pairs) <= 8:
        raise ValueError(f"collision pairs: expected 1 to 8, got {len(pairs)}")
    tree = model.tree
    nv, nu = tree.nv, len(tree.actuator_names)
    q, v, a = ca.SX.sym("q", tree.nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv)
    v2 = ca.SX.sym("v_plus", nv)
    u, lc, ll = ca.SX.sym("u", nu), ca.SX.sym("lam_c", N_CONTACT), ca.SX.sym("lam_l", N_LOOP)
    kin = kinematics(tree, q)
    B = np.zeros((nv, nu))
    B[tree.actuator_dof, np.arange(nu)] = 1.0
    # M a + C v + G by RNEA (O(nv), cheaper than forming M by CRBA), minus springs/dampers
    inv_dyn = rnea(tree, q, v, a, kin=kin) - passive_force(tree, q, v)
    M_dv = rnea(tree, q, ca.DM.zeros(nv), v2 - v, kin=kin, gravity=False)  # M (v+ - v-)

    motion = body_motion(tree, kin, v, ca.DM.zeros(nv))  # for every Jdot v term

    def point_rows(body, pt):
        b = tree.body_id(body)
        P = point_position(kin, b, pt)
        J = point_jacobian(tree, kin, b, pt)[0]
        _, acc = point_velocity_acceleration(tree, q, v, 0, b, pt, kin=kin, motion=motion)
        return P, J, acc  # acc = Jdot v

    # loops
    lp, lj, ljd = [], [], []
    for loop in model.loops:
        Pa, Ja, da = point_rows(loop.body_a, loop.point_a)
        Pb, Jb, db = point_rows(loop.body_b, loop.point_b)
        r, Jr, dr = Pa - Pb, Ja - Jb, da - db
        lp.append(ca.dot(r, r) - loop.length**2)
        lj.append(2 * r.T @ Jr)
        ljd.append(2 * ca.dot(Jr @ v, Jr @ v) + 2 * ca.dot(r, dr))
    Lpos, LJ, LJd = ca.vertcat(*lp), ca.vertcat(*lj), ca.vertcat(*ljd)

    dyn, imp, cpos, cvel, feet = {}, {}, {}, {}, []
    for leg in LEGS:
        T, JT, dT = point_rows(f"{leg}-foot", FOOT_TOE)
        H, JH, dH = point_rows(f"{leg}-foot", FOOT_HEEL)
        feet += [T, H]
        sel = [2, 1]  # heel rows: z, y
        P = ca.vertcat(T, H[sel])
        J = ca.vertcat(JT, JH[sel, :])
        Jd = ca.vertcat(dT, dH[sel])
        res = inv_dyn - B @ u - J.T @ lc - LJ.T @ ll  # eq. 3.5 dynamics (eq. 2.9)
        dyn[leg] = ca.Function(
            f"dyn_{leg}", [q, v, a, u, lc, ll], [ca.vertcat(res, J @ a + Jd, LJ @ a + LJd)]
        )
        jump = M_dv - J.T @ lc - LJ.T @ ll  # reset map Delta: plastic impact
        imp[leg] = ca.Function(
            f"impact_{leg}", [q, v, v2, lc, ll], [ca.vertcat(jump, J @ v2, LJ @ v2)]
        )
        cpos[leg] = ca.Function(f"contact_pos_{leg}", [q], [P])
        cvel[leg] = ca.Function(f"contact_vel_{leg}", [q, v], [J @ v])
    com, comv = com_position_velocity(tree, q, v, kin=kin)
    dist2, dist = [], []
    for p in pairs:
        pl = point_position(kin, tree.body_id(p.point_left[0]), p.point_left[1])
        pr = point_position(kin, tree.body_id(p.point_right[0]), p.point_right[1])
        l = pl - pr  # eq. 3.6
        dist2.append(p.l_min**2 - ca.dot(l, l))  # eq. 3.7
        dist.append(ca.norm_2(l))
    limit = tree.actuator_gear * tree.actuator_ctrlrange[:, 1]
    return CassieFunctions(
        dynamics=dyn,
        impact=imp,
        contact_pos=cpos,
        contact_vel=cvel,
        loop_pos=ca.Function("loop_pos", [q], [Lpos]),
        loop_vel=ca.Function("loop_vel", [q, v], [LJ @ v]),
        com=ca.Function("com", [q, v], [com, comv]),
        feet=ca.Function("feet", [q], [ca.horzcat(*feet)]),
        collision=ca.Function("collision", [q], [ca.vertcat(*dist2)]),
        collision_distance=ca.Function("collision_distance", [q], [ca.vertcat(*dist)]),
        actuator_limit=np.asarray(limit, float),
        nq=tree.nq,
        nv=nv,
        nu=nu,
    )
