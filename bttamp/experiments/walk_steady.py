"""Steady walking of the full MJX Cassie: CoM velocity against the phase-space plan (Fig. 3.7).

One batched rollout (``jax.vmap`` over commanded speeds x seeds) of
:class:`bttamp.control.WalkingEnv` through ``bttamp.sim.rollout``: the speed command ramps
from standing over ``ramp_s``, then holds. The plan is the period-one ALIP orbit the
footstep planner steers to (``bttamp.control.lip_orbit_velocity``: apex at mid-step).
Per speed: fall, mean speed error after ``settle_s``, peak-to-valley CoM velocity per step
(measured and planned; thesis 0.07-0.1 m/s at 0.4-0.6 m/s), footstep error, saturation.

The issue-7 targets sweep (60 s at 0-1.5 m/s) is one override away:
``duration_s=60 speeds=[0.0,0.25,0.5,0.75,1.0,1.25,1.5]``.

Measured (session 3, CPU default, 133 s CPU with the compile): no fall; mean speed error
+0.015/+0.021/+0.025 m/s; peak-to-valley 0.074/0.077/0.079 m/s (thesis 0.07-0.1; the plan's
orbit 0.089/0.109/0.127 at T = 0.40/0.395/0.39 s); steps 0.396/0.391/0.384 s; footstep error
median 0.7-0.8 cm, max 1.0 cm. Session 2 (T = 0.35 s, touch-down at 0.29 s): peak-to-valley
0.047/0.053/0.065 m/s.

Session 3, 60 s (``run=s3_60s_lo/s3_60s_hi duration_s=60 ramp_s=2 settle_s=4
record_every=20``, 4 speeds per run, 370 / 385 s CPU): no fall at 0-1.5 m/s in 0.25 steps;
speed error +0.000..+0.002 m/s; footstep error median 0.4-2.2 cm, max 2.4 cm; peak-to-valley
0.055/0.064/0.072/0.075/0.082/0.096/0.137 m/s; 2.0 m/s fell at 4.4 s.

Session 6 defaults (PD lateral speed integral 0; CPU here, ``run=s6_default``, 62 s CPU + 5 s sys,
load ~3): no fall; speed error +0.014/+0.018/+0.023 m/s; peak-to-valley 0.074/0.077/0.078 m/s
(thesis 0.07-0.1); footstep error median 0.7-0.8 cm, max 0.9 cm.
"""

from __future__ import annotations

from typing import Literal

import jax.numpy as jnp
import numpy as np
import pydantic

from bttamp.config import ExperimentConfig
from bttamp.experiments.sim_config import CassieSimSection
from bttamp.experiments.walk_common import WalkingSection, batched_walks, split_log
from bttamp.results import RunDir

__all__ = ["Config", "run"]


class Config(ExperimentConfig):
    experiment: Literal["walk_steady"] = "walk_steady"
    speeds: list[float] = [0.4, 0.5, 0.6]  # commanded forward speeds, m/s (batch axis)
    seeds: int = pydantic.Field(1, ge=1)  # robots per speed (initial-pose noise per seed)
    duration_s: float = pydantic.Field(10.0, gt=0)  # simulated time, s
    ramp_s: float = pydantic.Field(1.0, ge=0)  # speed ramp from standing, s
    settle_s: float = pydantic.Field(3.0, ge=0)  # metrics use t > settle_s
    record_every: int = pydantic.Field(10, ge=1)  # control ticks per logged record
    walking: WalkingSection = WalkingSection()
    sim: CassieSimSection = CassieSimSection()


def _schedule(t, p):
    a = jnp.clip(t / jnp.maximum(p[1], 1e-9), 0.0, 1.0)
    return jnp.stack([a * p[0], jnp.zeros(()), jnp.zeros(())])


