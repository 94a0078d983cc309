"""A minimal closed loop (controller, then ``mjx.step``) for controller development.

``bttamp.sim.cassie`` (issue 6) owns the environment; this loop only exists so the
controllers, their tests and the walking experiments run on MJX without it. It is a
``lax.scan`` over control ticks with ``substeps`` physics steps per tick; wrap it in
``jax.vmap`` for batches.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from bttamp.control._kinematics import cassie_kinematics
from bttamp.control._walking import WalkCommand, WalkingController, WalkingState
from bttamp.sim import cassie_constants as names


class WalkLog(NamedTuple):
    """Per-record quantities of a walking rollout (leading axis: records)."""

    time: jax.Array  # s
    com: jax.Array  # (3,) m
    com_vel: jax.Array  # (3,) m/s
    pelvis_height: jax.Array  # m
    pelvis_tilt: jax.Array  # angle between pelvis z and world z, rad
    stance: jax.Array  # int32
    step_count: jax.Array  # int32
    td_pos: jax.Array  # (3,) last touch-down point, m
    td_target: jax.Array  # (3,) its target, m
    command: jax.Array  # (3,) vx, vy, heading
    torque: jax.Array  # (nu,) motor torque, N m
    sat_count: jax.Array  # (nu,) cumulative saturated ticks
    ok: jax.Array  # bool: finite state
    outputs: jax.Array  # (9,) virtual-constraint outputs
    outputs_des: jax.Array  # (9,) their desired values
    foot_pos: jax.Array  # (2, 3) foot points, m


def home_data(model: mujoco.MjModel, mx: mjx.Model) -> mjx.Data:
    """``mjx.Data`` at the home keyframe with kinematics computed (``mjx.forward``)."""
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key(names.HOME_KEY).id)
    mujoco.mj_forward(model, d)
    return mjx.forward(mx, mjx.put_data(model, d))


def simulate(
    mx: mjx.Model,
    controller: WalkingController,
    data: mjx.Data,
    state: WalkingState,
    command_fn: Callable[[jax.Array, Any], WalkCommand],
    command_params: Any,
    n_records: int,
    ticks_per_record: int,
    substeps: int = 1,
    perturb_fn: Callable[[mjx.Data, jax.Array], mjx.Data] | None = None,
) -> tuple[tuple[mjx.Data, WalkingState], WalkLog]:
    """Runs ``n_records * ticks_per_record`` control ticks, logging once per record.

    Args:
      command_fn: (time s, command_params) -> WalkCommand.
      perturb_fn: optional (data, time) -> data applied before every tick (pushes).
    """
    idx = controller.indices

    def tick(carry, _):
        d, cs = carry
        if perturb_fn is not None:
            d = perturb_fn(d, d.time)
        cmd = command_fn(d.time, command_params)
        ctrl, cs = controller.step(cs, d, cmd)
        d = d.replace(ctrl=ctrl)
        d = jax.lax.fori_loop(0, substeps, lambda _, x: mjx.step(mx, x), d)
        return (d, cs), None

    def record(carry, _):
        carry, _ = jax.lax.scan(tick, carry, None, length=ticks_per_record)
        d, cs = carry
        kin = cassie_kinematics(idx, d)
        cmd = command_fn(d.time, command_params)
        zaxis = kin.pelvis_rot[:, 2]
        log = WalkLog(
            time=d.time,
            com=kin.com,
            com_vel=kin.com_vel,
            pelvis_height=d.xpos[idx.pelvis_body, 2],
            pelvis_tilt=jnp.arccos(jnp.clip(zaxis[2], -1.0, 1.0)),
            stance=cs.stance,
            step_count=cs.step_count,
            td_pos=cs.td_pos,
            td_target=cs.td_target,
            command=jnp.concatenate([cmd.velocity, cmd.heading[None]]),
            torque=cs.torque,
            sat_count=cs.sat_count,
            ok=jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel)),
            outputs=cs.outputs,
            outputs_des=cs.outputs_des,
            foot_pos=kin.foot_pos,
        )
        return carry, log

    return jax.lax.scan(record, (data, state), None, length=n_records)
