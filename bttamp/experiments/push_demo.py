"""Pushed Cassie: a batched MJX sweep over push direction x phase x magnitude x seed.

The main job. With ``controller: none`` (the CPU default) the robot collapses and the sweep
measures how far each push carries the CoM before it does. With ``controller: walking`` the
robot walks under a controller of ``bttamp.control`` (``walking.law`` PD or passivity,
``walking.footstep`` ALIP or heuristic) and the sweep measures which pushes it survives: a first
robustness heat map (issue 7's "0.3 m/s lateral push at a random phase"), before the
push-recovery behavior tree exists.

Trigger phases are a grid (``phase_sampling: grid``, the ``phases`` list) or drawn uniformly in
[0, 1) per trial (``uniform``: ``n_phases`` draws per direction x magnitude x seed, from
``phase_seed``). The phase is that of step ``trigger_step`` of the environment's gait clock
(time since the last touch-down over the walking controller's planned step time T at the
trial's speed, ``Push.step_duration``; at zero torque the env's ``step_duration``); the
controller's own phase ``t_step / duration`` and stance leg at the push are recorded per trial
too. ``speeds`` makes the commanded speed a sweep axis too (one batch, one compile).

Survival is "not fallen" as :class:`bttamp.sim.cassie.CassieEnv` defines it (pelvis below
``min_pelvis_height`` or tilted past ``max_tilt``, sticky) over the whole rollout; recovery is
survival and ``|mean CoM velocity - command| < recovery_tolerance`` over the last
``recovery_window`` seconds (horizontal, world frame; the heading command is 0). Rates come with
Wilson 95 % intervals (:func:`bttamp.sweep.wilson_interval`).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pydantic

from bttamp import plotting
from bttamp.config import ExperimentConfig
from bttamp.experiments.sim_config import CassieSimSection
from bttamp.experiments.walk_common import WalkingSection
from bttamp.results import RunDir
from bttamp.sim.cassie import CassieEnv
from bttamp.sim.push import IMPULSE, VELOCITY, Push, PushWrapper
from bttamp.sim.rollout import rollout, zero_policy
from bttamp.sweep import grid, run_sweep, wilson_interval

__all__ = ["Config", "run"]


class Config(ExperimentConfig):
    experiment: Literal["push_demo"] = "push_demo"
    directions_deg: list[float] = [0.0, 90.0, 180.0, 270.0]  # push direction, deg from +x
    phase_sampling: Literal["grid", "uniform"] = "grid"  # `phases`, or uniform random draws
    phases: list[float] = [0.1]  # grid: trigger phases of step `trigger_step`, in [0, 1)
    n_phases: int = pydantic.Field(10, ge=1)  # uniform: draws per direction x magnitude x seed
    phase_seed: int = 0  # uniform: seed of the phase draws
    magnitudes: list[float] = [0.3, 0.6]  # commanded CoM velocity change, m/s
    seeds: int = pydantic.Field(1, ge=1)  # repetitions per grid point (initial-pose noise)
    kind: Literal["velocity", "impulse"] = "velocity"
    controller: Literal["none", "walking"] = "none"  # zero torque, or bttamp.control walking
    walking: WalkingSection = WalkingSection()  # law, footstep planner and gait (walking only)
    speed: float = 0.0  # commanded forward walking speed, m/s (walking only)
    speeds: list[float] | None = None  # several speeds in one batch (a sweep axis); None: [speed]
    speed_ramp_s: float = pydantic.Field(1.0, ge=0)  # s, command ramp from standing to `speed`
    recovery_window: float = pydantic.Field(1.0, gt=0)  # s, speed averaged over the last window
    recovery_tolerance: float = pydantic.Field(0.1, gt=0)  # m/s, |mean v - v_cmd| to recover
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


def speeds(cfg: Config) -> list[float]:
    """The commanded speeds of the sweep, m/s."""
    return [cfg.speed] if cfg.speeds is None else list(cfg.speeds)


def step_period(cfg: Config, speed: float | None = None) -> float:
    """The walking controller's planned step time T at ``speed`` (default ``cfg.speed``), s."""
    wc = cfg.walking.walking_config()
    v = cfg.speed if speed is None else speed
    return float(np.clip(wc.step_period + wc.step_period_slope * abs(v), 0.25, 0.5))


