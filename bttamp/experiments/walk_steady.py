"""Steady walking of the full MJX Cassie at commanded speeds (thesis Fig. 3.7 / Fig. 4.5).

One batched rollout (``jax.vmap`` over the commanded speeds): the velocity command ramps
from standing over ``ramp_s``, then holds. Reports, per speed: fall, mean speed error after
``settle_s``, CoM sagittal velocity peak-to-valley per step, footstep error (touch-down point
vs the target at touch-down) and motor saturation.
"""

from __future__ import annotations

from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.config import ExperimentConfig
from bttamp.results import RunDir


class Config(ExperimentConfig):
    experiment: Literal["walk_steady"] = "walk_steady"
    speeds: list[float] = [0.4, 0.5, 0.6]  # commanded forward speeds, m/s (batch axis)
    duration_s: float = 10.0  # simulated time, s
    ramp_s: float = 1.0  # speed ramp from standing, s
    settle_s: float = 3.0  # metrics use t > settle_s
    law: Literal["pd", "passivity"] = "pd"
    footstep: Literal["alip", "heuristic"] = "alip"
    ticks_per_record: int = 20  # logging decimation (control runs every physics step)


def _per_step_peak_to_valley(vx: np.ndarray, steps: np.ndarray) -> float:
    ptv = [np.ptp(vx[steps == k]) for k in np.unique(steps)[1:-1] if (steps == k).sum() > 2]
    return float(np.mean(ptv)) if ptv else float("nan")


def run(cfg: Config, out: RunDir) -> dict:
    import matplotlib.pyplot as plt
    from mujoco import mjx

    from bttamp.control import WalkCommand, WalkingConfig, make_walking_controller
    from bttamp.control._loop import home_data, simulate
    from bttamp.sim.cassie_model import build_model

    model = build_model()
    mx = mjx.put_model(model)
    ctl = make_walking_controller(
        model, mx, WalkingConfig(law=cfg.law, footstep=cfg.footstep), model.opt.timestep
    )
    d0 = home_data(model, mx)
    ramp = cfg.ramp_s

    def command(t, v):
        return WalkCommand(jnp.stack([jnp.minimum(t / ramp, 1.0) * v, 0.0]), jnp.zeros(()))

    n = int(round(cfg.duration_s / (cfg.ticks_per_record * model.opt.timestep)))
    sim = jax.jit(
        jax.vmap(
            lambda v: simulate(mx, ctl, d0, ctl.init(d0), command, v, n, cfg.ticks_per_record)[1]
        )
    )
    log = jax.tree.map(np.asarray, sim(jnp.asarray(cfg.speeds, jnp.float32)))
    rows: dict[str, list] = {
        k: []
        for k in (
            "speed",
            "fell",
            "fall_time",
            "speed_error",
            "peak_to_valley",
            "footstep_err_median",
            "footstep_err_max",
            "steps",
            "saturated_ticks",
        )
    }
    fig, ax = plt.subplots(figsize=(8, 4))
    for b, v in enumerate(cfg.speeds):
        t = log.time[b]
        down = (log.pelvis_height[b] < 0.6) | ~log.ok[b]
        fall_time = float(t[np.argmax(down)]) if down.any() else float("nan")
        late = (t > cfg.settle_s) & ~np.maximum.accumulate(down)
        vx = log.com_vel[b, :, 0]
        steps = log.step_count[b]
        new = np.flatnonzero(np.diff(steps) > 0) + 1
        new = new[(t[new] > cfg.settle_s) & ~np.maximum.accumulate(down)[new]]
        err = np.linalg.norm(log.td_pos[b, new, :2] - log.td_target[b, new, :2], axis=-1)
        rows["speed"].append(v)
        rows["fell"].append(bool(down.any()))
        rows["fall_time"].append(fall_time)
        rows["speed_error"].append(float(vx[late].mean() - v) if late.any() else float("nan"))
        rows["peak_to_valley"].append(_per_step_peak_to_valley(vx[late], steps[late]))
        rows["footstep_err_median"].append(float(np.median(err)) if err.size else float("nan"))
        rows["footstep_err_max"].append(float(err.max()) if err.size else float("nan"))
        rows["steps"].append(int(steps[-1]))
        rows["saturated_ticks"].append(int(log.sat_count[b, -1].sum()))
        ax.plot(t, vx, label=f"CoM v_x, command {v} m/s")
        ax.plot(t, log.command[b, :, 0], "k--", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("CoM sagittal velocity (m/s)")
    ax.set_title(f"{cfg.law} + {cfg.footstep}: full MJX Cassie")
    ax.legend()
    out.save_figure("com_velocity", fig)
    out.save_table("per_speed", {k: np.asarray(v) for k, v in rows.items()})
    return {
        "all_walked": not any(rows["fell"]),
        "max_abs_speed_error": float(np.nanmax(np.abs(rows["speed_error"]))),
        "peak_to_valley": rows["peak_to_valley"],
        "footstep_err_median": float(np.nanmedian(rows["footstep_err_median"])),
        "footstep_err_max": float(np.nanmax(rows["footstep_err_max"])),
        "per_speed": rows,
    }
