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


_SECTION_KEYS = ("step_timing", "step_timing_min_left", "step_timing_tol",
                 "speed_integral_lateral_gain")  # fmt: skip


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
    # Several trigger steps as a sweep axis (e.g. [6, 7]: a right- and a left-stance step, so
    # the push side is random too); None: [trigger_step].
    trigger_steps: list[pydantic.NonNegativeInt] | None = None
    # Physics: "mjx" (the batched MJX env) or "c" (C MuJoCo, walking only: the robots are
    # stepped one by one on the CPU, the controller jitted and vmapped over them on MJX
    # quantities recomputed from the C states; the push triggers on the controller's own
    # phase t_step / duration of step `trigger_step`; ~20x cheaper than MJX on a CPU).
    plant: Literal["mjx", "c"] = "mjx"
    # Old spellings of walking.step_timing, walking.step_timing_min_left, walking.step_timing_tol
    # and walking.speed_integral_lateral_gain (configs and results written before session 6):
    # a value here moves into the `walking` section (an error if that sets it too).
    step_timing: bool | None = None
    step_timing_min_left: float | None = pydantic.Field(None, gt=0)  # s
    step_timing_tol: float | None = pydantic.Field(None, ge=0)  # m
    speed_integral_lateral_gain: float | None = pydantic.Field(None, ge=0)  # 1/s
    impulse_duration: float = pydantic.Field(0.1, gt=0)  # s (impulse model only)
    duration: float = pydantic.Field(0.5, gt=0)  # simulated seconds
    record_every: int = pydantic.Field(20, ge=1)  # control steps between trace samples
    chunk_size: int = pydantic.Field(8, ge=1)  # robots per batched call
    sim: CassieSimSection = CassieSimSection()

    @pydantic.model_validator(mode="before")
    @classmethod
    def _walking_keys_into_section(cls, data):
        if not isinstance(data, dict) or not any(data.get(k) is not None for k in _SECTION_KEYS):
            return data
        data = dict(data)
        walking = data.get("walking", {})
        walking = walking.model_dump() if isinstance(walking, WalkingSection) else dict(walking)
        for k in _SECTION_KEYS:
            v = data.pop(k, None)
            if v is None:
                continue
            if walking.get(k) is not None and walking[k] != v:
                raise ValueError(
                    f"push_demo: {k}={v!r} and walking.{k}={walking[k]!r}: set walking.{k} "
                    "only (the top-level key is its old spelling)"
                )
            walking[k] = v
        data["walking"] = walking
        return data

    @pydantic.field_validator("phases")
    @classmethod
    def _phases_in_unit_interval(cls, v):
        if any(not 0.0 <= p < 1.0 for p in v):
            raise ValueError("every phase must be in [0, 1)")
        return v


def trigger_steps(cfg: Config) -> list[int]:
    """The trigger steps of the sweep."""
    return [cfg.trigger_step] if cfg.trigger_steps is None else list(cfg.trigger_steps)


def speeds(cfg: Config) -> list[float]:
    """The commanded speeds of the sweep, m/s."""
    return [cfg.speed] if cfg.speeds is None else list(cfg.speeds)


def step_period(cfg: Config, speed: float | None = None) -> float:
    """The walking controller's planned step time T at ``speed`` (default ``cfg.speed``), s."""
    wc = cfg.walking.walking_config()
    v = cfg.speed if speed is None else speed
    return float(np.clip(wc.step_period + wc.step_period_slope * abs(v), 0.25, 0.5))


def walking_config(cfg: Config):
    """The trials' ``WalkingConfig``: the ``walking`` section (the old top-level step-timing
    and lateral-gain keys have been moved into it by the config's validator)."""
    return cfg.walking.walking_config()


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
    ctl = make_walking_controller(cassie.mj_model, cassie.sys, walking_config(cfg), env.dt)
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

    def one(key, direction, phase, magnitude, speed, period, trigger_step):
        push = Push.make(
            direction=direction, magnitude=magnitude, kind=kind, trigger_phase=phase,
            trigger_step=trigger_step, duration=cfg.impulse_duration, step_duration=period,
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
            f("step_period_s"), jnp.asarray(points["trigger_step"], jnp.int32),
        )  # fmt: skip
        return jax.device_get(out)

    return chunk_fn, steps


