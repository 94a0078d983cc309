"""The walking controller as a brax wrapper of :class:`bttamp.sim.cassie.CassieEnv`.

``WalkingEnv(env, config)`` turns the torque-level Cassie environment (or any wrapper of
it, e.g. :class:`bttamp.sim.push.PushWrapper`) into one whose action is the high-level
walking command ``(v_x, v_y, heading)`` (m/s, m/s, rad; velocity in the heading frame).
Each control step it runs the walking controller on the true MJX state, then steps the
inner environment with the clipped motor torques. The controller state lives in
``state.info["walk"]`` (a :class:`WalkingState`), so ``bttamp.sim.rollout`` drives it with
any command policy and its ``record`` sees the controller's footstep bookkeeping.

Command policies (``bttamp.sim.rollout.Policy``: ``(params, state) -> (command, params)``)
for the thesis' experiments are built by :func:`command_policy` from a schedule
``time -> (3,) command``: :func:`ramp_command`, :func:`step_command`,
:func:`stand_walk_stand_command`, :func:`turn_command`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

from bttamp.control._kinematics import cassie_kinematics
from bttamp.control._walking import WalkCommand, WalkingConfig, make_walking_controller

__all__ = [
    "WalkLog",
    "WalkingEnv",
    "command_policy",
    "ramp_command",
    "stand_walk_stand_command",
    "step_command",
    "turn_command",
    "walk_record",
]


class WalkingEnv(Wrapper):
    """A Cassie environment driven by walking commands; ``info["walk"]`` holds the controller.

    Args:
      env: a :class:`bttamp.sim.cassie.CassieEnv` or a wrapper of one.
      config: walking controller parameters (its control period is ``env.dt``).
    """

    def __init__(self, env: Env, config: WalkingConfig | None = None):
        super().__init__(env)
        cassie = env.unwrapped
        self.walking_config = WalkingConfig() if config is None else config
        self.controller = make_walking_controller(
            cassie.mj_model, cassie.sys, self.walking_config, env.dt
        )

    @property
    def action_size(self) -> int:
        return 3  # (v_x, v_y, heading)

    def reset(self, rng: jax.Array, *args, **kwargs) -> State:
        """Resets the inner environment (extra arguments pass through) and the controller."""
        state = self.env.reset(rng, *args, **kwargs)
        info = dict(state.info)
        info["walk"] = self.controller.init(state.pipeline_state.data)
        info["command"] = jnp.zeros(3)
        return state.replace(info=info)

    def step(self, state: State, action: jax.Array) -> State:
        """``action``: (3,) command (v_x, v_y in the heading frame, m/s; heading, rad)."""
        command = WalkCommand(velocity=action[:2], heading=action[2])
        ctrl, walk = self.controller.step(state.info["walk"], state.pipeline_state.data, command)
        state = self.env.step(state, ctrl)
        info = dict(state.info)
        info["walk"] = walk
        info["command"] = action
        return state.replace(info=info)


Schedule = Callable[[jax.Array], jax.Array]  # time (s) -> (3,) command


def command_policy(schedule: Schedule):
    """A rollout policy that sends ``schedule(time)``; its policy state is unused (None)."""

    def policy(carry: Any, state: State):
        return schedule(state.pipeline_state.time), carry

    return policy


def _cmd(vx, vy, heading):
    return jnp.stack([jnp.asarray(vx, jnp.float32), jnp.asarray(vy, jnp.float32),
                      jnp.asarray(heading, jnp.float32)])  # fmt: skip


def ramp_command(speed, ramp_s, start_s=0.0, lateral=0.0) -> Schedule:
    """Forward speed ramping linearly from 0 at ``start_s`` to ``speed`` at ``start_s + ramp_s``."""

    def schedule(t):
        a = jnp.clip((t - start_s) / jnp.maximum(ramp_s, 1e-9), 0.0, 1.0)
        return _cmd(a * speed, a * lateral, 0.0)

    return schedule


def step_command(speed, start_s) -> Schedule:
    """Zero until ``start_s``, then ``speed`` (a velocity step, thesis Fig. 3.8)."""
    return lambda t: _cmd(jnp.where(t >= start_s, speed, 0.0), 0.0, 0.0)


def stand_walk_stand_command(speed, walk_s, ramp_s, stop_s) -> Schedule:
    """0 until ``walk_s``, ramp to ``speed`` over ``ramp_s``, hold, ramp back to 0 at ``stop_s``."""

    def schedule(t):
        up = jnp.clip((t - walk_s) / jnp.maximum(ramp_s, 1e-9), 0.0, 1.0)
        down = jnp.clip((t - stop_s) / jnp.maximum(ramp_s, 1e-9), 0.0, 1.0)
        return _cmd(speed * (up - down), 0.0, 0.0)

    return schedule


def turn_command(speed, yaw_rate, ramp_s, turn_s) -> Schedule:
    """Forward ramp to ``speed``; from ``turn_s`` the heading grows at ``yaw_rate`` rad/s."""

    def schedule(t):
        a = jnp.clip(t / jnp.maximum(ramp_s, 1e-9), 0.0, 1.0)
        return _cmd(a * speed, 0.0, yaw_rate * jnp.maximum(t - turn_s, 0.0))

    return schedule


class WalkLog(NamedTuple):
    """One record of a walking rollout (a leading axis per record after ``rollout``)."""

    time: jax.Array  # () s
    com: jax.Array  # (3,) m, world
    com_vel: jax.Array  # (3,) m/s, world
    pelvis_height: jax.Array  # () m
    pelvis_yaw: jax.Array  # () rad
    fallen: jax.Array  # () bool, sticky (CassieEnv health)
    ok: jax.Array  # () bool, finite state and not frozen
    stance: jax.Array  # () int32, 0 left / 1 right (controller)
    step_count: jax.Array  # () int32 (controller)
    t_step: jax.Array  # () s since the step began (controller)
    td_pos: jax.Array  # (3,) last touch-down point, m
    td_target: jax.Array  # (3,) its footstep target at touch-down, m
    target: jax.Array  # (3,) current footstep target, m
    command: jax.Array  # (3,) v_x, v_y, heading
    torque: jax.Array  # (nu,) motor torque command, N m
    sat_count: jax.Array  # (nu,) int32 cumulative saturated ticks
    outputs: jax.Array  # (9,) virtual-constraint outputs (eq. 3.8)
    outputs_des: jax.Array  # (9,) their desired values
    foot_pos: jax.Array  # (2, 3) foot points, m
    v_int: jax.Array  # (2,) speed-integral correction of the command, m/s (controller)


def walk_record(env: WalkingEnv) -> Callable[[State], WalkLog]:
    """``record`` for :func:`bttamp.sim.rollout.rollout` over a :class:`WalkingEnv`."""
    idx = env.controller.indices

    def record(state: State) -> WalkLog:
        sim, ws = state.pipeline_state, state.info["walk"]
        kin = cassie_kinematics(idx, sim.data)
        rot = kin.pelvis_rot
        return WalkLog(
            time=sim.time,
            com=kin.com,
            com_vel=kin.com_vel,
            pelvis_height=sim.data.qpos[2],
            pelvis_yaw=jnp.arctan2(rot[1, 0], rot[0, 0]),
            fallen=sim.health.fallen,
            ok=~sim.health.frozen,
            stance=ws.stance,
            step_count=ws.step_count,
            t_step=ws.t_step,
            td_pos=ws.td_pos,
            td_target=ws.td_target,
            target=ws.target,
            command=state.info["command"],
            torque=ws.torque,
            sat_count=ws.sat_count,
            outputs=ws.outputs,
            outputs_des=ws.outputs_des,
            foot_pos=kin.foot_pos,
            v_int=ws.v_int,
        )

    return record
