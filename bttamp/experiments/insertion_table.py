"""Table 5.4: connector insertion and removal success and phase times (thesis §5.6.3).

Per category, ``trials`` insertions and removals with the hole-position error drawn uniformly
(radius uniform, direction uniform) up to ``position_error`` x the connector diagonal and each
orientation error (roll, pitch, yaw) uniform in +-``angle_error_deg``; variants cycle through
``variants``. Reported per phase: the fraction of trials that completed it with its Wilson
95 % score interval (``bttamp.sweep.wilson_interval``), and the mean cumulative time at its end, beside the thesis
table. Phase parameters (``PhaseParams``: gains, speeds, timeouts, attempts) are overridden by
name in ``phase_params``; the pull test's travel limit comes from each connector's lock
geometry (``insertion_contact.pull_travel``).

Table 5.4 against the thesis (targets: success at least the thesis' in every category, search
time no worse). Host phases, ``configs/insertion_table.yaml`` (50 trials per category, edge
search, BNC the spiral), CPU here; seed 0 ``results/insertion_table/s3_edge40_seed0`` with its
RJ45 row re-measured after issue 11's catch shoulder (session 6, ``s6_rj45_seed0``:
``run_categories=[rj45]``, the same 50 trials; 16.3 CPU s; seed 1 likewise, ``s6_rj45_seed1``:
the same values to 0.01 s); the D-Sub, IEC, BNC and HDMI
trials re-run in session 6 (0-4, every variant) are bit-identical to session 3's (the shoulder is on the RJ45 lever
only). Mean cumulative s (median), success with its Wilson 95 % interval:

============  ===============  ==================  ===================  ========================
category      phase            thesis              seed 0               seed 1 (s3_edge40_seed1)
============  ===============  ==================  ===================  ========================
D-Sub         Meet             2.5 s, 100 %        1.00 (0.52), 100 %   0.90, 100 %
D-Sub         Search           6.2 s, 100 %        5.03 (3.92), 100 %   4.83, 100 %
D-Sub         Embed            6.7 s, 100 %        6.24 (5.11), 100 %   5.99, 100 %
IEC           Meet             2.2 s, 100 %        0.52 (0.52), 100 %   0.51, 100 %
IEC           Search           4.1 s, 100 %        3.55 (3.55), 100 %   3.84, 100 %
IEC           Embed            6.9 s, 100 %        4.84 (4.87), 100 %   5.13, 100 %
BNC           Meet             3.1 s, 100 %        0.67 (0.58), 100 %   0.62, 100 %
BNC           Search           11.0 s, 96 %        5.60 (2.96), 100 %   5.03, 100 %
BNC           Embed            13.8 s, 100 %       6.96 (4.36), 100 %   6.40, 100 %
BNC           Lock             22.4 s, 96.8 %      8.51 (5.92), 100 %   7.96, 100 %
BNC           Unlock           22.7 s, 100 %       1.05 (1.05), 100 %   1.05, 100 %
RJ45          Search / Lock    (not reported)      3.13 / 5.23, 100 %   2.75 / 4.78, 100 %
HDMI          Search / Embed   (not reported)      2.68 / 3.90, 100 %   2.87 / 4.09, 100 %
============  ===============  ==================  ===================  ========================

Every phase of every category succeeded in 50/50 trials on both seeds (Wilson 95 % [93, 100]):
at least the thesis' rate everywhere (the point estimate; with 50 trials the interval does not
separate 100 % from the thesis' 96 % / 96.8 % for BNC). Search is faster than the thesis' in
every category it reports, on both seeds: D-Sub 5.03 / 4.83 against 6.2 s, IEC 3.55 / 3.84
against 4.1 s, BNC 5.60 / 5.03 against 11.0 s; so are Meet, Embed and the BNC lock. The
Unlock and Unplug times are counted from the start of the Unplug skill (the thesis' Unlock
22.7 s is cumulative: 0.3 s after its Lock; ours, the pi/2 twist back, takes 1.05 s). The same
trials with the JAX policy (``insertion_mjx``, host plant, ``benchmarks/insertion_mjx_seed0``):
250/250, search D-Sub 5.06, IEC 3.59, BNC 5.38, RJ45 3.13, HDMI 2.69 s.

Measured (session 3; 50 trials per category, ``configs/insertion_table.yaml`` defaults, CPU
here, 2 shared cores at load ~20-28). Search ``edge`` (``insertion_edge``: contact-state edge
location at ``edge_speed`` 0.04 m/s, straight moves at 0.1 m/s, lead-in probes with
rest-gated yaw compliance, a yaw sweep when centred but not in, a fine spiral; BNC: the spiral
of eq. 5.12-5.14), Embed with a yaw wiggle on stalls and a 1.5 deg roll/pitch compliance
bound. Seed 0 (``results/insertion_table/s3_edge40_seed0``): every phase of every category
100 % [93, 100] (250/250 inserted and removed); mean (median) cumulative search D-Sub 5.03 s
(3.92; thesis 6.2), IEC 3.55 s (3.55; thesis 4.1), BNC 5.60 s (2.96; thesis 11.0), RJ45
3.13 s, HDMI 2.68 s; embed D-Sub 6.24 s (6.7), IEC 4.84 s (6.9), BNC 6.96 s (13.8); BNC lock
8.51 s (22.4), unlock 1.05 s (22.7); table 123 CPU s, heat map 11 CPU s (24 trials, mean
success 0.96: one of the 2 trials at 3 deg, 70 % failed), 133 CPU s in all (954 s wall). Seed 1
(``s3_edge40_seed1``): 250/250 again; search D-Sub 4.83 s (3.89), IEC 3.84 s (3.69), BNC
5.03 s (3.85); table 120 CPU s. The same with
``edge_speed`` 0.03 (``s3_final50``, ``s3_seed1``): 250/250 on both seeds, search D-Sub 5.69 /
5.71 s, IEC 4.27 / 4.67 s; 132 CPU s with the heat map (same 0.96). The PBVS Meet (``meet=pbvs``;
``insertion_pbvs``): ``s3_pbvs_noisy10`` (measurement model, 10 per category) and
``s3_pbvs_camera5`` (rendered, 5 per category; both at edge_speed 0.03), all inserted and
removed, search 2.1-2.9 s.
Session 2 for comparison: D-Sub and IEC 96 %, search 6.67 and 5.62 s.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Literal

import numpy as np

from bttamp.config import ExperimentConfig
from bttamp.results import RunDir
from bttamp.sweep import wilson_interval

THESIS = {  # Table 5.4: (time s, success %) per phase, None = N/A
    "dsub": {"Meet": (2.5, 100), "Search": (6.2, 100), "Embed": (6.7, 100)},
    "iec": {"Meet": (2.2, 100), "Search": (4.1, 100), "Embed": (6.9, 100)},
    "bnc": {"Meet": (3.1, 100), "Search": (11.0, 96), "Embed": (13.8, 100), "Lock": (22.4, 96.8),
            "Unlock": (22.7, 100)},
}  # fmt: skip


class Config(ExperimentConfig):
    experiment: Literal["insertion_table"] = "insertion_table"
    categories: list[str] = ["dsub", "iec", "bnc", "rj45", "hdmi"]
    run_categories: list[str] = []  # run only these ([]: all): the trials of the full table
    trials: int = 5  # per category (thesis: 50)
    variants: list[int] = [0, 2, 4, 6, 8]  # connector variant indices (0..9), cycled
    position_error: float = 0.5  # fraction of the connector diagonal (thesis: 50 %)
    angle_error_deg: float = 1.0  # deg, per axis
    strategy: Literal["spiral", "lissajous", "tilt", "edge"] = "edge"  # edge: BNC uses spiral
    search_pitch: float = 0.6e-3  # m per spiral turn
    search_speed: float = 0.03  # m/s
    timeout: float = 120.0  # s per skill (simulated): Insert, then Unplug
    phase_params: dict[str, int | float] = {}  # PhaseParams overrides by name (defaults documented)
    heatmap_position: list[float] = [0.1, 0.3, 0.5, 0.7]  # fractions of the diagonal
    heatmap_angle_deg: list[float] = [0.0, 1.5, 3.0]
    heatmap_trials: int = 1  # per cell and category
    heatmap_categories: list[str] = ["dsub", "bnc"]
    meet: Literal["linear", "pbvs"] = "linear"  # pbvs: insertion_pbvs (hand camera, marker)
    pbvs_sensor: Literal["camera", "noisy"] = "noisy"  # camera: MUJOCO_GL=egl renders


def _error(rng, diag, pos_frac, ang):
    r, phi = rng.uniform(0, pos_frac * diag), rng.uniform(0, 2 * math.pi)
    return np.r_[r * math.cos(phi), r * math.sin(phi), 0.0, rng.uniform(-ang, ang, 3)]


def _trials(cfg, cat, n, pos_frac, ang_deg, rng, run=True):
    """Draws ``n`` trials of ``cat`` from ``rng`` (variant, error) and runs them; ``run=False``
    only draws (the same draws), so the categories after it get the full table's trials."""
    from bttamp.manipulation.skills.insertion_contact import diagonal
    from bttamp.manipulation.skills.insertion_phases import SearchConfig
    from bttamp.manipulation.skills.insertion_trial import run_trial
    from bttamp.sim.arm_connectors import connector_variants

    search = SearchConfig(cfg.strategy, pitch=cfg.search_pitch, speed=cfg.search_speed)
    pbvs = None
    if cfg.meet == "pbvs":
        from bttamp.manipulation.skills.insertion_pbvs import PbvsConfig

        pbvs = PbvsConfig(sensor=cfg.pbvs_sensor)
    out = []
    for k in range(n):
        g = connector_variants(cat)[cfg.variants[k % len(cfg.variants)]]
        err = _error(rng, diagonal(g), pos_frac, math.radians(ang_deg))
        if not run:
            continue
        out.append(
            (
                g.name,
                err,
                run_trial(
                    g,
                    err,
                    search,
                    timeout=cfg.timeout,
                    phase=cfg.phase_params or None,
                    pbvs=pbvs and dataclasses.replace(pbvs, seed=cfg.seed * 1009 + k),
                ),  # fmt: skip
            )
        )
    return out


