"""The §5.6.1 task on the physical world: the module's output check, the connector bridge, and
an executor run of the attach tree recovering from a moved tool rack and replanning after a
lock fault, and an arm insertion with a re-grasp (C MuJoCo)."""

import re

import numpy as np
import pytest

from bttamp.manipulation import SKILLS, ArmKinematics, ArmWorld, skill_registry
from bttamp.manipulation import _assembly as asm
from bttamp.manipulation import planning as pl
from bttamp.sim import arm_constants as K
from bttamp.sim import arm_mechanisms as mech
from bttamp.sim.arm import make_arm_scene

pytestmark = pytest.mark.filterwarnings("ignore:Attach conflict")
TREES = asm.__file__.replace("_assembly.py", "assembly_trees.xml")


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics()


def _world(kin, categories=("dsub",)):
    w = ArmWorld(make_arm_scene(), kin)
    w.advance(0.1)
    w.binding = asm.AssemblyBinding.default(list(categories))
    w.bench = asm.BenchBridge(w.scene.cfg.geometries(), 1e-3, np.random.default_rng(0))
    w.frames.add_frame("rack", asm._body_T(w, K.RACK))
    return w


def test_module_output_is_invalid_until_module_nuts_and_plugs_are_in_place(kin):
    w = _world(kin)
    out = asm.module_output(w, w.binding, {"conn0": "module_port0"})
    # at the start the module is fastened at site A, 440 mm from site B, plugs in storage
    assert not out["valid"] and not out["module_seated"]
    assert out["module_offset_mm"] == pytest.approx(440.0, abs=1.0)
    assert not out["stud_b0_fastened"] and not out["stud_b1_fastened"]
    assert not out["conn0_in_module_port0"]
    asm.seat_plug(w, "dsub", "port_dsub")  # the plug in place, but no bench insertion passed
    assert not asm.module_output(w, w.binding, {"conn0": "module_port0"})["conn0_in_module_port0"]
    w.bench.results["module_port0"] = {"ok": True, "locked": True}
    assert asm.module_output(w, w.binding, {"conn0": "module_port0"})["conn0_in_module_port0"]
    for _ in range(100):  # the seated plug stays seated under the world's physics
        w.step()
    assert asm.module_output(w, w.binding, {"conn0": "module_port0"})["conn0_in_module_port0"]


def test_bench_bridge_fails_a_wrong_port_estimate_and_succeeds_after_reperception():
    geoms = make_arm_scene().cfg.geometries()
    bridge = asm.BenchBridge(geoms, 1e-3, np.random.default_rng(1))
    bridge.faults["module_port0"] = 0.03  # 30 mm off: outside the search pattern
    bridge.perceive("module_port0")
    ok, dt, reason = bridge.run("insert", "dsub", "module_port0")
    assert not ok and reason and dt > 0
    assert bridge.results["module_port0"]["error_mm"] == pytest.approx(30.0)
    err = bridge.perceive("module_port0")
    assert np.linalg.norm(err[:3]) <= 1e-3
    ok, _, reason = bridge.run("insert", "dsub", "module_port0")
    assert ok, reason
    assert bridge.results["module_port0"]["ok"] and bridge.results["module_port0"]["locked"]


def _run_attach_plan(w, max_replans: int):
    """Runs the plan init_robot -> attach_end_effector(nut_driver) on world ``w`` through the
    executor with the assembly trees; returns (result, logical store)."""
    from bttamp.manipulation import knowledge as kb

    cell = kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(0, 2, []))
    store = kb.LogicalStore.from_cell(cell)
    domain = pl.load_domain(predicates=cell.predicates)
    goal = [("attached", ("ur10e", "nut_driver"))]
    t0 = w.time
    ex = pl.Executor(domain, store, goal, SKILLS, context=w, trees=TREES,
                     registry=skill_registry(), advance=lambda t: w.advance(t0 + t),
                     config=pl.ExecutorConfig(max_replans=max_replans, dt=0.01))  # fmt: skip
    plan = pl.Plan(pl.parse_popf("0: (init_robot ur10e) [5]\n"
                                 "5: (attach_end_effector ur10e nut_driver rack) [20]"), "hand", 0)  # fmt: skip
    return ex.run(plan), store


