"""Pushed Cassie: a batched MJX sweep over push direction x phase x magnitude x seed.

The main job. With ``controller: none`` (the CPU default) the robot collapses and the sweep
measures how far each push carries the CoM before it does. With ``controller: pd_alip`` the
robot walks under the virtual-constraint PD + ALIP controller of ``bttamp.control`` and the
sweep measures which pushes it survives: a first robustness heat map, before the
push-recovery behavior tree exists.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
import pydantic

from bttamp import plotting
from bttamp.config import ExperimentConfig
from bttamp.experiments.sim_config import CassieSimSection
from bttamp.results import RunDir
from bttamp.sim.cassie import CassieEnv
from bttamp.sim.push import IMPULSE, VELOCITY, Push, PushWrapper
from bttamp.sim.rollout import rollout, zero_policy
from bttamp.sweep import grid, run_sweep

__all__ = ["Config", "run"]


class Config(ExperimentConfig):
    experiment: Literal["push_demo"] = "push_demo"
    directions_deg: list[float] = [0.0, 90.0, 180.0, 270.0]  # push direction, deg from +x
    phases: list[float] = [0.1]  # trigger phase of the first step, in [0, 1)
    magnitudes: list[float] = [0.3, 0.6]  # commanded CoM velocity change, m/s
    seeds: int = pydantic.Field(1, ge=1)  # repetitions per grid point (initial-pose noise)
    kind: Literal["velocity", "impulse"] = "velocity"
    controller: Literal["none", "pd_alip"] = "none"  # zero torque, or walking (bttamp.control)
    speed: float = 0.0  # commanded forward walking speed, m/s (pd_alip only)
    trigger_step: int = pydantic.Field(0, ge=0)  # the step whose phase triggers the push
    impulse_duration: float = pydantic.Field(0.1, gt=0)  # s (impulse model only)
    duration: float = pydantic.Field(0.5, gt=0)  # simulated seconds
    record_every: int = pydantic.Field(20, ge=1)  # control steps between trace samples
    chunk_size: int = pydantic.Field(8, ge=1)  # robots per batched call
    sim: CassieSimSection = CassieSimSection()

    @pydantic.field_validator("phases")
    @classmethod
    def _phases_in_unit_interval(cls, v):
        if any(not 0.0 <= p < 1.0 for p in v):
            raise ValueError("every phase must be in [0, 1)")
        return v


def _policy(cfg: Config, env: PushWrapper):
    """(policy, initial policy state from a reset state) for the configured controller."""
    if cfg.controller == "none":
        return zero_policy(env), lambda state: None
    from bttamp.control import WalkCommand, WalkingConfig, make_walking_controller

    cassie = env.unwrapped
    ctl = make_walking_controller(cassie.mj_model, cassie.sys, WalkingConfig(law="pd"), env.dt)

    def policy(ctrl_state, state):
        t = state.pipeline_state.time
        command = WalkCommand(jnp.stack([jnp.minimum(t, 1.0) * cfg.speed, 0.0]), jnp.zeros(()))
        return ctl.step(ctrl_state, state.pipeline_state.data, command)

    return policy, lambda state: ctl.init(state.pipeline_state.data)


def _make_chunk_fn(cfg: Config, env: PushWrapper):
    steps = int(round(cfg.duration / env.dt))
    steps -= steps % cfg.record_every
    policy, policy_init = _policy(cfg, env)
    kind = IMPULSE if cfg.kind == "impulse" else VELOCITY

    def record(state):
        sim = state.pipeline_state
        com, vcom = env.unwrapped.com(sim)
        out = {"com": com, "com_vel": vcom, "fallen": sim.health.fallen}
        if cfg.record_rerun:
            out["qpos"] = sim.data.qpos
        return out

    def one(key, direction, phase, magnitude):
        push = Push.make(
            direction=direction, magnitude=magnitude, kind=kind, trigger_phase=phase,
            trigger_step=cfg.trigger_step, duration=cfg.impulse_duration,
        )  # fmt: skip
        state = env.reset(key, push)
        state, _, trace = rollout(
            env, policy, state, policy_init(state), steps, record, cfg.record_every
        )
        fell = trace["fallen"]
        sample_dt = cfg.record_every * env.dt
        ps = state.info["push"]
        return {
            "fall_time": jnp.where(fell.any(), (jnp.argmax(fell) + 1) * sample_dt, jnp.nan),
            "push_time": jnp.where(ps.started, ps.start_time, jnp.nan),
            "measured_dv_x": ps.delta_v[0],
            "measured_dv_y": ps.delta_v[1],
            "diverged": state.pipeline_state.health.nan,
            "com_trace": trace["com"],
            "com_vel_trace": trace["com_vel"],
            **({"qpos_trace": trace["qpos"]} if cfg.record_rerun else {}),
        }

    batched = jax.jit(jax.vmap(one))

    def chunk_fn(points):
        keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(points["seed"], jnp.uint32))
        out = batched(
            keys, jnp.deg2rad(points["direction_deg"]), points["phase"], points["magnitude"]
        )
        return jax.device_get(out)

    return chunk_fn, steps


def _plots(cfg: Config, out: RunDir, table: dict, pos: np.ndarray, vel: np.ndarray) -> None:
    shape = (len(cfg.directions_deg), len(cfg.phases), len(cfg.magnitudes), cfg.seeds)
    travel = table["com_travel"].reshape(shape)
    fall = np.nan_to_num(table["fall_time"], nan=cfg.duration).reshape(shape)
    who = "zero torque" if cfg.controller == "none" else f"PD+ALIP walking at {cfg.speed:g} m/s"
    title = f"Cassie, {who}, {cfg.kind} push (mean over directions and seeds)"
    survived = 1.0 - (~np.isnan(table["fall_time"])).reshape(shape).astype(float)
    out.save_figure("survival_heatmap", plotting.heatmap(
        cfg.magnitudes, cfg.phases, survived.mean(axis=(0, 3)), xlabel="push magnitude Δv (m/s)",
        ylabel="trigger phase φ", label=f"fraction still up after {cfg.duration:g} s",
        title=title, vmin=0.0, vmax=1.0,
    ))  # fmt: skip
    out.save_figure("com_travel_heatmap", plotting.heatmap(
        cfg.magnitudes, cfg.phases, travel.mean(axis=(0, 3)), xlabel="push magnitude Δv (m/s)",
        ylabel="trigger phase φ", label=f"CoM travel along the push in {cfg.duration:g} s (m)",
        title=title,
    ))  # fmt: skip
    out.save_figure("time_to_fall_polar", plotting.polar(
        np.deg2rad(cfg.directions_deg),
        {f"Δv={m:g} m/s": fall[:, :, j].mean(axis=(1, 2)) for j, m in enumerate(cfg.magnitudes)},
        label="time to fall (s) by push direction",
    ))  # fmt: skip
    shown = range(min(12, len(pos)))
    out.save_figure("com_phase_portrait", plotting.phase_portrait(
        {f"{table['direction_deg'][i]:g}°, φ={table['phase'][i]:g}, {table['magnitude'][i]:g} m/s":
         (pos[i], vel[i]) for i in shown},
        axis="push-direction", title="CoM along the push direction",
    ))  # fmt: skip


def run(cfg: Config, out: RunDir) -> dict:
    env = PushWrapper(CassieEnv(cfg.sim.env_config()))
    chunk_fn, steps = _make_chunk_fn(cfg, env)
    points = grid({
        "direction_deg": cfg.directions_deg, "phase": cfg.phases,
        "magnitude": cfg.magnitudes, "repeat": list(range(cfg.seeds)),
    })  # fmt: skip
    points["seed"] = cfg.seed * 100003 + np.arange(len(points["magnitude"]))
    tag = out.config.model_dump_json()
    table = run_sweep(chunk_fn, points, cfg.chunk_size, out.sweep_dir, tag=tag)
    traces = {k: table.pop(k) for k in list(table) if k.endswith("_trace")}
    np.savez(out.path / "traces.npz", **traces)
    heading = np.deg2rad(table["direction_deg"])[:, None]
    along = lambda x: x[..., 0] * np.cos(heading) + x[..., 1] * np.sin(heading)
    pos, vel = along(traces["com_trace"]), along(traces["com_vel_trace"])
    table["com_travel"] = pos[:, -1] - pos[:, 0]
    out.save_table("pushes", table)
    _plots(cfg, out, table, pos, vel)
    if cfg.record_rerun:
        from bttamp.recording import record_rollout

        record_rollout(out.rerun_path("rollout_0"), env.unwrapped.mj_model,
                       traces["qpos_trace"][0], cfg.record_every * env.dt, name="cassie")  # fmt: skip
    fell = ~np.isnan(table["fall_time"])
    dv_error = np.hypot(table["measured_dv_x"], table["measured_dv_y"]) - table["magnitude"]
    return {
        "robots": int(len(fell)),
        "simulated_steps_per_robot": steps,
        "fell": int(fell.sum()),
        "diverged": int(np.sum(table["diverged"])),
        "pushed": int(np.sum(~np.isnan(table["push_time"]))),
        "survival_rate": float(1.0 - fell.mean()),
        "mean_fall_time_s": float(np.nanmean(table["fall_time"])) if fell.any() else None,
        "max_com_travel_m": float(np.max(table["com_travel"])),
        "max_abs_dv_error": float(np.nanmax(np.abs(dv_error))),
    }
