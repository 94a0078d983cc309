"""Pure-JAX FK / Jacobian / differential IK against the host (MuJoCo) kinematics."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bttamp.manipulation import ArmKinematics, pose_error
from bttamp.manipulation import jax_kinematics as jk
from bttamp.sim import arm_constants as K

pytestmark = [pytest.mark.filterwarnings("ignore:Attach conflict"), pytest.mark.timeout(300)]


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics()


@pytest.fixture(scope="module")
def chain(kin):
    return jk.chain_from_model(kin.model, K.COUPLING_SITE)


def _qs(seed, n):
    return K.HOME_Q + np.random.default_rng(seed).uniform(-0.9, 0.9, size=(n, 6))


def test_fk_and_jacobian_match_mujoco(kin, chain):
    qs = _qs(0, 16)

    def both(q):  # one compile: FK, the analytic Jacobian, and autodiff of the FK position
        return (
            jk.fk(chain, q),
            jk.jacobian(chain, q),
            jax.jacfwd(lambda x: jk.fk(chain, x)[:3, 3])(q),
        )

    T, J, Jp = jax.jit(jax.vmap(both))(jnp.asarray(qs, jnp.float32))
    for i, q in enumerate(qs):
        np.testing.assert_allclose(np.asarray(T[i], float), kin.fk(q), atol=2e-6)  # float32
        np.testing.assert_allclose(np.asarray(J[i]), kin.jacobian(q), atol=2e-5)
        # the analytic linear Jacobian is the derivative of the JAX FK (a second method)
        np.testing.assert_allclose(np.asarray(Jp[i]), np.asarray(J[i, :3]), atol=2e-5)


def test_batched_ik_reaches_random_poses_checked_with_mujoco_fk(kin, chain):
    q_true = _qs(1, 16)
    targets = np.stack([kin.fk(q) for q in q_true])
    seeds = q_true + np.random.default_rng(2).uniform(-0.3, 0.3, size=q_true.shape)
    solve = jax.jit(jax.vmap(lambda q0, T: jk.ik(chain, q0, T, iters=40)))
    q, dp, da = solve(jnp.asarray(seeds, jnp.float32), jnp.asarray(targets, jnp.float32))
    for i in range(len(q_true)):
        hp, ha = pose_error(kin.fk(np.asarray(q[i], float)), targets[i])  # host FK
        assert hp < 1e-3 and ha < math.radians(0.5), (i, hp, ha)
        assert abs(hp - float(dp[i])) < 1e-4  # JAX's own residual agrees with MuJoCo's
        assert kin.within_limits(np.asarray(q[i], float))


def test_batched_cartesian_rollout_follows_the_line(kin, chain):
    q0 = jnp.asarray(np.tile(K.HOME_Q, (4, 1)), jnp.float32)
    T0 = kin.fk(K.HOME_Q)
    goals = np.stack([T0.copy() for _ in range(4)])
    goals[:, :3, 3] += np.array([[0.1, 0, 0], [0, 0.15, -0.1], [-0.1, 0.05, 0.1], [0, 0, -0.2]])
    roll = jax.jit(jax.vmap(lambda q, T: jk.cartesian_rollout(chain, q, T, 100)))
    qs, ps = roll(q0, jnp.asarray(goals, jnp.float32))
    for b in range(4):
        a, d = T0[:3, 3], goals[b, :3, 3] - T0[:3, 3]
        rel = np.asarray(ps[b], float) - a
        off = rel - np.outer(rel @ d / (d @ d), d)
        assert np.abs(off).max() < 2e-3  # on the straight line
        dp, da = pose_error(kin.fk(np.asarray(qs[b, -1], float)), goals[b])
        assert dp < 1e-3 and da < math.radians(0.5)