def test_attach_tree_relocates_a_moved_rack_and_a_lock_fault_makes_the_executor_replan(kin):
    """A two-action plan on the world with two faults. The rack is moved after the survey and
    the quick changer fails to lock twice (``inject_fault``): the attach fails, the tree's
    fallback re-measures the rack from its fiducial (the frame store gets the moved pose), the
    retry fails to lock again; the executor halts, records why and replans from the current
    knowledge base (init done, attach undone), and the new plan's attach seats at the
    re-measured rack and locks the driver: one replan. (Without the re-measured frame it
    would not seat: "driver not seated: 15.6 mm off" in the task runs.)"""
    w = _world(kin, ())
    asm.move_rack(w, np.array([0.012, -0.01, 0.0]))
    asm.inject_fault(w, "lock", K.DRIVER, 2)
    result, store = _run_attach_plan(w, max_replans=1)
    assert result.success, result.message
    assert mech.tool_in_hand(w.scene, w.data) == K.DRIVER
    fails = [what for _, who, what in w.log if "AttachTool" in who and "FAILURE" in what]
    assert len(fails) == 2 and all("did not lock" in f for f in fails), w.log
    moved = w.frames.world("rack")[:3, 3] - asm._body_T(w, K.RACK)[:3, 3]
    np.testing.assert_allclose(moved, 0, atol=1e-6)  # the frame store has the moved rack
    assert result.counters.replans == 1 and len(result.plans) == 2
    (failure,) = result.failures
    assert failure.item.action == "attach_end_effector" and "AttachTool" in failure.reason
    assert [i.action for i in result.plans[1].items] == ["attach_end_effector"]
    assert result.counters.behaviors == 3
    assert store.holds("attached", ("ur10e", "nut_driver"))


def test_arm_unplugs_regrasps_and_inserts_an_iec_plug_with_the_insertion_phases(kin):
    """plugging 'arm': the 2F-85 grasps the IEC plug in its storage port 3 mm above the
    nominal grasp height (a grasp that slid), the Unlock/Extract phases pull it out on the
    arm's compliance controller; ReseatConnector measures the 3 mm in hand, puts the plug back
    into storage with the insertion phases, lets go and grasps it again at the nominal height;
    the fingers carry it and the Meet/Search/Embed phases insert it into the module port under
    a 1 mm port-estimate error. The checks are the plug's own pose in the world (the sim state,
    not the phases' estimate): held within 1 mm of the nominal grasp after the re-grasp, out of
    storage, then within 1 mm of its seated pose after the fingers let go; the module output
    check passes for the port."""
    from bttamp.manipulation import _arm_insertion as ai
    from bttamp.sim import arm_connectors as ac
    from bttamp.sim.arm import ArmSceneConfig

    w = ArmWorld(make_arm_scene(ArmSceneConfig(tool_in_hand=K.GRIPPER)), kin)
    w.advance(0.1)
    w.binding = asm.AssemblyBinding.default(["iec"])
    w.bench = asm.BenchBridge(w.scene.cfg.geometries(), 1e-3, np.random.default_rng(0))
    w.plugging = "arm"
    ai.set_connector_friction(w)
    w.bench.faults["module_port0"] = 1e-3  # the estimate 1 mm off
    xml = ('<root BTCPP_format="4"><BehaviorTree ID="T"><Sequence>'
           '<UnplugConnector object="conn0" port="storage_port0" grasp_rise="0.009"/>'
           '<ReseatConnector object="conn0"/>'
           '<InsertConnector object="conn0" port="module_port0"/>'
           '</Sequence></BehaviorTree></root>')  # fmt: skip
    from bttamp.manipulation import make_host_tree, tick_until_done

    z0 = w.data.xpos[w.model.body("plug_iec").id][:2].copy()  # in storage
    tree = make_host_tree(xml, w, record=True)
    status = tick_until_done(tree, w, 150.0, 0.01)
    reasons = [e for e in w.log if "FAILURE" in e[2]]
    assert status == 2, reasons  # SUCCESS
    (note,) = [what for _, who, what in w.log if "ReseatConnector" in who and "slip" in what]
    slip, now = (float(x) for x in re.findall(r"([\d.]+) mm", note))
    assert slip > 2.5 and now < 1.0, note  # 3 mm off the nominal grasp, then on it
    assert [r[0] for r in w.bench.runs] == ["unplug-arm", "insert-arm"]
    g = w.scene.cfg.geometries()["iec"]
    T_want = asm._body_T(w, "port_iec") @ asm.se3([0, 0, ac.insert_offset(g)], np.eye(3))
    err = np.linalg.norm((asm._body_T(w, "plug_iec") - T_want)[:3, 3])
    assert err < 1e-3, err
    assert (
        w.held is None and np.linalg.norm(w.data.xpos[w.model.body("plug_iec").id][:2] - z0) > 0.1
    )
    assert asm.module_output(w, w.binding, {"conn0": "module_port0"})["conn0_in_module_port0"]