def sweep_points(cfg: Config) -> dict[str, np.ndarray]:
    """The trials: speed x direction x trigger step x phase slot x magnitude x repeat, with a
    trigger phase and seed each.

    ``grid``: slot i pushes at ``phases[i]``; ``uniform``: every trial draws its own phase in
    [0, 1) (rounded down to 1e-4, so float32 keeps it below 1) from ``phase_seed``. Every trial
    has its own reset seed (initial-pose noise), ``seed * 100003 + row``.
    """
    slots = len(cfg.phases) if cfg.phase_sampling == "grid" else cfg.n_phases
    points = grid({
        "speed": speeds(cfg), "direction_deg": cfg.directions_deg,
        "trigger_step": trigger_steps(cfg),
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
    steps = "/".join(str(k) for k in trigger_steps(cfg))
    ylabel = f"trigger phase φ of step {steps} ({what})"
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
    if "push_side" in table and np.any(table["push_side"] >= 0):
        side_col = np.where(table["push_side"] >= 0, table["push_side"], 0)
        known = table["push_side"] >= 0
        for name, values in (("survival", survived), ("recovery", table.get("recovered"))):
            if values is None:
                continue
            save(f"{name}_phase_side", plotting.heatmap(
                [0, 1], labels,
                binned_mean(np.asarray(values, float)[known], rows[known], side_col[known], nr, 2),
                xlabel="0: toward the swing foot, 1: toward the stance foot", ylabel=ylabel,
                label=up if name == "survival" else f"recovered (|v - v_cmd| < "
                f"{cfg.recovery_tolerance:g} m/s)", title=f"{_who(cfg, speed)}: push side",
                vmin=0.0, vmax=1.0,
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


def _make_c_plant_chunk_fn(cfg: Config):
    """(chunk_fn, control steps, control dt) of the C-MuJoCo plant (``plant: c``).

    Each control tick: the jitted, vmapped walking controller reads MJX kinematics,
    composite inertia and bias forces recomputed from the C states (as
    ``scripts/walk_passivity_cplant.py``), the push starts when the controller's step count is
    the trial's trigger step and its phase ``t_step / duration`` reaches the trigger phase (or
    the step ended first), then every robot still up takes ``control_dt / timestep`` C MuJoCo
    steps. A velocity push adds Δv to the floating base's linear velocity (every body gains
    Δv); an impulse applies ``M Δv / T`` to the pelvis for T. Initial-pose noise is the MJX
    env's (the same draw per seed); sensor noise is not modelled. Fall and tilt are the env's
    (``min_pelvis_height``, ``max_tilt``), sticky; a fallen robot is no longer stepped. Trace
    sample k is taken at control step (k + 1) ``record_every`` (the CoM from the controller's
    kinematics of that tick, the pelvis after the physics step).
    """
    if cfg.controller != "walking":
        raise ValueError("push_demo: plant 'c' needs controller 'walking' (config key plant)")
    import mujoco
    from mujoco import mjx

    from bttamp.control import (
        WalkCommand,
        cassie_kinematics,
        make_walking_controller,
        state_data,
    )
    from bttamp.sim import cassie_constants as names
    from bttamp.sim.cassie_model import build_model

    ecfg = cfg.sim.env_config()
    model = build_model(ecfg.model)
    substeps = max(1, int(round(ecfg.control_dt / model.opt.timestep)))
    dt = substeps * model.opt.timestep
    mx = mjx.put_model(model)
    ctl = make_walking_controller(model, mx, walking_config(cfg), dt)
    home = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, home, model.key(names.HOME_KEY).id)
    mujoco.mj_forward(model, home)
    dx0 = mjx.put_data(model, home)
    ramp = max(cfg.speed_ramp_s, 1e-9)
    steps = int(round(cfg.duration / dt))
    steps -= steps % cfg.record_every
    pelvis = int(ctl.indices.pelvis_body)
    mass = float(np.sum(model.body_mass))

    def full(qpos, qvel, t):
        return state_data(mx, dx0, qpos, qvel, t)

    def tick(cs, qpos, qvel, t, speed):
        dx = full(qpos, qvel, t)
        v = jnp.minimum(t / ramp, 1.0) * speed
        ctrl, cs = ctl.step(cs, dx, WalkCommand(jnp.stack([v, jnp.zeros(())]), jnp.zeros(())))
        kin = cassie_kinematics(ctl.indices, dx)
        return ctrl, cs, kin.com, kin.com_vel

    vtick = jax.jit(jax.vmap(tick))
    vinit = jax.jit(jax.vmap(lambda q, v: ctl.init(full(q, v, jnp.zeros(())))))

    def noise(seed):  # CassieEnv.reset's draw for this seed
        k_q = jax.random.split(jax.random.PRNGKey(seed), 4)[0]
        u = jax.random.uniform(k_q, (model.nq - 7,), minval=-1.0, maxval=1.0)
        return ecfg.init_qpos_noise * np.asarray(u, np.float64)

    def chunk_fn(points):
        n = len(points["seed"])
        ds = [mujoco.MjData(model) for _ in range(n)]
        for d, seed in zip(ds, points["seed"], strict=True):
            mujoco.mj_resetDataKeyframe(model, d, model.key(names.HOME_KEY).id)
            d.qpos[7:] += noise(int(np.uint32(seed)))
            mujoco.mj_forward(model, d)
        f32 = lambda x: jnp.asarray(np.asarray(x), jnp.float32)  # noqa: E731
        qpos = np.stack([d.qpos for d in ds])
        qvel = np.stack([d.qvel for d in ds])
        cs = vinit(f32(qpos), f32(qvel))
        speed = f32(points["speed"])
        direction = np.deg2rad(np.asarray(points["direction_deg"], np.float64))
        dv = np.asarray(points["magnitude"], np.float64)[:, None] * np.stack(
            [np.cos(direction), np.sin(direction), np.zeros(n)], axis=1
        )
        trig_step, trig_phase = np.asarray(points["trigger_step"]), np.asarray(points["phase"])
        impulse = cfg.kind == "impulse"
        started, measured = np.zeros(n, bool), np.zeros(n, bool)
        push_time, push_phase = np.full(n, np.nan), np.full(n, np.nan)
        push_stance, push_step = np.full(n, -1, np.int32), np.full(n, -1, np.int32)
        v_before, v_after = np.zeros((n, 3)), np.zeros((n, 3))
        fallen, diverged = np.zeros(n, bool), np.zeros(n, bool)
        retimed, retimed_before = np.zeros(n, np.int32), np.zeros(n, np.int32)
        rec = {k: [] for k in ("com", "com_vel", "fallen", "pelvis_z", "tilt", "qpos")}
        for i in range(steps):
            t = i * dt
            prev_duration, prev_count = np.asarray(cs.duration), np.asarray(cs.step_count)
            ctrl, cs, com, vcom = vtick(
                cs, f32(qpos), f32(qvel), jnp.full(n, t, jnp.float32), speed
            )
            ctrl, com, vcom = np.asarray(ctrl), np.asarray(com), np.asarray(vcom)
            count = np.asarray(cs.step_count)
            phase = np.asarray(cs.t_step) / np.asarray(cs.duration)
            shortened = (count == prev_count) & (np.asarray(cs.duration) < prev_duration - 1e-6)
            retimed += shortened
            retimed_before += shortened & ~started  # unpushed walking so far
            start = ~started & (np.asarray(points["magnitude"]) != 0) & (
                ((count == trig_step) & (phase >= trig_phase)) | (count > trig_step)
            )  # fmt: skip
            push_time[start], push_phase[start] = t, phase[start]
            push_stance[start], push_step[start] = np.asarray(cs.stance)[start], count[start]
            v_before[start] = vcom[start]
            started |= start
            if impulse:
                done = started & ~measured & (t - push_time >= cfg.impulse_duration + 0.5 * dt)
                v_after[done] = vcom[done]
                measured |= done
            else:
                v_after[start] = vcom[start] + dv[start]
            for b, d in enumerate(ds):
                if fallen[b]:
                    continue
                d.ctrl[:] = ctrl[b]
                if start[b] and not impulse:
                    d.qvel[0:3] += dv[b]
                active = (
                    impulse and started[b] and t - push_time[b] < cfg.impulse_duration - 0.5 * dt
                )
                d.xfrc_applied[pelvis, 0:3] = mass * dv[b] / cfg.impulse_duration if active else 0.0
                mujoco.mj_step(model, d, nstep=substeps)
                q = d.qpos
                if not np.isfinite(q).all() or not np.isfinite(d.qvel).all():
                    diverged[b] = fallen[b] = True
                    continue
                up = 1.0 - 2.0 * (q[4] ** 2 + q[5] ** 2)  # pelvis z axis, world z component
                fallen[b] = q[2] < ecfg.min_pelvis_height or up < np.cos(ecfg.max_tilt)
            qpos = np.stack([d.qpos for d in ds])
            qvel = np.stack([d.qvel for d in ds])
            if (i + 1) % cfg.record_every == 0:
                up = 1.0 - 2.0 * (qpos[:, 4] ** 2 + qpos[:, 5] ** 2)
                rec["com"].append(com)
                rec["com_vel"].append(vcom)
                rec["fallen"].append(fallen.copy())
                rec["pelvis_z"].append(qpos[:, 2].copy())
                rec["tilt"].append(np.arccos(np.clip(up, -1.0, 1.0)))
                if cfg.record_rerun:
                    rec["qpos"].append(qpos.copy())
        trace = {k: np.stack(v, axis=1) for k, v in rec.items() if v}
        fell = trace["fallen"]
        sample_dt = cfg.record_every * dt
        fall_time = np.where(fell.any(axis=1), (np.argmax(fell, axis=1) + 1) * sample_dt, np.nan)
        return {
            "fall_time": fall_time,
            "push_time": push_time,
            "measured_dv_x": np.where(measured | ~impulse, v_after[:, 0] - v_before[:, 0], np.nan),
            "measured_dv_y": np.where(measured | ~impulse, v_after[:, 1] - v_before[:, 1], np.nan),
            "diverged": diverged,
            "push_ctrl_phase": push_phase,
            "push_stance": push_stance,
            "push_ctrl_step": push_step,
            "timing_adaptations": retimed,  # control ticks that shortened the step
            "timing_adaptations_before_push": retimed_before,
            "com_trace": trace["com"],
            "com_vel_trace": trace["com_vel"],
            "pelvis_z_trace": trace["pelvis_z"],
            "tilt_trace": trace["tilt"],
            **({"qpos_trace": trace["qpos"]} if cfg.record_rerun else {}),
        }

    return chunk_fn, steps, dt


def run(cfg: Config, out: RunDir) -> dict:
    if cfg.plant == "c":
        env = None
        chunk_fn, steps, control_dt = _make_c_plant_chunk_fn(cfg)
    else:
        env = make_env(cfg)
        chunk_fn, steps = _make_chunk_fn(cfg, env)
        control_dt = env.dt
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
        sample_dt = cfg.record_every * control_dt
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
        from bttamp.sim.cassie_model import build_model

        mj_model = (
            build_model(cfg.sim.env_config().model) if env is None else env.unwrapped.mj_model
        )
        record_rollout(out.rerun_path("rollout_0"), mj_model,
                       traces["qpos_trace"][0], cfg.record_every * control_dt, name="cassie")  # fmt: skip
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
