"""Rollouts: ``lax.scan`` over control steps, with any controller as a pure function."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

__all__ = ["Policy", "rollout", "zero_policy"]

# policy(policy_state, env_state) -> (action, new_policy_state)
Policy = Callable[[Any, State], tuple[jax.Array, Any]]


def zero_policy(env: Env) -> Policy:
    """Zero motor torque: the robot falls (the foundation demo)."""

    def policy(carry, state):
        return jnp.zeros(env.action_size), carry

    return policy


def rollout(
    env: Env,
    policy: Policy,
    state: State,
    policy_state: Any,
    num_steps: int,
    record: Callable[[State], Any],
    record_every: int = 1,
) -> tuple[State, Any, Any]:
    """Runs ``num_steps`` control steps; records ``record(state)`` every ``record_every``.

    Pure and jittable; ``jax.vmap`` it for batches (close over ``env`` and ``policy``).

    Returns:
      (final state, final policy state, trace) where trace leaves have a leading axis of
      ``num_steps // record_every``.
    """
    if num_steps % record_every:
        raise ValueError(f"num_steps={num_steps} must be a multiple of record_every={record_every}")

    def control_step(carry, _):
        s, p = carry
        action, p = policy(p, s)
        return (env.step(s, action), p), None

    def chunk(carry, _):
        carry, _ = jax.lax.scan(control_step, carry, None, length=record_every)
        return carry, record(carry[0])

    (state, policy_state), trace = jax.lax.scan(
        chunk, (state, policy_state), None, length=num_steps // record_every
    )
    return state, policy_state, trace
