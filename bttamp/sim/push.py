"""Push perturbations (thesis §3.5) as a wrapper around a Cassie environment.

A push has a direction (angle in the horizontal plane from +x, rad), a magnitude given
as a CoM velocity change Δv (m/s, as the thesis defines its experiments) and a trigger:
a gait phase φ within step ``trigger_step``, or a time. The phase is the environment's gait
phase (time since the last touch-down over ``CassieEnvConfig.step_duration``) or, when the
push's ``step_duration`` is > 0, time since the last touch-down over that (e.g. the planned
step time of the walking controller of that trial, so one batch can mix speeds). Two models:

* ``"velocity"``: an instantaneous jump Δv of the floating base, so every body, and hence
  the CoM, gains exactly Δv;
* ``"impulse"``: a force F = M Δv / T on the pelvis for T seconds through
  ``xfrc_applied``, like a push rig; ground contact makes the measured Δv differ.

Either way the measured CoM Δv (after minus before) is kept in :class:`PushState`. As in
MuJoCo, the kinematics in ``mjx.Data`` after a step are those of the step's start, so the
impulse's Δv is read one control step after the force ends.

The CoM velocity is computed once per control step, after the inner step, and carried in
``PushState.com_vel`` as the next step's "before" value: ``mjx.Data``'s velocity kinematics
(``cvel``) do not change between steps, so this equals recomputing it from the state the next
step receives (edits of ``qvel`` between steps are seen only after the next physics step, as
before).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import State, Wrapper
from flax import struct

from bttamp.sim.cassie import CassieEnv, CassieSim

__all__ = ["Push", "PushState", "PushWrapper", "VELOCITY", "IMPULSE"]

VELOCITY, IMPULSE = 0, 1


class Push(NamedTuple):
    """One perturbation; every field is a scalar array so grids vmap over it."""

    direction: jax.Array  # rad, 0 pushes toward +x (forward), pi/2 toward +y (left)
    magnitude: jax.Array  # m/s, commanded CoM velocity change
    kind: jax.Array  # int, VELOCITY or IMPULSE
    trigger_phase: jax.Array  # in [0, 1); used when trigger_time < 0
    trigger_step: jax.Array  # int, which step the phase refers to (0 = the first)
    trigger_time: jax.Array  # s; >= 0 triggers at this time instead of by phase
    duration: jax.Array  # s, impulse duration (ignored for VELOCITY)
    step_duration: jax.Array  # s; > 0: the phase is time since the last touch-down over this

    @classmethod
    def make(
        cls,
        direction=0.0,
        magnitude=0.0,
        kind=VELOCITY,
        trigger_phase=0.0,
        trigger_step=0,
        trigger_time=-1.0,
        duration=0.1,
        step_duration=-1.0,
    ) -> Push:
        f = lambda x: jnp.asarray(x, jnp.float32)
        i = lambda x: jnp.asarray(x, jnp.int32)
        return cls(
            f(direction), f(magnitude), i(kind), f(trigger_phase), i(trigger_step),
            f(trigger_time), f(duration), f(step_duration),
        )  # fmt: skip


@struct.dataclass
class PushState:
    push: Push
    started: jax.Array  # () bool
    start_time: jax.Array  # () s, when the push began
    vel_before: jax.Array  # (3,) m/s CoM velocity just before the push
    vel_after: jax.Array  # (3,) m/s CoM velocity right after it ended
    measured: jax.Array  # () bool, vel_after is final
    com_vel: jax.Array  # (3,) m/s CoM velocity of the state the last step (or reset) returned

    @property
    def delta_v(self) -> jax.Array:
        """(3,) measured CoM velocity change, m/s (valid once ``measured``)."""
        return self.vel_after - self.vel_before


class PushWrapper(Wrapper):
    """Applies one :class:`Push` per episode; ``state.info["push"]`` holds its PushState."""

    def __init__(self, env: CassieEnv):
        super().__init__(env)
        self._cassie: CassieEnv = env.unwrapped

    def reset(self, rng: jax.Array, push: Push | None = None) -> State:
        state = self.env.reset(rng)
        push = Push.make() if push is None else push
        zero3 = jnp.zeros(3)
        _, vcom = self._cassie.com(state.pipeline_state)
        info = dict(state.info)
        info["push"] = PushState(push, jnp.array(False), jnp.zeros(()), zero3, zero3,
                                 jnp.array(False), vcom)  # fmt: skip
        return state.replace(info=info)

    def _triggered(self, sim: CassieSim, push: Push) -> jax.Array:
        by_time = (push.trigger_time >= 0) & (sim.time >= push.trigger_time)
        own = (sim.time - sim.gait.step_start) / jnp.maximum(push.step_duration, 1e-9)
        own = jnp.clip(own, 0.0, 1.0 - 1e-6)  # as advance_gait clips the env's phase
        phase = jnp.where(push.step_duration > 0, own, sim.gait.phase)
        by_phase = (
            (push.trigger_time < 0)
            & (sim.gait.step_count == push.trigger_step)
            & (phase >= push.trigger_phase)
        )
        late = (push.trigger_time < 0) & (sim.gait.step_count > push.trigger_step)
        return (by_time | by_phase | late) & (push.magnitude != 0)

    def step(self, state: State, action: jax.Array) -> State:
        ps: PushState = state.info["push"]
        sim: CassieSim = state.pipeline_state
        push, cassie = ps.push, self._cassie
        start = ~ps.started & self._triggered(sim, push)
        vcom = ps.com_vel  # = cassie.com(sim)[1], carried from the last step (one CoM per step)
        unit = jnp.stack([jnp.cos(push.direction), jnp.sin(push.direction), 0.0])
        dv = push.magnitude * unit
        data = sim.data
        jump = start & (push.kind == VELOCITY)
        data = data.replace(qvel=data.qvel.at[0:3].add(jnp.where(jump, dv, 0.0)))
        started = ps.started | start
        start_time = jnp.where(start, sim.time, ps.start_time)
        # Half a control step of slack: float32 time must not add or drop a force step.
        half = 0.5 * cassie.dt
        active = started & (push.kind == IMPULSE) & (sim.time - start_time < push.duration - half)
        force = cassie.index.total_mass * dv / push.duration
        xfrc = data.xfrc_applied.at[cassie.index.pelvis, 0:3].set(jnp.where(active, force, 0.0))
        data = data.replace(xfrc_applied=xfrc)
        sim = sim.replace(data=data)
        state = state.replace(pipeline_state=sim)
        vel_before = jnp.where(start, vcom, ps.vel_before)
        if_jump = jnp.where(jump, vcom + dv, ps.vel_after)  # exact for the velocity model
        state = self.env.step(state, action)
        _, vcom_new = cassie.com(state.pipeline_state)
        impulse_done = (
            started & (push.kind == IMPULSE) & ~ps.measured
            & (state.pipeline_state.time - start_time >= push.duration + half)
        )  # fmt: skip
        vel_after = jnp.where(impulse_done, vcom_new, if_jump)
        measured = ps.measured | jump | impulse_done
        info = dict(state.info)
        info["push"] = PushState(
            push, started, start_time, vel_before, vel_after, measured, vcom_new
        )
        return state.replace(info=info)
