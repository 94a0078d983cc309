"""Shared pieces of the walking experiments (walk_steady, walk_step, walk_sweep, walk_footsteps).

The config section :class:`WalkingSection` maps onto :class:`bttamp.control.WalkingConfig`;
:func:`batched_walks` runs one ``jit(vmap(rollout))`` of :class:`bttamp.control.WalkingEnv`
over a batch of command-schedule parameters and seeds and returns the NumPy logs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
import pydantic

from bttamp.config import Section

__all__ = ["WalkingSection", "batched_rollout", "batched_walks", "split_log"]


class WalkingSection(Section):
    """Walking controller settings (see :class:`bttamp.control.WalkingConfig`).

    A field left at None takes the ``WalkingConfig.for_law(law)`` default (one place for the
    defaults: the shared fields, then ``bttamp.control.LAW_DEFAULTS``). The shared fields here
    apply to every law; the ``passivity_*`` fields to the passivity law only (over the shared
    ones), so one config runs both laws with their own settings (``walk_sweep``).
    """

    law: Literal["pd", "passivity"] = "pd"
    footstep: Literal["alip", "heuristic"] = "alip"
    step_period: float | None = pydantic.Field(None, gt=0)  # s, T at zero speed
    step_period_slope: float | None = None  # s per m/s of commanded speed
    step_width: float | None = pydantic.Field(None, gt=0)  # m
    torso_pitch: float | None = None  # rad, + nose down
    max_step: float | None = pydantic.Field(None, gt=0)  # m
    swing_phase_scale: float | None = pydantic.Field(None, gt=0, le=1)
    alip_vz: float | None = None  # weight of v_z in eq. 4.7-4.8
    speed_integral_gain: float | None = pydantic.Field(None, ge=0)  # 1/s
    speed_integral_limit: float | None = pydantic.Field(None, ge=0)  # m/s
    speed_integral_lateral_gain: float | None = pydantic.Field(None, ge=0)  # 1/s, lateral part
    speed_integral_hold_rate: float | None = pydantic.Field(None, gt=0)  # m/s^2, ramp hold
    first_step_alip: bool | None = None  # first step timed to end on the lateral ALIP orbit
    step_timing: bool | None = None  # shorten a step whose footstep leaves the lateral range
    step_timing_min_left: float | None = pydantic.Field(None, gt=0)  # s
    step_timing_tol: float | None = pydantic.Field(None, ge=0)  # m
    passivity_step_period: float | None = pydantic.Field(None, gt=0)  # s, passivity T at 0 m/s
    passivity_step_period_slope: float | None = None  # s per m/s, passivity law
    passivity_max_step: float | None = pydantic.Field(None, gt=0)  # m, passivity law

    def walking_config(self, **override):
        """The ``WalkingConfig`` of ``override.get("law", self.law)``."""
        from bttamp.control import WalkingConfig

        fields = {f.name for f in dataclasses.fields(WalkingConfig)}
        dump = self.model_dump()
        law = override.pop("law", self.law)
        kw = {k: v for k, v in dump.items() if k in fields and v is not None and k != "law"}
        if law == "passivity":
            for k, v in dump.items():
                if k.startswith("passivity_") and v is not None:
                    kw[k.removeprefix("passivity_")] = v
        return WalkingConfig.for_law(law, **{**kw, **override})


class _SelectController:
    """The walking controller of ``envs[i]`` for the robots whose ``info["config_index"] == i``.

    Every controller runs each tick (under ``vmap`` a per-robot ``lax.switch`` is a select
    anyway) and one inner environment step follows, so several control laws share one batched
    rollout and one compile: on a GPU, where a small batch costs about as much as one robot,
    this halves the sweep's wall time against one rollout per law.
    """

    def __init__(self, envs):
        self.envs, self.env, self.dt = envs, envs[0].env, envs[0].dt
        self.controller = envs[0].controller

    def reset(self, rng, *args):
        return self.envs[0].reset(rng, *args)

    def step(self, state, action):
        from bttamp.control import WalkCommand

        command = WalkCommand(velocity=action[:2], heading=action[2])
        data, walk = state.pipeline_state.data, state.info["walk"]
        outs = [e.controller.step(walk, data, command) for e in self.envs]
        which = state.info["config_index"]
        ctrl, walk = jax.tree.map(
            lambda *xs: jnp.select([which == i for i in range(len(xs))], xs), *outs
        )
        state = self.env.step(state, ctrl)
        return state.replace(info={**state.info, "walk": walk, "command": action})


def batched_walks(
    inner_env,
    walking_config,
    schedule: Callable[[jax.Array, jax.Array], jax.Array],
    params: np.ndarray,
    seeds: np.ndarray,
    duration_s: float,
    record_every: int,
    reset_args: Callable[[jax.Array], tuple] | None = None,
    config_index: np.ndarray | None = None,
    chunk_s: float | None = None,
    on_chunk: Callable[[object, float], None] | None = None,
):
    """Walks a batch: robot i follows ``schedule(time, params[i])`` from seed ``seeds[i]``.

    Args:
      inner_env: a ``CassieEnv`` or a wrapper of it (e.g. ``PushWrapper``).
      walking_config: a ``WalkingConfig``, or a sequence of them with ``config_index``.
      schedule: (time s, params row) -> (3,) command (v_x, v_y, heading).
      params: (batch, k) schedule parameters.
      seeds: (batch,) integer seeds of the environment resets.
      reset_args: optional params row -> extra arguments of ``inner_env.reset``.
      config_index: (batch,) int, robot i runs ``walking_config[config_index[i]]`` (all the
        controllers in one rollout, see ``_SelectController``).
      chunk_s: simulated seconds per jitted call (None: the whole run in one call). Every
        chunk reuses one compile; a long run then reports progress and a cut run keeps the
        chunks it finished (``on_chunk``).
      on_chunk: called after each chunk with (the NumPy log so far, simulated seconds done).

    Returns:
      ``WalkLog`` of NumPy arrays with leading axes (batch, records).
    """
    from bttamp.control import WalkingEnv, walk_record

    if config_index is None:
        env = WalkingEnv(inner_env, walking_config)
    else:
        if len(config_index) != len(seeds) or not 0 <= min(config_index) <= max(config_index) < len(
            walking_config
        ):
            raise ValueError(
                f"walk_common.batched_walks: config_index {list(config_index)} must give one "
                f"index in [0, {len(walking_config)}) per robot ({len(seeds)})"
            )
        env = _SelectController([WalkingEnv(inner_env, c) for c in walking_config])
    return batched_rollout(env, walk_record(env), schedule, params, seeds, duration_s,
                           record_every, reset_args, config_index, chunk_s, on_chunk)  # fmt: skip


def batched_rollout(
    env,
    record: Callable,
    schedule: Callable[[jax.Array, jax.Array], jax.Array],
    params: np.ndarray,
    seeds: np.ndarray,
    duration_s: float,
    record_every: int,
    reset_args: Callable[[jax.Array], tuple] | None = None,
    config_index: np.ndarray | None = None,
    chunk_s: float | None = None,
    on_chunk: Callable[[object, float], None] | None = None,
):
    """The rollout of :func:`batched_walks` for any brax-style ``env`` whose action is the
    schedule's command and whose ``state.pipeline_state.time`` is the time (s): ``jit(vmap)``
    of reset + ``bttamp.sim.rollout.rollout`` in one call, or in chunks of ``chunk_s``
    simulated seconds (one compile for every chunk; the chunked log equals the unchunked
    one, ``tests/control/test_walk_common.py``). ``info["config_index"]`` of robot i is
    ``config_index[i]`` (0 when None). Returns the NumPy trace of ``record`` (batch, records).
    """
    from bttamp.control import command_policy
    from bttamp.sim.rollout import rollout

    if config_index is None:
        config_index = np.zeros(len(seeds), np.int32)
    steps = int(round(duration_s / env.dt))
    steps -= steps % record_every

    chunk = steps if chunk_s is None else int(round(chunk_s / env.dt))
    chunk = max(record_every, chunk - chunk % record_every)
    if steps % chunk:
        raise ValueError(
            f"walk_common.batched_walks: chunk_s={chunk_s} s must divide duration_s={duration_s} s "
            f"into whole chunks of {record_every}-tick records"
        )

    def start(p, seed, which):
        args = () if reset_args is None else reset_args(p)
        state = env.reset(jax.random.PRNGKey(seed), *args)
        return state.replace(info={**state.info, "config_index": which})

    def advance(p, state):
        policy = command_policy(lambda t: schedule(t, p))
        state, _, trace = rollout(env, policy, state, None, chunk, record, record_every)
        return state, trace

    args = (jnp.asarray(params, jnp.float32), jnp.asarray(seeds, jnp.uint32),
            jnp.asarray(config_index, jnp.int32))  # fmt: skip
    if chunk == steps and on_chunk is None:  # one call: reset and rollout in one compile
        trace = jax.jit(jax.vmap(lambda p, s, w: advance(p, start(p, s, w))[1]))(*args)
        return jax.tree.map(np.asarray, trace)
    p, state = args[0], jax.jit(jax.vmap(start))(*args)
    advance = jax.jit(jax.vmap(advance))
    traces = []
    for k in range(steps // chunk):
        state, trace = advance(p, state)
        traces.append(jax.tree.map(np.asarray, trace))
        if on_chunk is not None:
            done = jax.tree.map(lambda *xs: np.concatenate(xs, axis=1), *traces)
            on_chunk(done, (k + 1) * chunk * env.dt)
    return jax.tree.map(lambda *xs: np.concatenate(xs, axis=1), *traces)


def split_log(log, i: int):
    """Robot ``i`` of a batched NumPy ``WalkLog``."""
    return jax.tree.map(lambda x: x[i], log)
