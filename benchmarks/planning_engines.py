"""Planning time of the temporal engines on the assembly task for 1, 3 and 6 connectors.

Baseline: the default engine (lpg), measured in the same run; the thesis' POPF time (0.52 s,
section 5.6.1) is printed beside it for reference. Each cell is the median of `--repeats` runs
of the engine call alone (problem generation excluded).

    python benchmarks/planning_engines.py [--repeats 3] [--timeout 60] [--engines lpg aries]
"""

import argparse
import statistics

from bttamp.manipulation import knowledge as kb
from bttamp.manipulation import planning as pl

THESIS_POPF_S = 0.52


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--engines", nargs="+", default=["lpg", "aries"])
    args = ap.parse_args()
    print(
        f"{'connectors':>10} {'engine':>8} {'actions':>8} {'median s':>9} "
        f"{'x baseline':>11} {'x thesis':>9}"
    )
    for n in (1, 3, 6):
        cell = kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(n))
        domain = pl.load_domain(predicates=cell.predicates)
        base = None
        for engine in args.engines:
            times, actions = [], "-"
            for _ in range(args.repeats):
                store = kb.LogicalStore.from_cell(cell)
                try:
                    plan = pl.plan_from_store(domain, store, cell.goal, engine, args.timeout)
                    times.append(plan.planning_time)
                    actions = len(plan.items)
                except pl.UnsolvableError:
                    times.append(float("inf"))
            med = statistics.median(times)
            base = med if base is None else base
            print(
                f"{n:>10} {engine:>8} {actions!s:>8} {med:>9.3f} {med / base:>11.2f} "
                f"{med / THESIS_POPF_S:>9.2f}"
            )


if __name__ == "__main__":
    main()
