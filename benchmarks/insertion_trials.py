"""Insertion trials per second on CPU (Table 5.4 host run) against bare C-MuJoCo stepping.

For each connector category, ``--trials`` insertion-and-removal trials (the experiment's error
draw: position up to 50 % of the diagonal, +-1 deg per axis) run with ``run_trial``: C-MuJoCo
bench + compliance controller (eq. 5.6-5.9) every 2 ms step + the Insert/Unplug behavior trees
ticked every 5 steps; ``--strategy`` picks the search (default ``edge``; BNC uses the spiral);
``--pbvs noisy|camera`` the PBVS Meet (``insertion_pbvs``). The baseline steps the same bench
models (``make_bench`` at the same port errors) with ``mujoco.mj_step`` alone for the same
number of simulated steps.

| column | meaning |
| --- | --- |
| trials/s | trials per CPU second (process time) |
| sim s/trial | simulated seconds per trial |
| steps/s | physics steps per CPU second, full loop |
| bare steps/s | ``mj_step`` alone on the same bench, per CPU second |
| overhead | bare / full (cost of the controller, F/T filter, trees, Python) |

Run: ``MENAGERIE_ROOT=/work/shared/menagerie .venv/bin/python benchmarks/insertion_trials.py``.
Timings use process time (CPU seconds of this process): the machine is shared.
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco
import numpy as np

from bttamp.manipulation.skills.insertion_contact import diagonal
from bttamp.manipulation.skills.insertion_phases import SearchConfig
from bttamp.manipulation.skills.insertion_trial import run_trial
from bttamp.manipulation.skills.insertion_world import make_bench
from bttamp.sim.arm_connectors import CATEGORIES, connector_variants

VARIANTS = (0, 2, 4, 6, 8)


def _errors(rng, g, n):
    out = []
    for _ in range(n):
        r, phi = rng.uniform(0, 0.5 * diagonal(g)), rng.uniform(0, 2 * math.pi)
        out.append(np.r_[r * math.cos(phi), r * math.sin(phi), 0, rng.uniform(-1, 1, 3) * 0.0175])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5, help="trials per category")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--strategy", default="edge", help="search: spiral|lissajous|tilt|edge")
    ap.add_argument("--pbvs", default="", help="PBVS Meet sensor: noisy|camera (MUJOCO_GL=egl)")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"{'category':8s} {'trials/s':>9s} {'sim s/trial':>11s} {'steps/s':>9s} "
          f"{'bare steps/s':>12s} {'overhead':>8s} {'removed':>8s}")  # fmt: skip
    tot_cpu = tot_n = 0.0
    for cat in CATEGORIES:
        gs = [connector_variants(cat)[VARIANTS[k % len(VARIANTS)]] for k in range(args.trials)]
        errs = [_errors(rng, g, 1)[0] for g in gs]
        t0 = time.process_time()
        search = SearchConfig(args.strategy)
        pbvs = None
        if args.pbvs:
            from bttamp.manipulation.skills.insertion_pbvs import PbvsConfig

            pbvs = PbvsConfig(sensor=args.pbvs)
        res = [run_trial(g, e, search, pbvs=pbvs) for g, e in zip(gs, errs, strict=True)]
        cpu = time.process_time() - t0
        steps, sim = 0, 0.0
        t_bare = 0.0
        for g, e, r in zip(gs, errs, res, strict=True):
            end = max(t for t, _, _ in r.log)
            b = make_bench(g, e)
            n = int(round(end / b.dt))
            steps, sim = steps + n, sim + end
            m, d = b.model, b.data
            d.ctrl[b.act] = b.q_ref
            t1 = time.process_time()
            for _ in range(n):
                mujoco.mj_step(m, d)
            t_bare += time.process_time() - t1
        ok = sum(r.removed for r in res)
        tot_cpu, tot_n = tot_cpu + cpu, tot_n + len(res)
        print(f"{cat:8s} {len(res) / cpu:9.2f} {sim / len(res):11.2f} {steps / cpu:9.0f} "
              f"{steps / t_bare:12.0f} {cpu / t_bare:7.1f}x {ok:4d}/{len(res)}")  # fmt: skip
    print(f"all      {tot_n / tot_cpu:9.2f} trials/s ({tot_cpu:.1f} CPU s for {tot_n:.0f} trials)")


if __name__ == "__main__":
    main()
