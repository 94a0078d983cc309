"""Casadi rigid-body dynamics against MuJoCo (mj_fullM, mj_rne, qfrc_passive, mj_jac, efc_J).

Two models: the full menagerie Cassie (free joint with a (w, x, y, z) quaternion, two ball
joints, four ``connect`` loops, springs) and the rigid TO model built from it with MjSpec.
Armature is included on both sides (mj_fullM has it; mj_rne does not, so the test adds
``armature * qacc`` to MuJoCo's rne); damping and springs are compared as qfrc_passive.
"""

import casadi as ca
import mujoco
import numpy as np
import pytest

from bttamp.sim.assets import load_spec
from bttamp.trajopt import (
    JOINT_BALL,
    JOINT_FREE,
    cassie_to_model,
    crba,
    kinematics,
    passive_force,
    point_jacobian,
    point_position,
    point_velocity_acceleration,
    rnea,
    tree_from_mujoco,
)

TOL = 1e-8


def _random_state(m, rng):
    """Random configuration (unit quaternions, hinges within +-2 rad), velocity, acceleration."""
    q = m.qpos0.copy()
    for j in range(m.njnt):
        a = m.jnt_qposadr[j]
        if m.jnt_type[j] == JOINT_FREE:
            q[a : a + 3] = rng.normal(size=3)
            u = rng.normal(size=4)
            q[a + 3 : a + 7] = u / np.linalg.norm(u)
        elif m.jnt_type[j] == JOINT_BALL:
            u = rng.normal(size=4)
            q[a : a + 4] = u / np.linalg.norm(u)
        else:
            q[a] = rng.uniform(-2.0, 2.0)
    return q, rng.normal(size=m.nv), 3.0 * rng.normal(size=m.nv)


def _symbolic(tree):
    q, v, a = ca.SX.sym("q", tree.nq), ca.SX.sym("v", tree.nv), ca.SX.sym("a", tree.nv)
    kin = kinematics(tree, q)
    return (
        ca.Function("M", [q], [crba(tree, q, kin=kin)]),
        ca.Function("id", [q, v, a], [rnea(tree, q, v, a, kin=kin)]),
        ca.Function("pf", [q, v], [passive_force(tree, q, v)]),
    )


@pytest.fixture(scope="module")
def full():
    m = load_spec("agility_cassie", "cassie").compile()
    return m, tree_from_mujoco(m)


@pytest.fixture(scope="module")
def rigid():
    model = cassie_to_model()
    return model.mj_model, model.tree, model


@pytest.mark.parametrize("which", ["full", "rigid"])
def test_mass_bias_passive_match_mujoco(which, full, rigid):
    m, tree = (full if which == "full" else rigid)[:2]
    Mf, idf, pff = _symbolic(tree)
    d, rng = mujoco.MjData(m), np.random.default_rng(0)
    for _ in range(4):
        q, v, a = _random_state(m, rng)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, v, a
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(np.array(Mf(q)), M, rtol=0, atol=TOL)
        np.testing.assert_allclose(np.array(idf(q, v, 0 * a)).ravel(), d.qfrc_bias, atol=TOL)
        d.qacc[:] = a
        rne = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 1, rne)
        ours = np.array(idf(q, v, a)).ravel()
        np.testing.assert_allclose(ours, rne + m.dof_armature * a, rtol=0, atol=TOL)
        np.testing.assert_allclose(np.array(pff(q, v)).ravel(), d.qfrc_passive, atol=TOL)
        assert np.all(np.linalg.eigvalsh(np.array(Mf(q))) > 0)


def test_point_jacobians_match_mj_jac(full):
    m, tree = full
    d, rng = mujoco.MjData(m), np.random.default_rng(1)
    q, v, _ = _random_state(m, rng)
    d.qpos[:], d.qvel[:] = q, v
    mujoco.mj_forward(m, d)
    kin = kinematics(tree, q)
    for body in ("left-foot", "right-achilles-rod", "cassie-pelvis", "left-heel-spring"):
        b, pt = tree.body_id(body), rng.normal(size=3) * 0.1
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jp, jr, d.xpos[b] + d.xmat[b].reshape(3, 3) @ pt, b)
        ours_p, ours_r = point_jacobian(tree, kin, b, pt)
        np.testing.assert_allclose(np.array(ours_p), jp, atol=TOL)
        np.testing.assert_allclose(np.array(ours_r), jr, atol=TOL)
        np.testing.assert_allclose(
            np.array(point_position(kin, b, pt)).ravel(),
            d.xpos[b] + d.xmat[b].reshape(3, 3) @ pt,
            atol=TOL,
        )


def test_connect_loops_match_efc(full):
    """The four closed loops as holonomic constraints p1 - p2 = 0: residual and Jacobian."""
    m, tree = full
    d, rng = mujoco.MjData(m), np.random.default_rng(2)
    q, _, _ = _random_state(m, rng)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    rows = np.flatnonzero(d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    assert len(rows) == 12
    J_mj = d.efc_J.reshape(d.nefc, m.nv)[rows]
    kin = kinematics(tree, q)
    res, jac = [], []
    for i in range(m.neq):
        b1, b2 = m.eq_obj1id[i], m.eq_obj2id[i]
        p1, p2 = m.eq_data[i, 0:3], m.eq_data[i, 3:6]
        res.append(np.array(point_position(kin, b1, p1) - point_position(kin, b2, p2)).ravel())
        jac.append(
            np.array(point_jacobian(tree, kin, b1, p1)[0] - point_jacobian(tree, kin, b2, p2)[0])
        )
    np.testing.assert_allclose(np.concatenate(res), d.efc_pos[rows], atol=TOL)
    np.testing.assert_allclose(np.vstack(jac), J_mj, atol=TOL)


def test_rigid_loop_jdot_matches_mj_jacdot(rigid):
    """Point acceleration at qdd = 0 is Jdot v (mj_jacDot), used by the contact/loop rows."""
    m, tree, model = rigid
    d, rng = mujoco.MjData(m), np.random.default_rng(3)
    q, v, a = _random_state(m, rng)
    d.qpos[:], d.qvel[:] = q, v
    mujoco.mj_forward(m, d)
    kin = kinematics(tree, q)
    for loop in model.loops:
        b, pt = tree.body_id(loop.body_b), np.array(loop.point_b)
        world = d.xpos[b] + d.xmat[b].reshape(3, 3) @ pt
        jdp, jdr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacDot(m, d, jdp, jdr, world, b)
        jp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jp, None, world, b)
        vel, acc = point_velocity_acceleration(tree, q, v, a, b, pt, kin=kin)
        np.testing.assert_allclose(np.array(vel).ravel(), jp @ v, atol=TOL)
        np.testing.assert_allclose(np.array(acc).ravel(), jdp @ v + jp @ a, atol=TOL)


def test_rigid_model_loops_close_at_qpos0(rigid):
    """The compiler closes the loops at qpos0; the rod constraint must hold there exactly."""
    m, tree, model = rigid
    kin = kinematics(tree, m.qpos0)
    for loop in model.loops:
        pa = point_position(kin, tree.body_id(loop.body_a), loop.point_a)
        pb = point_position(kin, tree.body_id(loop.body_b), loop.point_b)
        assert abs(float(ca.norm_2(pa - pb)) - loop.length) < 1e-9
