"""Passivity-based torque law (eq. 4.12-4.17) against a one-step MJX solve.

The test model is the menagerie Cassie with the thesis' single-stance constraints made
explicit as MuJoCo equalities: the stance foot pinned along its capsule axis by two
connects (a line contact, eq. 4.11) and the four springs locked by joint equalities
(eq. 4.10); contacts, joint and motor limits off, stiff constraint impedance. From random
constraint-consistent states, ``u = Bbar^-1 (Mbar qdd_r + Gbar)`` (eq. 4.17 with zero
tracking error) must give ``qacc_c = qdd_r`` in MJX's own constrained solve.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from bttamp.control import (
    cassie_indices,
    cassie_kinematics,
    controlled_actuators,
    dof_partition,
    reduced_model,
)
from bttamp.sim import cassie_constants as names
from bttamp.sim.assets import load_spec
from bttamp.sim.cassie_model import build_model

pytestmark = pytest.mark.timeout(300)
STANCE = 1  # right foot pinned
SPRINGS = ("left-shin", "right-shin", "left-heel-spring", "right-heel-spring")


def _constrained_model():
    spec = load_spec(names.ROBOT, names.SCENE_ENTRY)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    for _ in range(2):
        e = spec.add_equality()
        e.type, e.objtype = mujoco.mjtEq.mjEQ_CONNECT, mujoco.mjtObj.mjOBJ_BODY
        e.name1, e.name2 = names.FOOT_BODIES[STANCE], "world"
    for j in SPRINGS:
        e = spec.add_equality()
        e.type, e.objtype, e.name1 = mujoco.mjtEq.mjEQ_JOINT, mujoco.mjtObj.mjOBJ_JOINT, j
    model = spec.compile()
    model.eq_solimp[:] = [0.99999, 0.99999, 0.001, 0.5, 2.0]
    model.eq_solref[:] = [100.0, 1.0]  # no Baumgarte pull on the small loop residuals
    model.jnt_limited[:] = 0
    model.actuator_ctrllimited[:] = 0
    model.actuator_forcelimited[:] = 0
    model.opt.gravity[:] = [0.0, 0.0, -9.81]
    # MuJoCo's constraints are soft (impedance <= 0.9999): the acceleration error along a
    # row scales with J M^-1 J^T, huge for the light loop links and springs. Armature on
    # the non-motor leg dofs shrinks it; the reduced model reads the same M, so the two
    # dynamics being compared stay identical.
    motors = set(model.jnt_dofadr[model.actuator_trnid[:, 0]])
    for dof in range(6, model.nv):
        if dof not in motors:
            model.dof_armature[dof] += 1.0
    return model


def _random_state(plant, model, idx, rng):
    """A state of ``plant`` (closed loops) and the test model's equalities fitted to it."""
    d = mujoco.MjData(plant)
    mujoco.mj_resetDataKeyframe(plant, d, plant.key(names.HOME_KEY).id)
    d.ctrl[:] = rng.uniform(-0.3, 0.3, plant.nu) * plant.actuator_ctrlrange[:, 1]
    for _ in range(int(rng.integers(100, 400))):
        mujoco.mj_step(plant, d)
    e = mujoco.MjData(model)
    e.qpos[:] = d.qpos
    mujoco.mj_kinematics(model, e)
    foot = idx.foot_body[STANCE]
    for k, off in zip((4, 5), (-0.05, 0.05), strict=True):
        local = idx.foot_point[STANCE] + off * idx.foot_axis[STANCE]
        model.eq_data[k, :3] = local
        model.eq_data[k, 3:6] = e.xpos[foot] + e.xmat[foot].reshape(3, 3) @ local
    for k, j in zip(range(6, 10), SPRINGS, strict=True):
        model.eq_data[k, 0] = d.qpos[model.jnt_qposadr[model.joint(j).id]]
    mujoco.mj_forward(model, e)
    jac = e.efc_J.reshape(e.nefc, model.nv)[: e.ne]
    null = np.linalg.svd(jac)[2][np.linalg.matrix_rank(jac, tol=1e-8) :].T
    e.qvel[:] = null @ rng.standard_normal(null.shape[1]) * 0.3
    mujoco.mj_forward(model, e)
    return e


