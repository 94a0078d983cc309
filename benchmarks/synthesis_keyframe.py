"""Keyframe push-recovery game: bttamp's explicit GR(1) solver vs omega (BDDs) and SLUGS.

For 12 (3x4), 30 (5x6) and 56 (7x8) cells per axis, safety and + liveness, variant "a"
(a push restarts the recovery clock), random TO table keeping 70% of the transitions:

* bttamp: end to end from (config, table) to strategy tables: arena build (bit packing) +
  GR(1) fixpoint + strategy extraction + table export; best of `--repeat` runs, each in this
  process on a fresh arena; wall time and the process CPU time (on a shared, loaded machine
  the CPU time is what an idle core would take; the wall time is what this run took); peak
  numpy memory by tracemalloc for the 56-cell game.
* omega 0.4.0 + dd 0.6.0 (CUDD) on `keyframe_spec` of the same game, in a subprocess with a
  time limit: BDD construction of the spec, then the GR(1) fixpoint (no strategy extraction).
* SLUGS: numbers quoted from issue 5 (measured by its author on "this machine kind"; not
  re-run here: SLUGS is not installed).

Usage: MENAGERIE_ROOT=... .venv/bin/python benchmarks/synthesis_keyframe.py [--omega-limit S]
       [--repeat N] [--no-omega]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import tracemalloc

import jax

from bttamp.synthesis import KeyframeGameConfig, random_feasibility, synthesize_keyframe

SIZES = {12: (3, 4), 30: (5, 6), 56: (7, 8)}
# issue 5: SLUGS realizability, explicit strategy (s); None where not given
SLUGS = {
    (12, False): (0.57, 1.5),
    (12, True): (0.66, 1.4),
    (30, False): (7.3, 22.5),
    (30, True): (25.0, 67.0),
}


def ours(cells, live, repeat):
    n_pos, n_vel = SIZES[cells]
    cfg = KeyframeGameConfig.variant("a", n_pos=n_pos, n_vel=n_vel, liveness=live)
    table = random_feasibility(jax.random.key(0), cfg, keep=0.7)
    best = best_cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = synthesize_keyframe(cfg, table)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    peak = None
    if cells == 56:
        tracemalloc.start()
        synthesize_keyframe(cfg, table)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    win = int(res.solution.win[: res.arena.ns].sum())
    return {
        "t": best,
        "cpu": best_cpu,
        "realizable": res.realizable,
        "n_cpre": res.solution.n_cpre,
        "nodes": res.arena.n,
        "win_sys_nodes": win,
        "peak_mib": peak,
        "table_mib": table.nbytes / 2**20,
    }


def omega_child(cells, live):
    from bttamp.synthesis import keyframe_spec
    from bttamp.synthesis._omega import omega_solve

    n_pos, n_vel = SIZES[cells]
    cfg = KeyframeGameConfig.variant("a", n_pos=n_pos, n_vel=n_vel, liveness=live)
    table = random_feasibility(jax.random.key(0), cfg, keep=0.7)
    out = omega_solve(keyframe_spec(cfg, table), winning_set=False)
    print(json.dumps(out))


def omega(cells, live, limit):
    cmd = [sys.executable, __file__, "--omega-child", str(cells), str(int(live))]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=limit)
        return json.loads(p.stdout.strip().splitlines()[-1])
    except subprocess.TimeoutExpired:
        return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--omega-limit", type=float, default=300.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--omega-child", nargs=2)
    ap.add_argument("--no-omega", action="store_true", help="skip the omega baseline")
    args = ap.parse_args()
    if args.omega_child:
        return omega_child(int(args.omega_child[0]), bool(int(args.omega_child[1])))
    print(
        "cells  spec      bttamp[s]  (cpu[s])  cpre  realiz.  omega build+solve[s]  "
        "omega/bttamp  SLUGS real.+strat.[s]  SLUGS/bttamp (cpu)"
    )
    for cells in SIZES:
        for live in (False, True):
            o = ours(cells, live, args.repeat)
            run_om = cells < 56 and not args.no_omega
            om = omega(cells, live, args.omega_limit) if run_om else None
            sl = SLUGS.get((cells, live))
            om_t = None if om is None else om["t_build"] + om["t_solve"]
            om_s = (
                f"{om['t_build']:.2f}+{om['t_solve']:.2f}"
                if om
                else f"> {args.omega_limit:.0f} (not finished)"
                if run_om
                else "not run"
            )
            ratio = f"{om_t / o['t']:.0f}x" if om_t else "-"
            if om is not None:
                assert om["realizable"] == o["realizable"]
            sl_s = f"{sl[0]}+{sl[1]}" if sl else "-"
            sl_r = (
                f"{(sl[0] + sl[1]) / o['t']:.0f}x ({(sl[0] + sl[1]) / o['cpu']:.0f}x)"
                if sl
                else "-"
            )
            spec = "+liveness" if live else "safety"
            print(
                f"{cells:5d}  {spec:9s} {o['t']:9.3f}  ({o['cpu']:.3f})  {o['n_cpre']:4d}  "
                f"{o['realizable']!s:7s}  "
                f"{om_s:20s}  {ratio:12s}  {sl_s:21s}  {sl_r}",
                flush=True,
            )
            if o["peak_mib"] is not None:
                print(
                    f"       56-cell peak numpy memory (tracemalloc) {o['peak_mib']:.0f} MiB "
                    f"(TO table input itself {o['table_mib']:.0f} MiB, not counted)"
                )


if __name__ == "__main__":
    main()
