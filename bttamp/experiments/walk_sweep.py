"""Speed sweep, PD against passivity, both with ALIP footsteps (thesis Fig. 4.5 left).

One batched rollout (``jax.vmap`` over laws x speeds x seeds, every law's controller in
the one compile, ``walk_common.batched_walks(config_index=...)``) of
:class:`bttamp.control.WalkingEnv`: the speed command ramps at ``accel`` from standing and
holds. Per robot: survival, mean speed after the ramp + ``settle_s``, peak-to-valley CoM
velocity, footstep error and saturation; plots commanded against achieved speed with
survival, and the CoM velocity at the highest speed per law (the thesis' 2 m/s panel).

CPU default: 3 speeds x 5 s per law (one compile holding both controllers; session 3: 133 s CPU
for the compile and 1 s of 2 robots). The issue-7 targets (60 s, 0-1.5 m/s PD; 0-2 m/s
passivity) are one override away, e.g. on a GPU
``speeds=[0.0,0.25,0.5,0.75,1.0,1.25,1.5,1.75,2.0] duration_s=60 seeds=4``.

Measured (session 2, CPU default, 183 s CPU): PD walked 5 s at 1.0/1.5/2.0 m/s (mean speed
0.89/1.19/1.51 over t > ramp + 1 s, the speed integral still winding up); passivity walked
at 1.0/1.5 (0.88/1.26) and fell at 2.0 m/s after 3.1 s.

Measured (session 5, CPU here, 280 s wall, ``speeds=[0.5,1.0,1.5,2.0] duration_s=10
chunk_s=5``, the session-5 defaults, initial joint noise 0.01 rad): PD walked 0.5 / 1.5 and fell
at 1.0 (4.5 s) and 2.0 m/s (3.6 s); passivity walked 0.5 / 1.0 / 1.5 and fell at 2.0 m/s (4.2 s),
although both walk those speeds 60 s from the noiseless home pose (``scripts/walk_passivity_mjx.py``;
PD 1.0 m/s from seed 0 here walked, chunked and unchunked alike): the gaits are sensitive to
the start. ``chunk_s`` runs the rollout in chunks of one compile and writes
``per_robot_partial.csv`` after each (a cut GPU run keeps its chunks).

Session 6: the PD falls came from a lateral weave (step-mean v_y +-0.6 m/s, period ~3.7 s)
that the lateral speed integral sustains after the start-up's first steps (see
``WalkingConfig.speed_integral_lateral_gain``, 0 by default since). Measured (CPU here, 2 cores
at load 8-11, MJX, 523 s CPU user+sys / 22 min wall with the compile; ``run=s6_cpu_20s
'speeds=[0.0,0.5,1.0,1.5,2.0]' seeds=2 duration_s=20 chunk_s=10``, env seeds 0-9, 0.01 rad
noise, 1 m/s^2 ramp), speed error over t > ramp + 1 s, footsteps median / max, peak-to-valley:

=========  =====  ======  ==========  =================  ============
law        speed  walked  speed err   footsteps (cm)     p-t-v (m/s)
=========  =====  ======  ==========  =================  ============
PD         0      2 / 2   +0.004/5    0.38 / 1.39-1.41   0.059-0.060
PD         0.5    2 / 2   +0.018/19   0.73 / 0.89        0.078
PD         1.0    2 / 2   +0.018      1.14 / 1.39-2.01   0.089
PD         1.5    2 / 2   +0.013      2.23 / 2.47-2.48   0.140
PD         2.0    0 / 2   (fell 4.00, 4.39 s; not an issue-7 target)
passivity  0      2 / 2   +0.008/9    0.03 / 0.07-0.08   0.127
passivity  0.5    2 / 2   +0.014/15   0.12 / 0.16-0.18   0.098-0.099
passivity  1.0    2 / 2   +0.017/18   0.42 / 0.66-0.67   0.108
passivity  1.5    2 / 2   +0.016      1.12-1.13 / 1.5    0.134
passivity  2.0    1 / 2   +0.017      2.36 / 4.02        0.145 (seed 8 fell at 4.40 s)
=========  =====  ======  ==========  =================  ============

The passivity 2.0 m/s falls (session 5 seed 3 at 4.19 s, here seed 8 at 4.40 s) are not one
start that always fails: seed 3 alone (``scripts/walk_passivity_mjx.py``) walked 8 s. This
table predates the passivity law's speed-integral ramp hold (``LAW_DEFAULTS``, session 6: on
the C plant it took the 2.0 m/s noisy starts from 7 / 8 to 8 / 8); the sweep with it is not run
on this CPU (the GPU request /work/briefs/gpu_requests/s6_walkstart.txt is).

**60 s with the session-6 defaults, ramp hold included** (lead, CPU here, idle-ish load 1-2, 889 s
wall with the compile; ``run=s6_cpu_60s 'speeds=[0.0,0.5,1.0,1.5,2.0]' seeds=2 duration_s=60
chunk_s=10 record_every=100``, the same env seeds 0-9 as above): **every PD robot at 0-1.5 m/s and
every passivity robot at 0-2.0 m/s walked 60 s** (18 / 18, including passivity 2.0 m/s seed 8,
which fell at 4.40 s above); speed error +0.002..+0.006 m/s; footsteps median / max: PD 0.39-2.23 /
<= 2.49 cm, passivity 0.03-2.35 / <= 3.45 cm (2.0 m/s); PD 2.0 m/s fell (4.00, 4.40 s; not a
target). Its peak-to-valley column (0.051 PD / 0.042 passivity at 0.5 m/s) is NOT comparable: with
``record_every=100`` the CoM velocity is sampled every 50 ms, which cuts the per-step peaks (the
table above samples every 5 ms).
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
    experiment: Literal["walk_sweep"] = "walk_sweep"
    laws: list[Literal["pd", "passivity"]] = ["pd", "passivity"]
    speeds: list[float] = [1.0, 1.5, 2.0]  # commanded forward speeds, m/s
    seeds: int = pydantic.Field(1, ge=1)  # robots per speed (initial-pose noise per seed)
    accel: float = pydantic.Field(1.0, gt=0)  # command ramp, m/s^2
    duration_s: float = pydantic.Field(5.0, gt=0)  # simulated time, s
    settle_s: float = pydantic.Field(1.0, ge=0)  # metrics start this long after the ramp, s
    record_every: int = pydantic.Field(10, ge=1)  # control ticks per record
    chunk_s: float | None = pydantic.Field(None, gt=0)  # s per jitted call; None: one call
    walking: WalkingSection = WalkingSection()
    sim: CassieSimSection = CassieSimSection(init_qpos_noise=0.01)


def _schedule(t, p):
    a = jnp.clip(t / jnp.maximum(p[1], 1e-9), 0.0, 1.0)
    return jnp.stack([a * p[0], jnp.zeros(()), jnp.zeros(())])


def run(cfg: Config, out: RunDir) -> dict:
    import matplotlib.pyplot as plt

    from bttamp.control import walk_summary
    from bttamp.sim.cassie import CassieEnv

    inner = CassieEnv(cfg.sim.env_config())
    speeds = np.repeat(np.asarray(cfg.speeds, np.float32), cfg.seeds)
    ramps = speeds / cfg.accel
    params = np.stack([speeds, ramps], axis=1)
    seeds = cfg.seed * 1000 + np.arange(len(speeds))
    # All laws in one batched rollout (one compile; each robot runs its law's controller).
    n, configs = len(speeds), [cfg.walking.walking_config(law=law) for law in cfg.laws]

    def summarise(log):
        rows: dict[str, list] = {}
        for li, law in enumerate(cfg.laws):
            for b, v in enumerate(speeds):
                s = walk_summary(split_log(log, li * n + b), float(ramps[b]) + cfg.settle_s)
                row = {"law": law, "speed": float(v), "seed": int(seeds[b]), **s}
                for k, x in row.items():
                    rows.setdefault(k, []).append(x)
        return rows

    def progress(log, done_s):  # a cut run keeps the table of the chunks it finished
        out.save_table("per_robot_partial", {k: np.asarray(v) for k, v in summarise(log).items()})
        print(f"walk_sweep: {done_s:.1f} / {cfg.duration_s:g} s simulated", flush=True)

    log = batched_walks(inner, configs, _schedule, np.tile(params, (len(cfg.laws), 1)),
                        np.tile(seeds, len(cfg.laws)), cfg.duration_s, cfg.record_every,
                        config_index=np.repeat(np.arange(len(cfg.laws)), n),
                        chunk_s=cfg.chunk_s, on_chunk=progress if cfg.chunk_s else None)  # fmt: skip
    rows = summarise(log)
    top = int(np.argmax(speeds))
    traces = {}
    for li, law in enumerate(cfg.laws):
        r = li * n + top
        traces[law] = (log.time[r], log.com_vel[r, :, 0], log.command[r, :, 0])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.5))
    law_col = np.asarray(rows["law"])
    for law in cfg.laws:
        sel = law_col == law
        v, m = np.asarray(rows["speed"])[sel], np.asarray(rows["mean_speed"])[sel]
        fell = np.asarray(rows["fell"])[sel]
        (line,) = ax.plot(v[~fell], m[~fell], "o", label=f"{law}: walked")
        ax.plot(v[fell], np.nan_to_num(m[fell]), "x", color=line.get_color(), ms=9,
                label=f"{law}: fell")  # fmt: skip
        t, vx, cmd = traces[law]
        bx.plot(t, vx, color=line.get_color(), lw=0.8, label=f"{law} CoM v_x")
    top = max(cfg.speeds)
    ax.plot([0, top], [0, top], "k--", lw=0.8, label="commanded")
    ax.set_xlabel("commanded speed (m/s)")
    ax.set_ylabel("mean achieved speed (m/s)")
    ax.set_title("ALIP footsteps: commanded vs achieved (x: fell)")
    ax.legend(fontsize=8)
    bx.plot(traces[cfg.laws[0]][0], traces[cfg.laws[0]][2], "k--", lw=1.0, label="command")
    bx.set_xlabel("time (s)")
    bx.set_ylabel("CoM v_x (m/s)")
    bx.set_title(f"sagittal CoM velocity at {top:g} m/s")
    bx.legend(fontsize=8)
    fig.tight_layout()
    out.save_figure("speed_sweep", fig)
    out.save_table("per_robot", {k: np.asarray(v) for k, v in rows.items()})
    metrics: dict = {"robots": len(law_col)}
    for law in cfg.laws:
        sel = law_col == law
        fell = np.asarray(rows["fell"])[sel]
        ok_speeds = sorted({float(v) for v in np.asarray(rows["speed"])[sel][~fell]})
        err = np.abs(np.asarray(rows["speed_error"])[sel][~fell])
        metrics[law] = {
            "survival_rate": float(1.0 - fell.mean()),
            "speeds_walked": ok_speeds,
            "max_abs_speed_error": float(np.nanmax(err)) if err.size else None,
            "footstep_err_median": float(
                np.nanmedian(np.asarray(rows["footstep_err_median"])[sel])
            ),
            "footstep_err_max": float(np.nanmax(np.asarray(rows["footstep_err_max"])[sel])),
        }
    return metrics
