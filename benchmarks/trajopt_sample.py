"""CPU cost of the gait library per candidate on a fixed sample, against the full run's verdicts.

The sample: 16 solver-feasible candidates evenly spaced through the full library's solving
order plus 4 it found infeasible (stall stops), all cold-started as the library does. Per
candidate it prints the verdict (and whether it agrees with ``results/gait_library/full``),
IPOPT iterations, CPU s of the whole candidate (initial guess + solve, this process, all
threads) and IPOPT's split: Hessian, constraint Jacobian, the rest (linear solver and IPOPT).
``--rows`` picks other positions (e.g. the full run's stall stops with ``--set stall_iter=0``,
to check whether they are truly infeasible).

  MENAGERIE_ROOT=/work/shared/menagerie OPENBLAS_NUM_THREADS=1 \\
    .venv/bin/python benchmarks/trajopt_sample.py [--ipopt name=value ...] [--n 20]

Reports CPU time (``time.process_time``), not wall: the machine is shared.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import pathlib
import time

os.environ.setdefault("MENAGERIE_ROOT", "/work/shared/menagerie")

import numpy as np  # noqa: E402

FULL = pathlib.Path("results/gait_library/full/candidates.csv")
INFEASIBLE = (29, 190, 511, 700)  # stall stops of the full run (positions in solving order)


def sample(rows) -> list[int]:
    feas = [i for i, r in enumerate(rows) if r["feasible"] == "True"]
    pick = [feas[int(k)] for k in np.linspace(0, len(feas) - 1, 16)]
    return sorted(pick + list(INFEASIBLE))


def _value(v: str):
    if v in ("True", "False"):
        return v == "True"
    for f in (int, float):
        try:
            return f(v)
        except ValueError:
            pass
    return v


def main(argv=None) -> dict:
    from bttamp.experiments.gait_library import Config, candidates, ows_config
    from bttamp.trajopt import OWSProblem

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=20, help="first n of the sample")
    ap.add_argument("--ipopt", nargs="*", default=[], help="extra IPOPT options name=value")
    ap.add_argument("--set", nargs="*", default=[], help="OWSConfig fields name=value")
    ap.add_argument("--rows", type=int, nargs="*", help="these solving-order positions instead")
    a = ap.parse_args(argv)
    rows = list(csv.DictReader(FULL.open()))
    cfg = Config(crossed_limit=-1, wide_limit=-1)
    cands = candidates(cfg)
    assert len(cands) == len(rows), "the full run's candidate list changed"
    extra = tuple((k, _value(v)) for k, v in (s.split("=", 1) for s in a.ipopt))
    fields = {k: _value(v) for k, v in (s.split("=", 1) for s in a.set)}
    ows = dataclasses.replace(ows_config(cfg), ipopt_extra=extra, **fields)
    load0 = os.getloadavg()
    c0 = time.process_time()
    prob = OWSProblem(ows)
    prob.solver("left")
    build = time.process_time() - c0
    print(f"build {build:.1f} CPU s; config {fields} ipopt {dict(extra)}", flush=True)
    out = {"cpu": [], "iter": [], "agree": [], "feasible": [], "hess": [], "jac": []}
    for i in a.rows if a.rows else sample(rows)[: a.n]:
        tr = cands[i].transition
        c0 = time.process_time()
        sol = prob.solve(tr)
        cpu = time.process_time() - c0
        st = prob.solver(tr.stance)[0].stats()
        hess, jac = st.get("t_proc_nlp_hess_l", 0.0), st.get("t_proc_nlp_jac_g", 0.0)
        ref = rows[i]["feasible"] == "True"
        out["cpu"].append(cpu)
        out["iter"].append(sol.iterations)
        out["agree"].append(sol.feasible == ref)
        out["feasible"].append(sol.feasible)
        out["hess"].append(hess)
        out["jac"].append(jac)
        print(f"{i:4d} {sol.feasible!s:5} (full run {ref!s:5}) it {sol.iterations:3d} "
              f"cpu {cpu:5.2f} hess {hess:4.2f} jac {jac:4.2f} rest {cpu - hess - jac:4.2f} "
              f"{sol.reason[:70]}", flush=True)  # fmt: skip
    cpu = np.array(out["cpu"])
    res = {
        "n": len(cpu), "cpu_mean_s": float(cpu.mean()), "cpu_total_s": float(cpu.sum()),
        "iterations_mean": float(np.mean(out["iter"])), "agree": int(np.sum(out["agree"])),
        "feasible": int(np.sum(out["feasible"])), "hess_s": float(np.sum(out["hess"])),
        "jac_s": float(np.sum(out["jac"])), "load_start": load0, "load": os.getloadavg(),
        "build_cpu_s": build,
    }  # fmt: skip
    print(res, flush=True)
    return res


if __name__ == "__main__":
    main()