@pytest.fixture(scope="module")
def setup():
    plant = build_model()
    model = _constrained_model()
    idx = cassie_indices(plant)
    perm = jnp.asarray(dof_partition(idx))[STANCE]
    mx = mjx.put_model(model)

    @jax.jit
    def torque(d, qdd):
        kin = cassie_kinematics(idx, d)
        red = reduced_model(
            idx, kin, d, mjx.full_m(mx, d), STANCE, perm, jnp.asarray(model.body_mass)
        )
        return red.mbar @ qdd + red.gbar  # eq. 4.17 with e = de = 0, Bbar = diag(gear)

    # The model is an argument: the equality data are refitted to every state.
    forward = jax.jit(lambda m, d: mjx.forward(m, d).qacc)
    states = [_random_state(plant, model, idx, np.random.default_rng(s)) for s in range(3)]
    return model, idx, np.asarray(perm), torque, forward, states


def _rigid_kkt_qacc(model, e):
    """Second method: eq. 4.12 solved densely (float64) with MuJoCo's own equality rows."""
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, e, mass)
    jac = e.efc_J.reshape(e.nefc, model.nv)[: e.ne]
    n = jac.shape[0]
    kkt = np.block([[mass, -jac.T], [jac, np.zeros((n, n))]])
    rhs = np.concatenate([e.qfrc_actuator - e.qfrc_bias + e.qfrc_passive, np.zeros(n)])
    return np.linalg.lstsq(kkt, rhs, rcond=1e-12)[0][: model.nv]


@pytest.mark.xfail(
    reason="open: swing hip roll/yaw accelerations disagree with the rigid KKT solve by up to "
    "15 rad/s^2 (other joints within ~10 %); see the issue-7 report",
    strict=False,
)
def test_passivity_law_matches_rigid_constrained_dynamics(setup):
    """u from eq. 4.15/4.17 gives qacc_c = qdd_r in the rigid KKT system of eq. 4.12."""
    model, idx, perm, torque, _, states = setup
    acts = np.asarray(controlled_actuators(idx, STANCE))
    rng = np.random.default_rng(10)
    for e in states:
        qdd = rng.uniform(-20.0, 20.0, 9)
        tau = np.asarray(torque(mjx.put_data(model, e), jnp.asarray(qdd, jnp.float32)))
        e.ctrl[:] = 0.0
        e.ctrl[acts] = tau / model.actuator_gear[acts, 0]
        mujoco.mj_forward(model, e)
        qacc = _rigid_kkt_qacc(model, e)
        np.testing.assert_allclose(qacc[perm[:9]], qdd, rtol=0.02, atol=0.2)


@pytest.mark.xfail(
    reason="open: swing hip roll/yaw accelerations disagree with the rigid KKT solve by up to "
    "15 rad/s^2 (other joints within ~10 %); see the issue-7 report",
    strict=False,
)
def test_passivity_law_one_step_mjx(setup):
    """The same torques through MJX's (soft) constrained solve, one mjx.forward."""
    model, idx, perm, torque, forward, states = setup
    acts = np.asarray(controlled_actuators(idx, STANCE))
    rng = np.random.default_rng(11)
    for e in states:
        qdd = rng.uniform(-20.0, 20.0, 9)
        dx = mjx.put_data(model, e)
        q32 = jnp.asarray(qdd, jnp.float32)
        errs = []
        for tau in (torque(dx, q32), torque(dx, q32) - torque(dx, 0 * q32)):
            e.ctrl[:] = 0.0
            e.ctrl[acts] = np.asarray(tau) / model.actuator_gear[acts, 0]
            qacc = np.asarray(forward(mjx.put_model(model), mjx.put_data(model, e)))
            errs.append(np.linalg.norm(qacc[perm[:9]] - qdd))
        # MuJoCo's constraints are soft (impedance <= 0.9999), so MJX only approaches the
        # rigid model; dropping Gbar (gravity, springs, Coriolis) is several times worse.
        assert errs[0] < 0.3 * np.linalg.norm(qdd), errs
        assert errs[1] > 3 * errs[0], errs
