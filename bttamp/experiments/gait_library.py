"""Thesis §3.5 (gait library): crossed-leg and wide-step OWS candidates solved by the
trajectory optimisation of eq. 3.5, feasible counts beside the thesis' 520/729 (and 9 wide).

Candidates come from T_SE (bttamp.trajopt.make_candidates); ``crossed_limit`` / ``wide_limit``
take the first candidates of each family (the full thesis set is 729 + 9 = 738 solves; the
default is a CPU-sized handful). The run folder gets ``gait_library.npz`` (versioned library),
``to_feasibility.npz`` (the synthesizer's table, shape (C, C, 2, C, C, 3, 3)), ``candidates.csv``
(one row per candidate) and resumable chunks under ``sweep/``.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np

from bttamp.config import ExperimentConfig
from bttamp.results import RunDir

THESIS = {"crossed_feasible": 520, "crossed_total": 729, "wide_total": 9, "minutes": 250 + 5}


class Config(ExperimentConfig):
    experiment: Literal["gait_library"] = "gait_library"
    crossed_limit: int = 2  # first N crossed-leg candidates (729 in all); -1: all
    wide_limit: int = 1  # first N wide-step candidates; -1: all
    n_intervals: int = 4  # Hermite-Simpson intervals per domain
    collision_substeps: int = 3  # eq. 3.7 points between stage points
    workers: int = 0  # processes (0: all cores)
    chunk_size: int = 4  # candidates per chunk (warm starts run along a chunk)
    crossed_width: float = -0.05  # m, the crossed width class (< 0: across the stance foot)
    mirror: bool = True  # fill right-stance table entries from left-stance solves
    progress: bool = True


def run(cfg: Config, out: RunDir) -> dict:
    from bttamp.trajopt import (
        CandidateSpec,
        OWSConfig,
        crossed_leg_cells,
        feasibility_table,
        make_candidates,
        save_library,
        solve_library,
        wide_step_cells,
    )

    spec = CandidateSpec(step_widths=(cfg.crossed_width, 0.25, 0.35))
    lim = lambda xs, n: xs if n < 0 else xs[:n]
    cands = make_candidates(spec, lim(crossed_leg_cells(spec), cfg.crossed_limit), "crossed",
                            crossed_lateral=True)  # fmt: skip
    cands += make_candidates(spec, lim(wide_step_cells(spec), cfg.wide_limit), "wide")
    ows = OWSConfig(n_intervals=cfg.n_intervals, collision_substeps=cfg.collision_substeps)
    t0 = time.perf_counter()
    lib = solve_library(cands, ows, out.sweep_dir, workers=cfg.workers,
                        chunk_size=cfg.chunk_size, progress=cfg.progress)  # fmt: skip
    wall = time.perf_counter() - t0
    save_library(lib, out.path / "gait_library.npz")
    table = feasibility_table(lib, spec.cells, mirror=cfg.mirror)
    np.savez_compressed(out.path / "to_feasibility.npz", **table)
    out.save_table("candidates", {
        "family": lib.family, "cs": lib.index[:, 0], "cl": lib.index[:, 1],
        "f": lib.index[:, 2], "ns": lib.index[:, 3], "nl": lib.index[:, 4],
        "l": lib.index[:, 5], "w": lib.index[:, 6], "feasible": lib.feasible,
        "reason": lib.reason, "solve_time_s": lib.solve_time, "iterations": lib.iterations,
        "warm": lib.warm,
    })  # fmt: skip
    fam = lambda f: lib.family == f
    n = len(cands)
    return {
        "crossed_feasible": int((lib.feasible & fam("crossed")).sum()),
        "crossed_total": int(fam("crossed").sum()),
        "wide_feasible": int((lib.feasible & fam("wide")).sum()),
        "wide_total": int(fam("wide").sum()),
        "thesis_crossed_feasible": THESIS["crossed_feasible"],
        "thesis_crossed_total": THESIS["crossed_total"],
        "thesis_wide_total": THESIS["wide_total"],
        "solve_time_mean_s": float(lib.solve_time.mean()) if n else 0.0,
        "wall_time_s": wall,
        "wall_time_per_candidate_s": wall / max(n, 1),
        "thesis_time_per_candidate_s": THESIS["minutes"] * 60 / 738,
        "table_feasible_entries": int(table["feasible"].sum()),
    }
