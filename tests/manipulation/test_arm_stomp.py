"""Batched JAX STOMP: it clears an obstacle the straight joint line hits, checked by MuJoCo."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from bttamp.manipulation import jax_kinematics as jk
from bttamp.manipulation import stomp as st
from bttamp.manipulation._motion_plan import CAPACITY
from bttamp.sim import arm_constants as K
from bttamp.sim.arm import ArmSceneConfig, build_arm_spec

pytestmark = [pytest.mark.filterwarnings("ignore:Attach conflict"), pytest.mark.timeout(300)]


def _mujoco_hits(model, qs, obstacle: int) -> int:
    """Waypoints of ``qs`` at which MuJoCo's own collision detection finds the arm in the
    obstacle or the floor (capsule colliders, an independent geometry check)."""
    d = mujoco.MjData(model)
    floor = model.geom("floor").id
    hits = 0
    for q in qs:
        d.qpos[:6] = q
        mujoco.mj_fwdPosition(model, d)
        hits += any(
            c.dist < 0 and {c.geom1, c.geom2} & {obstacle, floor} for c in d.contact[: d.ncon]
        )
    return hits


def test_stomp_avoids_an_obstacle_that_the_straight_line_hits():
    spec = build_arm_spec(ArmSceneConfig(tools=False, task=False))
    model0 = spec.compile()
    q_a = K.HOME_Q + np.array([-0.9, 0, 0, 0, 0, 0])
    q_b = K.HOME_Q + np.array([0.9, 0, 0, 0, 0, 0])
    d = mujoco.MjData(model0)
    d.qpos[:6] = K.HOME_Q
    mujoco.mj_kinematics(model0, d)
    centre, radius = d.site_xpos[model0.site(K.COUPLING_SITE).id].copy(), 0.08
    spec.worldbody.add_geom(name="obstacle", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                            pos=list(centre))  # fmt: skip
    model = spec.compile()
    obstacle = model.geom("obstacle").id
    line = q_a + np.linspace(0, 1, 200)[:, None] * (q_b - q_a)
    assert _mujoco_hits(model, line, obstacle) > 10  # the straight line sweeps through it

    chain = jk.chain_from_model(model, K.COUPLING_SITE)
    cap = CAPACITY  # the skills' capacities: this compile is shared with them
    spheres = st.arm_spheres(model, K.COUPLING_SITE).padded(cap["arm_spheres"])
    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    obs = st.Obstacles(f32([centre]), f32([radius]), f32(np.zeros((0, 3))), f32(np.zeros((0, 3))))
    obs = obs.padded(cap["spheres"], cap["boxes"])
    cfg = st.StompConfig()
    keys = jax.random.split(jax.random.key(0), 2)  # a batch of two restarts
    trajs, hist = st.stomp_batch(chain, spheres, obs, f32(q_a), f32(q_b), keys, cfg)
    for traj, h in zip(np.asarray(trajs, float), np.asarray(hist), strict=True):
        np.testing.assert_allclose(traj[0], q_a, atol=1e-6)
        np.testing.assert_allclose(traj[-1], q_b, atol=1e-6)
        assert h[0] > 0 and h[-1] == 0.0 and np.all(np.diff(h) <= 0)
        s = np.linspace(0, 1, 8, endpoint=False)[None, :, None]
        dense = (traj[:-1, None] + s * (traj[1:] - traj[:-1])[:, None]).reshape(-1, 6)
        assert _mujoco_hits(model, dense, obstacle) == 0
        assert np.all(traj >= model.jnt_range[:6, 0]) and np.all(traj <= model.jnt_range[:6, 1])
        # smooth: no waypoint jumps more than a few times the straight line's step
        assert np.abs(np.diff(traj, axis=0)).max() < 5 * 1.8 / (cfg.n_points + 1)
