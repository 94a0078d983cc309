"""The plan executor on scripted skill outcomes: success, failure and replanning, parallel
branches, halting, condition checks (thesis section 5.3.1, Table 5.2)."""

import importlib.util

import pytest

from bttamp import bt
from bttamp.manipulation import knowledge as kb
from bttamp.manipulation import planning as pl

# The default engine's binary comes with up-lpg (see bttamp/manipulation/planning/_planner.py).
needs_lpg = pytest.mark.skipif(
    importlib.util.find_spec("up_lpg") is None, reason="up-lpg==0.1.3 is not installed"
)


class Script:
    """Scripted skill outcomes: each skill runs `ticks[type]` ticks (default 2), then fails if
    `failures[(type, first port value)]` still has failures left, else succeeds."""

    def __init__(self, ticks=None, failures=None, metric=None):
        self.ticks = dict(ticks or {})
        self.failures = dict(failures or {})
        self.metric = metric  # skills read poses of named instances from it, if given
        self.log = []  # (time, event, skill type, first port value)
        self.seen = []  # (skill type, name, metric record) read at on_start


class Scripted(bt.HostAction):
    def _key(self):
        first = next(iter(self.node.model.ports))
        return self.node.type, self.get(first)

    def on_start(self):
        s = self.blackboard["kb"]
        s.log.append((self.time, "start", *self._key()))
        name = self._key()[1]
        if s.metric is not None and name in s.metric.names():
            s.seen.append((self.node.type, name, s.metric.query(name)))
        self.left = s.ticks.get(self.node.type, 2)
        return self.on_running()

    def on_running(self):
        s = self.blackboard["kb"]
        self.left -= 1
        if self.left > 0:
            return bt.RUNNING
        key = self._key()
        if s.failures.get(key, 0) > 0:
            s.failures[key] -= 1
            s.log.append((self.time, "fail", *key))
            return bt.FAILURE
        s.log.append((self.time, "success", *key))
        return bt.SUCCESS

    def on_halted(self):
        self.blackboard["kb"].log.append((self.time, "halt", *self._key()))


SKILLS = {name: type(name, (Scripted,), {}) for name in pl.SKILLS}


@pytest.fixture(scope="module")
def domain():
    return pl.load_domain()


def _world(n_connectors=1):
    cell = kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(n_connectors, 2))
    return cell, kb.LogicalStore.from_cell(cell)


def _executor(domain, store, goal, script, **config):
    cfg = pl.ExecutorConfig(**{"max_replans": 2, "dt": 0.5, **config})
    return pl.Executor(domain, store, goal, SKILLS, context=script, config=cfg)


def _plan(*lines):
    return pl.Plan(pl.parse_popf("\n".join(lines)), "hand", 0.0)


# A hand-written start of the assembly plan: detect_keypoints(conn0) needs only the robot
# initialized, so it is independent of attach_end_effector and runs beside it.
HEAD = (
    "0.0: (init_robot ur10e) [5]",
    "5.0: (attach_end_effector ur10e nut_driver rack) [20]",
    "5.0: (detect_keypoints ur10e conn0) [3]",
)
HEAD_GOAL = [("attached", ("ur10e", "nut_driver")), ("keypoints_known", ("conn0",))]


def test_action_graph_links_and_parallel_branches(domain):
    graph = pl.build_graph(_plan(*HEAD).items, pl.action_schemas(domain))
    causal = {(a.source, a.target, a.fact) for a in graph.arcs if a.kind == "causal"}
    assert causal == {(0, 1, ("initialized", ("ur10e",))), (0, 2, ("initialized", ("ur10e",)))}
    assert graph.independent(1, 2) and not graph.independent(0, 2)
    assert "a0 -> a1" in graph.dot()


def test_success_runs_independent_actions_in_parallel(domain):
    cell, store = _world()
    script = Script(ticks={"CartesianMove": 4})
    result = _executor(domain, store, HEAD_GOAL, script).run(_plan(*HEAD))
    assert result.success and result.counters.replans == 0 and not result.failures
    done = {e.item.action: e for e in result.executed}
    attach, detect = done["attach_end_effector"], done["detect_keypoints"]
    assert detect.start == attach.start and detect.end < attach.end  # overlapped
    assert min(attach.start, detect.start) >= done["init_robot"].end  # causal links respected
    assert result.counters.behaviors == 3
    assert result.counters.actions == sum(e[1] == "start" for e in script.log)
    assert store.holds("attached", ("ur10e", "nut_driver")) and not store.holds(
        "hand_free", ("ur10e",)
    )


@needs_lpg
def test_full_plan_success_and_counters(domain):
    cell, store = _world(1)
    script = Script()
    result = _executor(domain, store, cell.goal, script).run()
    assert result.success, result.message
    (plan,) = result.plans
    assert result.counters.behaviors == len(plan.items) == len(result.executed)
    assert result.counters.actions == sum(e[1] == "start" for e in script.log)
    assert all(store.holds(*f) for f in cell.goal)
    # every action started after all its predecessors in the graph had finished
    graph = pl.build_graph(plan.items, pl.action_schemas(domain))
    ends = {e.item: e for e in result.executed}
    for a in graph.arcs:
        assert ends[graph.items[a.target]].start >= ends[graph.items[a.source]].end


