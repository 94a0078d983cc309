"""One insertion-and-removal trial on the bench (thesis §5.6.3): Insert, then Unplug.

``run_trial`` builds the bench with the true port at the given error, runs the Insert tree and
(if it succeeded) the Unplug tree, and returns per-phase outcome and cumulative time.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bttamp.bt import SUCCESS
from bttamp.manipulation.skills.insertion_contact import (
    connector_entry,
    params_from_entry,
    pull_travel,
)
from bttamp.manipulation.skills.insertion_control import InsertionPlant
from bttamp.manipulation.skills.insertion_edge import edge_bounds
from bttamp.manipulation.skills.insertion_phases import InsertionMemory, SearchConfig
from bttamp.manipulation.skills.insertion_tree import insert_tree, make_tree, run_tree, unplug_tree
from bttamp.manipulation.skills.insertion_world import BenchConfig, make_bench

__all__ = ["TRIAL_PHASES", "TrialResult", "run_trial"]

TRIAL_PHASES = ("Meet", "Search", "Embed", "Lock", "Unlock", "Unplug")


class TrialResult(NamedTuple):
    """ok: {phase: bool} phase completed (Search: an entry that was not a miss); time: {phase:
    s} cumulative time at its end
    (insertion phases from the insertion's start, Unlock/Unplug from the removal's start; NaN
    when not reached); jams: Deconflict count; misses: recovered misses (Recover runs after
    the tip slid off the port); inserted, removed: bool; log: phase log."""

    ok: dict
    time: dict
    jams: int
    misses: int
    inserted: bool
    removed: bool
    log: list


def run_trial(g, port_pose, search: SearchConfig | None = None, bench: BenchConfig | None = None,
              timeout: float = 60.0, phase=None, pbvs=None) -> TrialResult:  # fmt: skip
    """Runs Insert then Unplug for connector variant ``g`` with the true port at ``port_pose``
    (6,) in the estimated hole frame (m, rad). ``phase``: ``PhaseParams`` or overrides; the
    pull-test travel limit comes from ``g``'s lock geometry (``pull_travel``). ``pbvs``: an
    ``insertion_pbvs.PbvsConfig`` for the PBVS Meet (the bench gets its camera and marker),
    None for the linear Meet."""
    import dataclasses

    p = params_from_entry(connector_entry(g), phase, travel=pull_travel(g), bounds=edge_bounds(g))
    if pbvs is not None and pbvs.sensor == "camera":
        bench = dataclasses.replace(bench or BenchConfig(), marker=True)
    plant = InsertionPlant(make_bench(g, np.asarray(port_pose, float), bench),
                           v_max=(p.phase.speed_limit, 2.0))  # fmt: skip
    sensor = None
    if pbvs is not None:
        from bttamp.manipulation.skills.insertion_pbvs import make_sensor

        sensor = make_sensor(plant.bench, pbvs)
    mem = InsertionMemory()
    strategy = "spiral" if search is None else search.strategy
    meet = "Meet" if pbvs is None else "PbvsMeet"
    tree = make_tree(insert_tree(strategy, p.phase.embed_attempts, p.phase.search_attempts, meet),
                     plant, p, mem, search, sensor=sensor, pbvs=pbvs)  # fmt: skip
    inserted = run_tree(tree, plant, timeout) == SUCCESS
    if sensor is not None:
        sensor.close()
    t_removal = plant.time
    removed = False
    if inserted:
        tree = make_tree(unplug_tree(), plant, p, mem, search)
        removed = run_tree(tree, plant, timeout) == SUCCESS
    ok = dict.fromkeys(TRIAL_PHASES, False)
    t = dict.fromkeys(TRIAL_PHASES, float("nan"))
    log = mem.log
    for j, (when, phase, event) in enumerate(log):
        name = {"PullTest": "Lock", "Extract": "Unplug"}.get(phase, phase)
        if name not in ok or not event.startswith("SUCCESS"):
            continue
        if name == "Search" and _missed_after(log, j):  # a false entry: not a completed search
            continue
        ok[name] = True
        t[name] = when - (t_removal if name in ("Unlock", "Unplug") else 0.0)
    ok["Lock"] = ok["Lock"] and inserted
    return TrialResult(ok, t, mem.jams, len(mem.misses), inserted, removed, list(mem.log))


def _missed_after(log, j) -> bool:
    """Whether the Search success at ``log[j]`` turned out a miss (the tip slid off the port,
    or the probe found it beside the port) before the next Search ran."""
    for _, phase, event in log[j + 1 :]:
        if phase == "Search":
            return False
        if "slid past" in event or "beside the port" in event:
            return True
    return False