def run(cfg: Config, out: RunDir) -> dict:
    from bttamp.manipulation.skills.insertion_trial import TRIAL_PHASES
    from bttamp.sim.arm_connectors import connector_variants

    rng = np.random.default_rng(cfg.seed)
    t0 = time.process_time()
    rows = {k: [] for k in ("category", "variant", "dx_mm", "dy_mm", "dyaw_deg", "jams", "misses",
                            *[f"{p}_ok" for p in TRIAL_PHASES], *[f"{p}_s" for p in TRIAL_PHASES])}  # fmt: skip
    cols = ("category", "phase", "n", "success", "ci95_lo", "ci95_hi", "time_s", "median_s",
            "thesis")  # fmt: skip
    table, metrics = {k: [] for k in cols}, {}
    if bad := [c for c in cfg.run_categories if c not in cfg.categories]:
        raise ValueError(f"insertion_table run_categories {bad}: not in categories "
                         f"{cfg.categories}")  # fmt: skip
    for cat in cfg.categories:
        skip = bool(cfg.run_categories) and cat not in cfg.run_categories
        res = _trials(cfg, cat, cfg.trials, cfg.position_error, cfg.angle_error_deg, rng,
                      run=not skip)  # fmt: skip
        if skip:  # drawn, not run: the run categories keep their trials of the full table
            continue
        for name, err, r in res:
            for key, v in zip(("category", "variant", "dx_mm", "dy_mm", "dyaw_deg", "jams", "misses"),
                              (cat, name, err[0] * 1e3, err[1] * 1e3, math.degrees(err[5]), r.jams,
                               r.misses),
                              strict=True):  # fmt: skip
                rows[key].append(v)
            for p in TRIAL_PHASES:
                rows[f"{p}_ok"].append(r.ok[p])
                rows[f"{p}_s"].append(r.time[p])
        lock = connector_variants(cat)[0].lock != "none"
        for p in TRIAL_PHASES:
            if p in ("Lock", "Unlock") and not lock:  # null lock: pass-through, N/A as in 5.4
                continue
            ok = np.array([r.ok[p] for _, _, r in res])
            ts = np.array([r.time[p] for _, _, r in res if r.ok[p]])
            th = THESIS.get(cat, {}).get(p)
            lo, hi = wilson_interval(int(ok.sum()), len(ok))
            table["category"].append(cat)
            table["phase"].append(p)
            table["n"].append(len(ok))
            table["success"].append(float(ok.mean()))
            table["ci95_lo"].append(lo)
            table["ci95_hi"].append(hi)
            table["time_s"].append(float(ts.mean()) if len(ts) else float("nan"))
            table["median_s"].append(float(np.median(ts)) if len(ts) else float("nan"))
            table["thesis"].append("" if th is None else f"{th[0]} s {th[1]}%")
            metrics[f"{cat}/{p}/success"] = float(ok.mean())
            metrics[f"{cat}/{p}/ci95"] = [lo, hi]
            metrics[f"{cat}/{p}/time_s"] = float(ts.mean()) if len(ts) else float("nan")
            metrics[f"{cat}/{p}/median_s"] = float(np.median(ts)) if len(ts) else float("nan")
    out.save_table("trials", rows)
    out.save_table("table_5_4", table)
    metrics["table_cpu_s"] = time.process_time() - t0
    metrics["trials"] = len(rows["category"])
    heat = _heatmap(cfg, rng, out)
    metrics.update(heat)
    metrics["cpu_s"] = time.process_time() - t0
    print(_format(table))
    return metrics


