"""Executor runs of the assembly task on scripted skills, with and without injected faults.

Skills are scripted (each takes `--ticks` ticks and succeeds unless a fault says otherwise);
the manipulation world and its skills are not used. Faults, as in thesis section 5.6.1 and
issue 11's targets:

* dropped nut: the first NutDriver run of `fasten` fails (the tree's RetryUntilSuccessful);
* failed first insertion: the first Insert of conn0 fails (the tree's Fallback re-servos);
* failed insertion twice: the conn0 insert tree fails, the executor replans;
* moved tool rack: the rack's pose is pushed to the metric store mid-run and the first
  tool-changer Insert of attach fails (the tree's RetryUntilSuccessful).

Baseline: the fault-free run in the same process. Prints behaviors / actions / replans per run
(the thesis reported 34 / 148 / 2 for its real run) and the host time per run.

    python benchmarks/planning_executor.py [--connectors 3] [--trials 10]
"""

import argparse
import random
import tempfile
import time

from bttamp import bt
from bttamp.manipulation import knowledge as kb
from bttamp.manipulation import planning as pl


class _Leaf(bt.HostAction):
    def on_start(self):
        self.left = self.blackboard["kb"]["ticks"]
        return self.on_running()

    def on_running(self):
        self.left -= 1
        if self.left > 0:
            return bt.RUNNING
        faults = self.blackboard["kb"]["faults"]
        first = self.get(next(iter(self.node.model.ports)))
        key = (self.node.type, first)
        if faults.get(key, 0) > 0:
            faults[key] -= 1
            return bt.FAILURE
        return bt.SUCCESS


SKILLS = {name: type(name, (_Leaf,), {}) for name in pl.SKILLS}
FAULTS = {
    "none": {},
    "dropped nut": {("NutDriver", "module_a"): 1},
    "failed first insertion": {("Insert", "conn0"): 1},
    "failed insertion twice": {("Insert", "conn0"): 2},
    "moved tool rack": {("Insert", "ur10e"): 1},
}


def run_once(
    n_connectors: int, faults: dict, ticks: int, metric
) -> tuple[pl.ExecutionResult, float]:
    cell = kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(n_connectors))
    store = kb.LogicalStore.from_cell(cell)
    domain = pl.load_domain(predicates=cell.predicates)
    context = {"ticks": ticks, "faults": dict(faults)}

    pushed = []

    def perception(t, _store):  # the moved rack is re-detected once, 5 s into the run
        if ("Insert", "ur10e") in faults and t >= 5.0 and not pushed:
            pushed.append(t)
            kb.push_fiducial_pose(
                metric,
                "rack",
                ((0, 0, 1), (0, 1, 0, 0)),
                ((0.62, 0.38, 1.0), (0, 1, 0, 0)),
                stamp=t,
            )

    ex = pl.Executor(domain, store, cell.goal, SKILLS, context=context, on_tick=perception)
    t0 = time.perf_counter()
    result = ex.run()
    return result, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connectors", type=int, default=3)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--ticks", type=int, default=2)
    args = ap.parse_args()
    rng = random.Random(0)
    tmp = tempfile.TemporaryDirectory()
    metric = kb.SQLiteMetricStore(f"{tmp.name}/metric.db")
    print(
        f"{'faults':>24} {'ok':>3} {'behaviors':>9} {'actions':>7} {'replans':>7} "
        f"{'plan s':>7} {'host s':>7} {'x baseline':>10}"
    )
    base = None
    trials = [("none", FAULTS["none"])] + [
        (name, FAULTS[name]) for name in (rng.choice(list(FAULTS)[1:]) for _ in range(args.trials))
    ]
    for name, faults in trials:
        result, host = run_once(args.connectors, faults, args.ticks, metric)
        plan_s = sum(p.planning_time for p in result.plans)
        base = host if base is None else base
        c = result.counters
        print(
            f"{name:>24} {'yes' if result.success else 'NO':>3} {c.behaviors:>9} {c.actions:>7} "
            f"{c.replans:>7} {plan_s:>7.2f} {host:>7.2f} {host / base:>10.2f}"
        )


if __name__ == "__main__":
    main()