def make_env(cfg: Config) -> PushWrapper:
    """The pushed Cassie (the walking trials' phase clock is their ``Push.step_duration``)."""
    return PushWrapper(CassieEnv(cfg.sim.env_config()))


class _PolicyState(NamedTuple):
    ctrl: object  # WalkingState, or None at zero torque
    speed: jax.Array  # () commanded forward speed of this trial, m/s
    push_phase: jax.Array  # () controller phase t_step / duration when the push began (nan)
    push_stance: jax.Array  # () int32 controller stance leg then, 0 left / 1 right (-1)
    push_step: jax.Array  # () int32 controller step count then (-1)


def _policy(cfg: Config, env: PushWrapper):
    """(policy, initial policy state from a reset state) for the configured controller.

    The policy state also keeps the controller's phase and stance at the push: the push is
    applied in the control step whose state the policy saw last, so the first tick that sees
    ``started`` reads the controller state of that step (before updating it).
    """
    no_push = (jnp.full((), jnp.nan), jnp.full((), -1, jnp.int32), jnp.full((), -1, jnp.int32))
    if cfg.controller == "none":
        zero = zero_policy(env)
        init = lambda state, speed: _PolicyState(None, speed, *no_push)
        return (lambda p, state: (zero(None, state)[0], p)), init
    from bttamp.control import WalkCommand, make_walking_controller

    cassie = env.unwrapped
    ctl = make_walking_controller(cassie.mj_model, cassie.sys, cfg.walking.walking_config(), env.dt)
    ramp = max(cfg.speed_ramp_s, 1e-9)

    def policy(p: _PolicyState, state):
        t = state.pipeline_state.time
        first = state.info["push"].started & (p.push_stance < 0)
        c = p.ctrl
        p = p._replace(
            push_phase=jnp.where(first, c.t_step / c.duration, p.push_phase),
            push_stance=jnp.where(first, c.stance, p.push_stance),
            push_step=jnp.where(first, c.step_count, p.push_step),
        )
        v = jnp.minimum(t / ramp, 1.0) * p.speed
        command = WalkCommand(jnp.stack([v, jnp.zeros(())]), jnp.zeros(()))
        torque, c = ctl.step(c, state.pipeline_state.data, command)
        return torque, p._replace(ctrl=c)

    def init(state, speed):
        return _PolicyState(ctl.init(state.pipeline_state.data), speed, *no_push)

    return policy, init


def _make_chunk_fn(cfg: Config, env: PushWrapper):
    steps = int(round(cfg.duration / env.dt))
    steps -= steps % cfg.record_every
    policy, policy_init = _policy(cfg, env)
    kind = IMPULSE if cfg.kind == "impulse" else VELOCITY

    pelvis = env.unwrapped.index.pelvis

    def record(state):
        sim = state.pipeline_state
        com, vcom = env.unwrapped.com(sim)
        up = sim.data.xmat[pelvis].reshape(3, 3)[2, 2]
        out = {
            "com": com, "com_vel": vcom, "fallen": sim.health.fallen,
            "pelvis_z": sim.data.qpos[2], "tilt": jnp.arccos(jnp.clip(up, -1.0, 1.0)),
        }  # fmt: skip
        if cfg.record_rerun:
            out["qpos"] = sim.data.qpos
        return out

    def one(key, direction, phase, magnitude, speed, period):
        push = Push.make(
            direction=direction, magnitude=magnitude, kind=kind, trigger_phase=phase,
            trigger_step=cfg.trigger_step, duration=cfg.impulse_duration, step_duration=period,
        )  # fmt: skip
        state = env.reset(key, push)
        state, pstate, trace = rollout(
            env, policy, state, policy_init(state, speed), steps, record, cfg.record_every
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
            "push_ctrl_phase": pstate.push_phase,
            "push_stance": pstate.push_stance,
            "push_ctrl_step": pstate.push_step,
            "com_trace": trace["com"],
            "com_vel_trace": trace["com_vel"],
            "pelvis_z_trace": trace["pelvis_z"],
            "tilt_trace": trace["tilt"],
            **({"qpos_trace": trace["qpos"]} if cfg.record_rerun else {}),
        }

    batched = jax.jit(jax.vmap(one))

    def chunk_fn(points):
        keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(points["seed"], jnp.uint32))
        f = lambda k: jnp.asarray(points[k], jnp.float32)
        out = batched(
            keys, jnp.deg2rad(f("direction_deg")), f("phase"), f("magnitude"), f("speed"),
            f("step_period_s"),
        )  # fmt: skip
        return jax.device_get(out)

    return chunk_fn, steps


