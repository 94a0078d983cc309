"""walk_common.batched_rollout (the rollout behind batched_walks): the chunked path equals the
one-call path, on a cheap stand-in environment (no MJX compile).

The stand-in is a first-order system per robot, x' = (u - x) / tau, with the command u of the
schedule and an initial state drawn from the reset key: its exact discrete trajectory is the
definition the chunked and unchunked rollouts must both reproduce.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import State
from flax import struct

from bttamp.experiments.walk_common import batched_rollout

DT, TAU = 0.01, 0.2


@struct.dataclass
class _Sim:
    time: jax.Array
    x: jax.Array


class _FirstOrder:
    """Brax-style env: reset(rng) -> State, step(state, (3,) command) -> State, dt."""

    dt = DT

    def reset(self, rng):
        sim = _Sim(time=jnp.zeros(()), x=jax.random.uniform(rng, (), minval=-1.0, maxval=1.0))
        return State(sim, jnp.zeros(1), jnp.zeros(()), jnp.zeros(()), metrics={}, info={})

    def step(self, state, action):
        sim = state.pipeline_state
        x = sim.x + DT * (action[0] - sim.x) / TAU
        return state.replace(pipeline_state=sim.replace(time=sim.time + DT, x=x))


def _record(state):
    return {"time": state.pipeline_state.time, "x": state.pipeline_state.x,
            "which": state.info["config_index"]}  # fmt: skip


def _schedule(t, p):  # ramp to p[0] over p[1] s
    a = jnp.clip(t / p[1], 0.0, 1.0)
    return jnp.stack([a * p[0], jnp.zeros(()), jnp.zeros(())])


def test_chunked_rollout_equals_one_call_and_the_recursion():
    env = _FirstOrder()
    params = np.array([[1.0, 0.3], [-0.5, 0.7], [2.0, 0.1]])
    seeds, which = np.array([3, 4, 5]), np.array([0, 1, 1])
    one = batched_rollout(env, _record, _schedule, params, seeds, 1.2, 5, config_index=which)
    seen = []
    chunked = batched_rollout(env, _record, _schedule, params, seeds, 1.2, 5, config_index=which,
                              chunk_s=0.4, on_chunk=lambda log, t: seen.append(t))  # fmt: skip
    assert seen == pytest.approx([0.4, 0.8, 1.2])
    assert one["x"].shape == chunked["x"].shape == (3, 24)
    for k in one:
        np.testing.assert_allclose(chunked[k], one[k], rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(one["which"], np.repeat(which[:, None], 24, axis=1))
    # The definition: x_{k+1} = x_k + dt (u(t_k) - x_k) / tau from the reset draw, recorded
    # after every 5th step.
    for b, (p, seed) in enumerate(zip(params, seeds, strict=True)):
        x = float(jax.random.uniform(jax.random.PRNGKey(np.uint32(seed)), (), minval=-1, maxval=1))
        xs = []
        for k in range(120):
            u = min(k * DT / p[1], 1.0) * p[0]
            x = x + DT * (u - x) / TAU
            if (k + 1) % 5 == 0:
                xs.append(x)
        np.testing.assert_allclose(one["x"][b], xs, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(one["time"][b], DT * 5 * np.arange(1, 25), atol=1e-5)


def test_chunk_must_divide_the_duration():
    with pytest.raises(ValueError, match="chunk_s=0.35"):
        batched_rollout(_FirstOrder(), _record, _schedule, np.ones((1, 2)), np.zeros(1), 1.0, 5,
                        chunk_s=0.35)  # fmt: skip
