"""The primitive-tracking stage's reference (``track_direct``, ``bttamp.control._primitive``):
the desired outputs at a primitive's stage points are the Table 3.1 outputs of its states
(definition), computed here a second way - C MuJoCo kinematics and central differences."""

import types

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from bttamp.control import cassie_indices, reference_at
from bttamp.sim.cassie_model import CassieModelConfig, build_model
from bttamp.trajopt import to_full_state
from bttamp.trajopt._tracking import primitive_references


def _c_outputs(m, idx, d, st):
    """(9,) eq. 3.8 outputs, heading 0, from C MuJoCo positions (the module table of
    bttamp.control._outputs, written out)."""
    R = d.xmat[idx.pelvis_body].reshape(3, 3)
    sw = 1 - st
    hip = [d.xpos[b] for b in idx.hip_body]
    foot = [d.xpos[b] + d.xmat[b].reshape(3, 3) @ p
            for b, p in zip(idx.foot_body, idx.foot_point, strict=True)]  # fmt: skip
    r_st, r = foot[st] - hip[st], foot[sw] - hip[sw]
    axis = d.xmat[idx.foot_body[sw]].reshape(3, 3) @ idx.foot_axis[sw]
    return np.array([
        np.arctan2(R[2, 1], R[2, 2]), d.qpos[idx.motor_qpos[st, 1]], np.arcsin(-R[2, 0]),
        np.linalg.norm(r_st), np.arctan2(r[1], -r[2]), d.qpos[idx.motor_qpos[sw, 1]],
        np.arctan2(r[0], -r[2]), np.linalg.norm(r), np.arctan2(axis[2], np.hypot(*axis[:2])),
    ])  # fmt: skip


@pytest.fixture(scope="module")
def primitive(ows_problem, nominal, nominal_solved):
    """The shared nominal solve as ``tracking_inputs``' ref_ keys (stage points, full model)."""
    sol, _ = nominal_solved
    full = build_model(CassieModelConfig())
    joints = tuple(ows_problem.model.tree.joint_names)
    P = sol.q[0].shape[1]
    pts = [[to_full_state(full, joints, sol.q[j][:, c], sol.v[j][:, c]) for c in range(P)]
           for j in range(2)]  # fmt: skip
    qp = np.array([[p[0] for p in row] for row in pts])
    qv = np.array([[p[1] for p in row] for row in pts])
    T = np.asarray(sol.durations, float)
    st = 0 if nominal.stance == "left" else 1
    inputs = {"ref_qpos": qp[None], "ref_qvel": qv[None], "ref_u": np.zeros((1, 2, P, full.nu)),
              "ref_t": (T[:, None] * np.linspace(0, 1, P))[None], "stance": np.array([st])}  # fmt: skip
    env = types.SimpleNamespace(mj_model=full, sys=mjx.put_model(full))
    return full, inputs, primitive_references(inputs, env, kinematics="c"), st


def test_desired_outputs_at_the_stage_points_are_the_states_outputs(primitive):
    """At every stage point of both domains (domain 1 on the other stance leg), y_d is the
    state's outputs (C MuJoCo kinematics, to 1e-5) and dy_d their rate along qvel (central
    differences on the manifold, mj_integratePos)."""
    full, inputs, refs, st = primitive
    idx = cassie_indices(full)
    d = mujoco.MjData(full)
    at = jax.jit(reference_at)
    ref = jax.tree.map(lambda a: a[0], refs)
    eps = 1e-5
    for j, stance in ((0, st), (1, 1 - st)):
        for c, t in enumerate(inputs["ref_t"][0, j]):
            qpos, qvel = inputs["ref_qpos"][0, j, c], inputs["ref_qvel"][0, j, c]
            ys = []
            for sign in (0.0, 1.0, -1.0):
                d.qpos[:] = qpos
                mujoco.mj_integratePos(full, d.qpos, qvel, sign * eps)
                mujoco.mj_kinematics(full, d)
                ys.append(_c_outputs(full, idx, d, stance))
            y_d, dy_d, _, _ = at(ref, j, jnp.asarray(t))
            np.testing.assert_allclose(y_d, ys[0], atol=2e-5, err_msg=f"domain {j} point {c}")
            np.testing.assert_allclose(dy_d, (ys[1] - ys[2]) / (2 * eps), atol=2e-3,
                                       rtol=1e-3, err_msg=f"domain {j} point {c}")  # fmt: skip