def sweep_points(cfg: Config) -> dict[str, np.ndarray]:
    """The trials: direction x phase slot x magnitude x repeat, with a trigger phase and seed each.

    ``grid``: slot i pushes at ``phases[i]``; ``uniform``: every trial draws its own phase in
    [0, 1) (rounded down to 1e-4, so float32 keeps it below 1) from ``phase_seed``. Every trial
    has its own reset seed (initial-pose noise), ``seed * 100003 + row``.
    """
    slots = len(cfg.phases) if cfg.phase_sampling == "grid" else cfg.n_phases
    points = grid({
        "speed": speeds(cfg), "direction_deg": cfg.directions_deg,
        "phase_slot": list(range(slots)), "magnitude": cfg.magnitudes,
        "repeat": list(range(cfg.seeds)),
    })  # fmt: skip
    n = len(points["magnitude"])
    if cfg.phase_sampling == "grid":
        points["phase"] = np.asarray(cfg.phases, np.float64)[points["phase_slot"]]
    else:
        draws = np.random.default_rng(cfg.phase_seed).uniform(0.0, 1.0, n)
        points["phase"] = np.floor(draws * 1e4) / 1e4
    points["seed"] = cfg.seed * 100003 + np.arange(n)
    walking = cfg.controller == "walking"  # zero torque: the env's gait clock (-1)
    points["step_period_s"] = np.asarray(
        [step_period(cfg, v) if walking else -1.0 for v in points["speed"]]
    )
    return points


def phase_bins(cfg: Config, phase: np.ndarray) -> tuple[list[float], np.ndarray]:
    """(row labels, row index of each trial): the grid phases, or 10 bins of [0, 1) (centres)."""
    if cfg.phase_sampling == "grid":
        labels = sorted(set(float(p) for p in cfg.phases))
        return labels, np.searchsorted(np.asarray(labels), phase)
    edges = np.linspace(0.0, 1.0, 11)
    index = np.clip(np.searchsorted(edges, phase, side="right") - 1, 0, 9)
    return [round(float(c), 3) for c in 0.5 * (edges[:-1] + edges[1:])], index


