"""PDDL domain, problem generation, temporal planning and POPF plans (thesis 5.3.1, 5.6.1)."""

import functools
import importlib.util
import time

import pytest

from bttamp.manipulation import knowledge as kb
from bttamp.manipulation import planning as pl

# The default engine's binary comes with up-lpg (see bttamp/manipulation/planning/_planner.py).
needs_lpg = pytest.mark.skipif(
    importlib.util.find_spec("up_lpg") is None, reason="up-lpg==0.1.3 is not installed"
)


@functools.cache
def _domain():
    cell = kb.load_knowledge(kb.PREDICATES_PATH)
    return pl.load_domain(predicates=cell.predicates)  # never mutated: problems clone it


def _setup(n_connectors):
    cell = kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(n_connectors))
    return cell, _domain(), kb.LogicalStore.from_cell(cell)


def _simulate(domain, store, plan):
    """Replays the plan's happenings in time order against the definition of the durative
    semantics (at-start conditions, then at-start effects; over-all conditions across the
    interval; at-end conditions, then at-end effects) and returns the final facts."""
    schemas = pl.action_schemas(domain)
    facts = set(store.facts())
    events = []
    for k, item in enumerate(plan.items):
        events += [(item.start, 1, k, "at_start"), (item.end, 0, k, "at_end")]
    running = set()
    for _, _, k, when in sorted(events):
        item = plan.items[k]
        s = schemas[item.action]
        for pos, fact in s.ground_conditions(when, item.args):
            assert (fact in facts) == pos, (item.popf(), when, fact)
        add, dele = s.ground_effects(when, item.args)
        facts = (facts - set(dele)) | set(add)
        running = running | {k} if when == "at_start" else running - {k}
        for j in running:
            for pos, fact in s.ground_conditions("over_all", item.args) if j == k else []:
                assert (fact in facts) == pos, (item.popf(), "over all", fact)
    return facts


def test_domain_matches_schema_and_bad_domains_are_named(tmp_path):
    cell, domain, _ = _setup(1)
    assert {a.name for a in domain.actions} >= {
        "attach_end_effector",
        "detach_end_effector",
        "unfasten",
        "fasten",
        "pick",
        "place",
        "insert",
        "unplug",
        "detect_keypoints",
    }
    text = pl.DOMAIN_PATH.read_text()
    broken = tmp_path / "broken.pddl"
    broken.write_text(text.replace("(:types", "(:typos", 1))
    with pytest.raises(pl.PddlError, match=f"invalid PDDL in {broken}"):
        pl.load_domain(broken)
    drift = tmp_path / "drift.pddl"
    drift.write_text(text.replace("(port_free ?p - port)", "(port_free ?p - location)"))
    with pytest.raises(pl.PddlError, match=r"predicate port_free\('location',\): schema declares"):
        pl.load_domain(drift, predicates=cell.predicates)


def test_action_schemas_read_durative_conditions():
    _, domain, _ = _setup(1)
    unfasten = pl.action_schemas(domain)["unfasten"]
    args = ("ur10e", "nut_driver", "module_a", "old_site")
    assert (True, ("gripper_type", ("nut_driver", "drive"))) in unfasten.ground_conditions(
        "at_start", args
    )
    assert (True, ("located", ("module_a", "old_site"))) in unfasten.ground_conditions(
        "over_all", args
    )
    assert unfasten.ground_effects("at_end", args) == (
        [("free", ("module_a",))],
        [("fastened", ("module_a", "old_site"))],
    )


@needs_lpg
@pytest.mark.parametrize("n_connectors", [1, 3, 6])
def test_plans_for_1_3_6_connectors_are_valid(n_connectors, capsys):
    cell, domain, store = _setup(n_connectors)
    t0 = time.perf_counter()
    plan = pl.plan_from_store(domain, store, cell.goal, timeout=60)
    wall = time.perf_counter() - t0
    facts = _simulate(domain, store, plan)
    assert set(cell.goal) <= facts
    pl.validate(pl.problem_from_store(domain, store, cell.goal), plan)  # a second implementation
    # each connector is unplugged and inserted exactly once
    assert sum(i.action == "insert" for i in plan.items) == n_connectors
    parsed = pl.parse_popf(plan.popf())  # POPF prints milliseconds
    assert [(i.action, i.args) for i in parsed] == [(i.action, i.args) for i in plan.items]
    assert [i.start for i in parsed] == pytest.approx([i.start for i in plan.items], abs=1e-3)
    with capsys.disabled():
        print(
            f"\n[planning] {n_connectors} connector(s): {len(plan.items)} actions, "
            f"makespan {plan.makespan:.1f} s, engine {plan.engine} {plan.planning_time:.2f} s "
            f"(with problem generation {wall:.2f} s)"
        )


def test_popf_lines_and_parse_errors():
    item = pl.PlanItem(5.1, "attach_end_effector", ("ur10e", "nut_driver", "rack"), 20.0)
    assert item.popf() == "5.100: (attach_end_effector ur10e nut_driver rack) [20.000]"
    lpg_line = "5.0005:   (ATTACH_END_EFFECTOR UR10E NUT_DRIVER RACK) [20.0000]"
    assert pl.parse_popf("; LPG\n" + lpg_line) == (
        pl.PlanItem(5.0005, "attach_end_effector", ("ur10e", "nut_driver", "rack"), 20.0),
    )
    cell, domain, store = _setup(1)
    bad = pl.Plan(
        (pl.PlanItem(0.0, "detach_end_effector", ("ur10e", "nut_driver", "rack"), 20.0),),
        "hand",
        0.0,
    )
    with pytest.raises(pl.PlanningError, match="invalid plan"):
        pl.validate(pl.problem_from_store(domain, store, cell.goal), bad)
    with pytest.raises(ValueError, match="plan line 2"):
        pl.parse_popf("0.0: (a) [1]\nnot a plan line")


def test_unsolvable_and_unknown_engine_messages():
    cell, domain, store = _setup(1)
    store.remove_fact("tool_in_rack", ("nut_driver", "rack"))  # the nut driver is gone
    with pytest.raises(pl.UnsolvableError, match=r"\(fastened module_a new_site\)"):
        pl.plan_from_store(domain, store, cell.goal)
    with pytest.raises(pl.PddlError, match="unknown objects"):
        pl.problem_from_store(domain, store, [("plugged", ("conn9", "module_port0"))])
    with pytest.raises(pl.PlanningError, match="'no-such-engine' is not available"):
        pl.solve(pl.problem_from_store(domain, store, cell.goal), engine="no-such-engine")