def _heatmap(cfg, rng, out) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    P, A = cfg.heatmap_position, cfg.heatmap_angle_deg
    S = np.zeros((len(A), len(P)))
    n = 0
    for i, a in enumerate(A):
        for j, pf in enumerate(P):
            ok = [r.removed for c in cfg.heatmap_categories
                  for _, _, r in _trials(cfg, c, cfg.heatmap_trials, pf, a, rng)]  # fmt: skip
            S[i, j], n = np.mean(ok) if ok else np.nan, n + len(ok)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    im = ax.imshow(S, origin="lower", vmin=0, vmax=1, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(P)), [f"{100 * p:.0f}" for p in P])
    ax.set_yticks(range(len(A)), [f"{a:g}" for a in A])
    ax.set_xlabel("max position error, % of diagonal")
    ax.set_ylabel("max angle error per axis, deg")
    ax.set_title(f"insert+unplug success ({', '.join(cfg.heatmap_categories)})")
    fig.colorbar(im, ax=ax)
    out.save_figure("robustness_heatmap", fig)
    plt.close(fig)
    cols = {"angle_deg": np.repeat(A, len(P)), "position_frac": np.tile(P, len(A)),
            "success": S.ravel()}  # fmt: skip
    out.save_table("robustness_heatmap", cols)
    return {"heatmap_trials": n, "heatmap_mean_success": float(np.nanmean(S))}


def _format(t) -> str:
    lines = [f"{'category':8s} {'phase':7s} {'n':>3s} {'success':>8s} {'Wilson 95%':>12s} "
             f"{'time s':>7s} {'median':>7s}  thesis"]  # fmt: skip
    for c, p, n, s, lo, hi, ts, md, th in zip(*t.values(), strict=True):
        ci = f"[{100 * lo:.0f}, {100 * hi:.0f}]"
        lines.append(f"{c:8s} {p:7s} {n:3d} {100 * s:7.0f}% {ci:>12s} {ts:7.2f} {md:7.2f}  {th}")
    return "\n".join(lines)