def binned_mean(values, rows, cols, n_rows: int, n_cols: int) -> np.ndarray:
    """(n_rows, n_cols) mean of ``values`` over the trials in each cell; nan where none."""
    total = np.zeros((n_rows, n_cols))
    count = np.zeros((n_rows, n_cols))
    np.add.at(total, (rows, cols), np.asarray(values, float))
    np.add.at(count, (rows, cols), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def speed_recovery(
    cfg: Config, com_vel: np.ndarray, sample_dt: float, speed
) -> dict[str, np.ndarray]:
    """Mean horizontal CoM velocity over the last ``recovery_window`` s and its error, per trial.

    Args:
      com_vel: (trials, samples, 3) world CoM velocity, sample k taken at (k + 1) sample_dt.
      speed: () or (trials,) commanded forward speed (world x; heading command 0), m/s.
    """
    times = sample_dt * np.arange(1, com_vel.shape[1] + 1)
    last = times > times[-1] - cfg.recovery_window + 1e-9
    v = com_vel[:, last, :2].mean(axis=1)
    error = np.hypot(v[:, 0] - np.asarray(speed), v[:, 1])
    return {"vx_last": v[:, 0], "vy_last": v[:, 1], "speed_error_last": error}


def _who(cfg: Config, speed: float) -> str:
    if cfg.controller == "none":
        return "zero torque"
    w = cfg.walking
    return f"{w.law.upper()}+{w.footstep.upper()} walking at {speed:g} m/s"


def _plots(cfg: Config, out: RunDir, table: dict, pos: np.ndarray, vel: np.ndarray) -> None:
    """The heat maps etc.; with several ``speeds`` one set per speed (suffix ``_v<speed>``)."""
    all_speeds = speeds(cfg)
    for v in all_speeds:
        keep = table["speed"] == v
        part = {k: np.asarray(c)[keep] for k, c in table.items()}
        suffix = "" if len(all_speeds) == 1 else f"_v{v:g}".replace(".", "p")
        _plots_one(cfg, out, part, pos[keep], vel[keep], v, suffix)


def _plots_one(cfg, out, table, pos, vel, speed, suffix) -> None:
    save = lambda name, fig: out.save_figure(name + suffix, fig)
    labels, rows = phase_bins(cfg, table["phase"])
    mags = sorted(set(float(m) for m in cfg.magnitudes))
    dirs = sorted(set(float(d) for d in cfg.directions_deg))
    mag_col = np.searchsorted(np.asarray(mags), table["magnitude"])
    dir_col = np.searchsorted(np.asarray(dirs), table["direction_deg"])
    survived = np.isnan(table["fall_time"]).astype(float)
    what = "grid" if cfg.phase_sampling == "grid" else "uniform random, binned"
    title = f"Cassie, {_who(cfg, speed)}, {cfg.kind} push"
    ylabel = f"trigger phase φ of step {cfg.trigger_step} ({what})"
    up = f"fraction still up after {cfg.duration:g} s"
    nr = len(labels)
    save("survival_heatmap", plotting.heatmap(
        mags, labels, binned_mean(survived, rows, mag_col, nr, len(mags)),
        xlabel="push magnitude Δv (m/s)", ylabel=ylabel, label=up,
        title=title + " (all directions)", vmin=0.0, vmax=1.0,
    ))  # fmt: skip
    save("survival_phase_direction", plotting.heatmap(
        dirs, labels, binned_mean(survived, rows, dir_col, nr, len(dirs)),
        xlabel="push direction (deg from +x; 90 = left)", ylabel=ylabel, label=up,
        title=title + " (all magnitudes)", vmin=0.0, vmax=1.0,
    ))  # fmt: skip
    if "recovered" in table:
        save("recovery_phase_direction", plotting.heatmap(
            dirs, labels, binned_mean(table["recovered"], rows, dir_col, nr, len(dirs)),
            xlabel="push direction (deg from +x; 90 = left)", ylabel=ylabel,
            label=f"up and |v - v_cmd| < {cfg.recovery_tolerance:g} m/s over the last "
            f"{cfg.recovery_window:g} s", title=title + " (all magnitudes)", vmin=0.0, vmax=1.0,
        ))  # fmt: skip
        save("recovery_heatmap", plotting.heatmap(
            mags, labels, binned_mean(table["recovered"], rows, mag_col, nr, len(mags)),
            xlabel="push magnitude Δv (m/s)", ylabel=ylabel,
            label=f"recovered (|v - v_cmd| < {cfg.recovery_tolerance:g} m/s)",
            title=title + " (all directions)", vmin=0.0, vmax=1.0,
        ))  # fmt: skip
    save("com_travel_heatmap", plotting.heatmap(
        mags, labels, binned_mean(table["com_travel"], rows, mag_col, nr, len(mags)),
        xlabel="push magnitude Δv (m/s)", ylabel=ylabel,
        label=f"CoM travel along the push in {cfg.duration:g} s (m)", title=title,
    ))  # fmt: skip
    fall = np.nan_to_num(table["fall_time"], nan=cfg.duration)
    n_dir = len(dirs)
    save("time_to_fall_polar", plotting.polar(
        np.deg2rad(dirs),
        {f"Δv={m:g} m/s": binned_mean(fall, dir_col, mag_col, n_dir, len(mags))[:, j]
         for j, m in enumerate(mags)},
        label="time to fall (s) by push direction",
    ))  # fmt: skip
    shown = range(min(12, len(pos)))
    save("com_phase_portrait", plotting.phase_portrait(
        {f"{table['direction_deg'][i]:g}°, φ={table['phase'][i]:.3g}, {table['magnitude'][i]:g} m/s":
         (pos[i], vel[i]) for i in shown},
        axis="push-direction", title="CoM along the push direction",
    ))  # fmt: skip


def _rate(k: int, n: int) -> dict:
    lo, hi = wilson_interval(k, n)
    return {"n": n, "k": k, "rate": k / n if n else None, "wilson95": [lo, hi]}


def _walking_metrics(cfg: Config, table: dict) -> dict:
    """Survival and recovery overall, per direction, per push side; the follow-up time."""
    up = np.isnan(table["fall_time"])
    rec = table["recovered"].astype(bool)
    side = table["push_side"]
    by_dir = {}
    for d in sorted(set(float(x) for x in table["direction_deg"])):
        m = table["direction_deg"] == d
        by_dir[f"{d:g}"] = {"survived": _rate(int(up[m].sum()), int(m.sum())),
                            "recovered": _rate(int(rec[m].sum()), int(m.sum()))}  # fmt: skip
    by_side = {}
    for code, name in ((1, "toward_stance_foot"), (0, "toward_swing_foot")):
        m = side == code
        if m.any():
            by_side[name] = {"survived": _rate(int(up[m].sum()), int(m.sum())),
                             "recovered": _rate(int(rec[m].sum()), int(m.sum()))}  # fmt: skip
    pushed = ~np.isnan(table["push_time"])
    follow = table["follow_s"][pushed]
    err = table["speed_error_last"][up]
    return {
        "survival": _rate(int(up.sum()), len(up)),
        "recovery": _rate(int(rec.sum()), len(rec)),
        "by_direction_deg": by_dir,
        "by_push_side": by_side,
        "min_follow_s": float(follow.min()) if follow.size else None,
        "push_time_s": [float(np.nanmin(table["push_time"])), float(np.nanmax(table["push_time"]))]
        if pushed.any() else None,
        "survivor_speed_error_last_mps": {
            "median": float(np.median(err)), "max": float(np.max(err)),
        } if err.size else None,
    }  # fmt: skip


def run(cfg: Config, out: RunDir) -> dict:
    env = make_env(cfg)
    chunk_fn, steps = _make_chunk_fn(cfg, env)
    points = sweep_points(cfg)
    tag = out.config.model_dump_json()
    table = run_sweep(chunk_fn, points, cfg.chunk_size, out.sweep_dir, tag=tag)
    traces = {k: table.pop(k) for k in list(table) if k.endswith("_trace")}
    np.savez(out.path / "traces.npz", **traces)
    heading = np.deg2rad(table["direction_deg"])[:, None]
    along = lambda x: x[..., 0] * np.cos(heading) + x[..., 1] * np.sin(heading)
    pos, vel = along(traces["com_trace"]), along(traces["com_vel_trace"])
    table["com_travel"] = pos[:, -1] - pos[:, 0]
    fell = ~np.isnan(table["fall_time"])
    walking = cfg.controller == "walking"
    if walking:
        sample_dt = cfg.record_every * env.dt
        table.update(speed_recovery(cfg, traces["com_vel_trace"], sample_dt, table["speed"]))
        table["recovered"] = ~fell & (table["speed_error_last"] < cfg.recovery_tolerance)
        table["follow_s"] = cfg.duration - table["push_time"]
        lateral = np.sin(np.deg2rad(table["direction_deg"]))
        left_stance = table["push_stance"] == 0  # the left foot is on the +y side
        toward = ((lateral > 0.5) & left_stance) | ((lateral < -0.5) & ~left_stance)
        known = (np.abs(lateral) > 0.5) & (table["push_stance"] >= 0)
        table["push_side"] = np.where(known, toward.astype(int), -1)
        after = traces["pelvis_z_trace"].shape[1]
        t = sample_dt * np.arange(1, after + 1)
        post = t[None, :] >= np.nan_to_num(table["push_time"], nan=np.inf)[:, None]
        table["max_tilt_after_push_deg"] = np.rad2deg(
            np.where(post, traces["tilt_trace"], 0.0).max(axis=1)
        )
        table["min_pelvis_z_after_push"] = np.where(post, traces["pelvis_z_trace"], np.inf).min(
            axis=1
        )
    out.save_table("pushes", table)
    _plots(cfg, out, table, pos, vel)
    if cfg.record_rerun:
        from bttamp.recording import record_rollout

        record_rollout(out.rerun_path("rollout_0"), env.unwrapped.mj_model,
                       traces["qpos_trace"][0], cfg.record_every * env.dt, name="cassie")  # fmt: skip
    dv_error = np.hypot(table["measured_dv_x"], table["measured_dv_y"]) - table["magnitude"]
    metrics = {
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
    if walking:
        metrics["step_period_s"] = {f"{v:g}": step_period(cfg, v) for v in speeds(cfg)}
        metrics.update(_walking_metrics(cfg, table))
        if len(speeds(cfg)) > 1:
            metrics["by_speed"] = {
                f"{v:g}": _walking_metrics(
                    cfg, {k: c[table["speed"] == v] for k, c in table.items()}
                )
                for v in speeds(cfg)
            }
    return metrics