def run(cfg: Config, out: RunDir) -> dict:
    import matplotlib.pyplot as plt

    from bttamp.control import lip_orbit_velocity, walk_summary
    from bttamp.sim.cassie import CassieEnv

    wcfg = cfg.walking.walking_config()
    speeds = np.repeat(np.asarray(cfg.speeds, np.float32), cfg.seeds)
    params = np.stack([speeds, np.full_like(speeds, cfg.ramp_s)], axis=1)
    seeds = cfg.seed * 1000 + np.arange(len(speeds))
    log = batched_walks(
        CassieEnv(cfg.sim.env_config()), wcfg, _schedule, params, seeds,
        cfg.duration_s, cfg.record_every,
    )  # fmt: skip
    rows: dict[str, list] = {}
    fig, axes = plt.subplots(2, 1, figsize=(9, 7))
    phase_bins = np.linspace(0.0, 1.0, 21)
    for b, v in enumerate(speeds):
        one = split_log(log, b)
        summary = walk_summary(one, cfg.settle_s)
        # The controller's T at this command (step_period_slope schedules it with speed).
        period = float(np.clip(wcfg.step_period + wcfg.step_period_slope * abs(v), 0.25, 0.5))
        plan = lip_orbit_velocity(v, one.t_step, period, wcfg.com_height)

        def ptv(T, v=v):
            return float(np.ptp(lip_orbit_velocity(v, np.linspace(0, T, 101), T, wcfg.com_height)))

        # Steps end at touch-down, earlier than T: the orbit at the measured step time too.
        new = np.flatnonzero(np.diff(one.step_count) > 0) + 1
        new = new[one.time[new] > cfg.settle_s]
        t_meas = float(one.t_step[new - 1].mean()) if new.size else float("nan")
        row = {"speed": float(v), "seed": int(seeds[b]), **summary, "planned_ptv": ptv(period),
               "step_time": t_meas, "planned_ptv_at_step_time": ptv(t_meas)}  # fmt: skip
        for k, x in row.items():
            rows.setdefault(k, []).append(x)
        if b % cfg.seeds:
            continue
        (line,) = axes[0].plot(one.time, one.com_vel[:, 0], lw=1.0, label=f"CoM v_x, {v:g} m/s")
        axes[0].plot(one.time, np.where(one.time > cfg.ramp_s, plan, np.nan), "--",
                     color=line.get_color(), lw=0.8)  # fmt: skip
        keep = one.time > cfg.settle_s
        phase = np.clip(one.t_step[keep] / period, 0, 1)
        vx = one.com_vel[keep, 0]
        which = np.digitize(phase, phase_bins) - 1
        mean = [vx[which == i].mean() if (which == i).any() else np.nan for i in range(20)]
        centres = 0.5 * (phase_bins[1:] + phase_bins[:-1])
        axes[1].plot(centres, mean, "o-", color=line.get_color(), label=f"measured {v:g} m/s")
        axes[1].plot(centres, lip_orbit_velocity(v, centres * period, period, wcfg.com_height),
                     "--", color=line.get_color(), label=f"plan {v:g} m/s")  # fmt: skip
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("CoM v_x (m/s)")
    axes[0].set_title(
        f"{cfg.walking.law} + {cfg.walking.footstep}: measured (solid), plan (dashed)"
    )
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("step phase t / T (steps end at touch-down)")
    axes[1].set_ylabel("mean CoM v_x (m/s)")
    axes[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    out.save_figure("com_velocity_vs_plan", fig)
    out.save_table("per_speed", {k: np.asarray(v) for k, v in rows.items()})

    def finite(key, reduce):
        x = np.asarray([v for v in rows[key] if np.isfinite(v)])
        return float(reduce(x)) if x.size else float("nan")

    return {
        "all_walked": not any(rows["fell"]),
        "fell": int(sum(rows["fell"])),
        "max_abs_speed_error": finite("speed_error", lambda x: np.abs(x).max()),
        "peak_to_valley": rows["peak_to_valley"],
        "planned_peak_to_valley": rows["planned_ptv"],
        "planned_peak_to_valley_at_step_time": rows["planned_ptv_at_step_time"],
        "step_time": rows["step_time"],
        "footstep_err_median": finite("footstep_err_median", np.median),
        "footstep_err_max": finite("footstep_err_max", np.max),
        "per_speed": rows,
    }
