"""Host interpreter speed: time per tick against py_trees 2.6 on the same trees.

Trees of 10, 100 and 1000 nodes with mixed composites (``bt_common.mixed_tree``); every
leaf follows the same status pattern in both libraries, and the root statuses of the
two are checked equal tick by tick. Target: no slower than py_trees (ratio >= 1).

  ./venv-run python benchmarks/bt_host.py [--sizes 10 100 1000] [--ticks 300]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from bt_common import built, leaf_status  # noqa: E402

from bttamp import bt  # noqa: E402

try:
    import py_trees
except ImportError:  # the baseline is optional
    py_trees = None


class HostBench(bt.HostAction):
    def on_running(self):
        return leaf_status(self.blackboard["step"], self.node.values["id"].value)


def _py_trees_tree(tree: bt.Tree, clock: dict):
    P = py_trees.common.Status
    to_py = {int(bt.SUCCESS): P.SUCCESS, int(bt.FAILURE): P.FAILURE, int(bt.RUNNING): P.RUNNING}

    class Bench(py_trees.behaviour.Behaviour):
        def __init__(self, name, leaf_id):
            super().__init__(name)
            self.leaf_id = leaf_id

        def update(self):
            return to_py[leaf_status(clock["step"], self.leaf_id)]

    def make(i: int):
        n = tree.nodes[i]
        kids = [make(c) for c in n.children]
        name = f"n{i}"
        if n.type == "Bench":
            return Bench(name, n.values["id"].value)
        if n.type == "Inverter":
            return py_trees.decorators.Inverter(name, kids[0])
        if n.type == "Parallel":
            return py_trees.composites.Parallel(
                name, py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=False), kids
            )
        memory = n.type in ("Sequence", "Fallback")
        cls = py_trees.composites.Sequence if "Sequence" in n.type else py_trees.composites.Selector
        return cls(name, memory, kids)

    return make(0), {
        P.SUCCESS: int(bt.SUCCESS),
        P.FAILURE: int(bt.FAILURE),
        P.RUNNING: int(bt.RUNNING),
    }


def ticked_per_tick(tree: bt.Tree, ticks: int) -> float:
    bb = {"step": 0}
    host = bt.HostTree(tree, {"Bench": HostBench}, bb)
    total = 0
    for t in range(ticks):
        bb["step"] = t
        host.tick(0.01 * t)
        total += sum(s != bt.IDLE for s in host.last.statuses)
    return total / ticks


def _best(run, reps: int = 3) -> tuple[float, list[int]]:
    out = [run() for _ in range(reps)]  # fresh trees each time; the best time is reported
    return min(o[0] for o in out), out[0][1]


def bench_host(tree: bt.Tree, ticks: int) -> tuple[float, list[int]]:
    def run():
        bb = {"step": 0}
        host = bt.HostTree(tree, {"Bench": HostBench}, bb)
        roots = []
        start = time.perf_counter()
        for t in range(ticks):
            bb["step"] = t
            roots.append(int(host.tick(0.01 * t)))
        return (time.perf_counter() - start) / ticks, roots

    return _best(run)


def bench_py_trees(tree: bt.Tree, ticks: int) -> tuple[float, list[int]]:
    def run():
        clock = {"step": 0}
        root, back = _py_trees_tree(tree, clock)
        roots = []
        start = time.perf_counter()
        for t in range(ticks):
            clock["step"] = t
            root.tick_once()
            roots.append(back[root.status])
        return (time.perf_counter() - start) / ticks, roots

    return _best(run)


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    p.add_argument("--ticks", type=int, default=300)
    args = p.parse_args()
    if py_trees is None:
        print("py_trees is not installed: the baseline is skipped (pip install 'py_trees==2.6.*').")
    else:
        print(f"baseline: py_trees {py_trees.version.__version__}")
    print(
        f"{'nodes':>6} {'ticked/tick':>11} {'bttamp us/tick':>15} {'py_trees us/tick':>17} {'ratio':>6} {'same roots':>10}"
    )
    for n in args.sizes:
        tree = built(n)
        ticks = max(20, args.ticks * 100 // max(n, 100))
        ours, roots = bench_host(tree, ticks)
        ticked = ticked_per_tick(tree, ticks)
        if py_trees is None:
            print(f"{n:>6} {ticked:>11.1f} {ours * 1e6:>15.1f} {'-':>17} {'-':>6} {'-':>10}")
            continue
        base, base_roots = bench_py_trees(tree, ticks)
        print(
            f"{n:>6} {ticked:>11.1f} {ours * 1e6:>15.1f} {base * 1e6:>17.1f} {base / ours:>6.2f} {str(roots == base_roots):>10}"
        )


if __name__ == "__main__":
    main()