@needs_lpg
def test_one_failed_insertion_is_recovered_by_the_tree(domain):
    cell, store = _world(1)
    script = Script(failures={("Insert", "conn0"): 1})
    result = _executor(domain, store, cell.goal, script).run()
    assert result.success and result.counters.replans == 0
    inserts = [e for e in script.log if e[1:3] == ("start", "Insert") and e[3] == "conn0"]
    assert len(inserts) == 2  # the Fallback's VisualServo + Insert branch


@needs_lpg
def test_failed_tree_halts_records_and_replans(domain):
    cell, store = _world(1)
    script = Script(failures={("Insert", "conn0"): 2})
    result = _executor(domain, store, cell.goal, script).run()
    assert result.success, result.message
    assert result.counters.replans == 1 and len(result.plans) == 2
    (failure,) = result.failures
    assert failure.item.action == "insert" and "behavior tree failed at" in failure.reason
    assert "electromechanical_trees.xml" in failure.reason and "Insert" in failure.reason
    replan = [(i.action, i.args[2] if len(i.args) > 2 else None) for i in result.plans[1].items]
    assert ("insert", "conn0") in replan and ("unplug", "conn0") not in replan  # still held


def test_failure_halts_parallel_branch_and_undoes_its_reservations(domain):
    cell, store = _world()
    before = store.facts()
    script = Script(ticks={"ZeroForceTorque": 5}, failures={("DetectKeypoints", "conn0"): 1})
    result = _executor(domain, store, HEAD_GOAL, script, max_replans=0).run(_plan(*HEAD))
    assert not result.success and result.message.startswith("gave up after 0 replan(s)")
    assert result.failures[0].item.action == "detect_keypoints"
    assert ("halt", "ZeroForceTorque", "ur10e") in [e[1:] for e in script.log]
    # attach's at-start effects (hand_free, tool_in_rack deleted) were undone; init's remain
    assert store.facts() == (before - {("uninitialized", ("ur10e",))}) | {
        ("initialized", ("ur10e",))
    }


def test_over_all_condition_violated_by_the_world(domain):
    cell, store = _world()
    plan = _plan(*HEAD[:2], "25.0: (unfasten ur10e nut_driver module_a old_site) [30]")

    def knock_off_tool(time, store):  # the nut driver falls off during unfastening
        if store.holds("free", ("module_a",)) is False and any(
            e[2] == "DriveNuts" for e in script.log
        ):
            store.remove_fact("attached", ("ur10e", "nut_driver"))

    script = Script(ticks={"DriveNuts": 4})
    ex = pl.Executor(
        domain,
        store,
        [("free", ("module_a",))],
        SKILLS,
        context=script,
        config=pl.ExecutorConfig(max_replans=0),
        on_tick=knock_off_tool,
    )
    result = ex.run(plan)
    (failure,) = result.failures
    assert failure.item.action == "unfasten"
    assert "over-all condition(s) ['(attached ur10e nut_driver)'] became false" in failure.reason
    assert ("halt", "DriveNuts", "old_site") in [e[1:] for e in script.log]


def test_at_start_condition_and_unsolvable_replan(domain):
    cell, store = _world()
    store.remove_fact("tool_in_rack", ("nut_driver", "rack"))  # the driver is not in the rack
    result = _executor(domain, store, cell.goal, Script()).run(_plan(*HEAD))
    assert (
        "at-start condition(s) ['(tool_in_rack nut_driver rack)'] false"
        in result.failures[0].reason
    )
    assert result.message.startswith("replanning failed") and "unreachable" in result.message


def test_moved_tool_rack_pose_flows_into_the_running_plan(domain, tmp_path):
    """A fiducial update of the rack during Init reaches the attach tree's CartesianMove."""
    cell, store = _world()
    metric = kb.SQLiteMetricStore(tmp_path / "metric.db")
    metric.insert("rack", "pose", kb.pose_value((0.6, -0.4, 0.0), (1, 0, 0, 0)), stamp=0.0)
    camera = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 0.0))  # looking down
    tag = ((0.62, 0.38, 1.0), (0.0, 1.0, 0.0, 0.0))

    def perception(time, store):
        if time >= 1.0 and len(metric.history("rack")) == 1:
            kb.push_fiducial_pose(metric, "rack", camera, tag, stamp=time)

    script = Script(metric=metric)
    ex = pl.Executor(
        domain,
        store,
        HEAD_GOAL,
        SKILLS,
        context=script,
        on_tick=perception,
        config=pl.ExecutorConfig(dt=0.5),
    )
    assert ex.run(_plan(*HEAD)).success
    (seen,) = [
        rec for skill, name, rec in script.seen if (skill, name) == ("CartesianMove", "rack")
    ]
    assert seen.version == 2 and seen.stamp == 1.0
    # camera rotated pi about x: the tag at (0.62, 0.38, 1.0) in the camera is (0.62, -0.38, 0)
    assert seen.value["position"] == pytest.approx([0.62, -0.38, 0.0], abs=1e-12)


def test_missing_tree_is_named(domain, tmp_path):
    path = tmp_path / "trees.xml"
    path.write_text(pl.TREES_PATH.read_text().replace('ID="place"', 'ID="put"'))
    cell, store = _world()
    with pytest.raises(ValueError, match=r"no behavior tree for action\(s\) \['place'\]"):
        pl.Executor(domain, store, cell.goal, SKILLS, trees=path)
