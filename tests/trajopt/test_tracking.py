"""Second refinement stage, the parts that run without MJX: the rigid TO state mapped onto the
full simulation model (checked against the TO model's own MuJoCo kinematics), and the tracking
verdict's definition. The batched MJX rollout itself runs on the GPU
(benchmarks/trajopt_track.py; its CPU compile does not fit this suite's budget)."""

import mujoco
import numpy as np
import pytest

from bttamp.sim.cassie_model import CassieModelConfig, build_model
from bttamp.trajopt import (
    TrackConfig,
    _cassie_model,
    _tracking,
    euler_zyx_quat,
    to_full_state,
    track_verdict,
)


@pytest.fixture(scope="module")
def models(ows_problem):
    return ows_problem.model, build_model(CassieModelConfig())


def test_foot_constants_match_the_rigid_model():
    assert _tracking.FOOT_TOE == _cassie_model.FOOT_TOE
    assert _tracking.FOOT_HEEL == _cassie_model.FOOT_HEEL
    assert _tracking.LEGS == _cassie_model.LEGS


def test_euler_quaternion_is_the_hinge_chain():
    rng = np.random.default_rng(0)
    for yaw, pitch, roll in rng.uniform(-1, 1, (5, 3)):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, euler_zyx_quat(yaw, pitch, roll))
        c, s = np.cos, np.sin
        Rz = np.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
        Ry = np.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
        Rx = np.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
        np.testing.assert_allclose(mat.reshape(3, 3), Rz @ Ry @ Rx, atol=1e-12)


def test_full_state_reproduces_the_primitive_kinematics(models, nominal_solved):
    """Every body of the rigid model has the same pose and velocity in the full model (C
    MuJoCo on both), at the primitive's start, landing and end; the rods, foot cranks and
    plantar rods close all four connect equalities, in position and velocity."""
    to, full = models
    sol, _ = nominal_solved
    joints = tuple(to.tree.joint_names)
    dt, df = mujoco.MjData(to.mj_model), mujoco.MjData(full)
    for j, i in ((0, 0), (0, -1), (1, -1)):
        q, v = sol.q[j][:, i], sol.v[j][:, i]
        qpos, qvel = to_full_state(full, joints, q, v)
        dt.qpos[:], dt.qvel[:] = q, v
        df.qpos[:], df.qvel[:] = qpos, qvel
        mujoco.mj_forward(to.mj_model, dt)
        mujoco.mj_forward(full, df)
        for b in range(1, to.mj_model.nbody):
            name = to.mj_model.body(b).name
            bf = full.body(name).id
            np.testing.assert_allclose(df.xpos[bf], dt.xpos[b], atol=1e-9, err_msg=name)
            np.testing.assert_allclose(df.xmat[bf], dt.xmat[b], atol=1e-9, err_msg=name)
            vt, vf = np.zeros(6), np.zeros(6)
            mujoco.mj_objectVelocity(to.mj_model, dt, mujoco.mjtObj.mjOBJ_BODY, b, vt, 0)
            mujoco.mj_objectVelocity(full, df, mujoco.mjtObj.mjOBJ_BODY, bf, vf, 0)
            np.testing.assert_allclose(vf, vt, atol=1e-8, err_msg=name)
        r, J = _tracking._connect_rows(full, df)
        assert np.abs(r).max() < 1e-9  # m
        # m/s: the TO rod rows hold to the feasibility stop's tolerance (1.9e-5 m/s with the
        # session-5 solver settings; 1e-5 held before)
        assert np.abs(J @ qvel).max() < 1e-4
    with pytest.raises(ValueError, match="'left-knee-x' is not in the full model"):
        to_full_state(full, joints[:9] + ("left-knee-x",) + joints[10:], q, v)


def test_track_verdict_names_the_first_failed_test():
    """Seven primitives: one tracked, then one failing each test in the verdict's order."""
    k, c = 7, TrackConfig()
    inputs = {"stance": np.zeros(k, int), "target": np.tile([0.3, -0.05, 0.02], (k, 1)),
              "end_pos": np.tile([0.0, 0.1], (k, 1)), "end_vel": np.tile([0.5, -0.2], (k, 1))}  # fmt: skip
    foot = np.tile([0.3, -0.05, 0.02], (k, 1))
    end = {"fallen": np.zeros(k, bool), "ok": np.ones(k, bool), "step_count": np.ones(k, int),
           "stance": np.ones(k, int), "td_pos": foot.copy(), "stance_foot": foot.copy(),
           "com": foot + [0.0, 0.1, 0.87], "com_vel": np.tile([0.5, -0.2, 0.0], (k, 1))}  # fmt: skip
    end["fallen"][1] = True
    end["ok"][2] = False
    end["step_count"][3] = 2  # a second touch-down: not one step
    end["td_pos"][4, 0] += 1.01 * c.foot_tol
    end["com"][5, 1] += 1.01 * c.pos_tol[1]
    end["com_vel"][6, 0] -= 1.01 * c.vel_tol[0]
    v = track_verdict(end, inputs, c)
    assert v["tracked"].tolist() == [True] + [False] * 6
    assert v["reason"].tolist() == ["", "fell", "diverged", "no single touch-down",
                                    "touch-down off target", "end CoM position off the cell",
                                    "end CoM velocity off the cell"]  # fmt: skip
    np.testing.assert_allclose(v["pos_err"][5], [0.0, 1.01 * c.pos_tol[1]], atol=1e-12)
