"""Skills as behavior-tree action leaves on the host interpreter (thesis Table 5.1), C MuJoCo.

Each skill's SUCCESS path is checked against the simulation (measured joints and frames,
contact forces, where the block ends up), its FAILURE paths against the stated reason.
"""

import math
import os

import mujoco
import numpy as np
import pytest

from bttamp import bt
from bttamp.manipulation import (
    SKILLS,
    ArmKinematics,
    ArmWorld,
    FrameStore,
    Stop,
    make_host_tree,
    pose_error,
    se3,
    skill_registry,
    tick_until_done,
)
from bttamp.manipulation.knowledge import SQLiteMetricStore
from bttamp.sim import arm_constants as K
from bttamp.sim import arm_mechanisms as mech
from bttamp.sim.arm import ArmSceneConfig, make_arm_scene

pytestmark = pytest.mark.filterwarnings("ignore:Attach conflict")
DOWN = np.diag([1.0, -1.0, -1.0])  # tool z pointing at the table
BLOCK = ("block", (0.02, 0.02, 0.025), (0.6, 0.1), 0.05)
GL = pytest.mark.skipif(os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"), reason="no GL")


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics()


@pytest.fixture(scope="module")
def scene_gripper():
    return make_arm_scene(ArmSceneConfig(task=False, tool_in_hand=K.GRIPPER, blocks=(BLOCK,)))


@pytest.fixture
def world(scene_gripper, kin):
    w = ArmWorld(scene_gripper, kin)
    w.advance(0.2)  # the keyframe's tool weld and contacts settle
    return w


def run(world, body: str, timeout: float = 10.0):
    """Runs a one-tree XML document around ``body``; returns (status, tree)."""
    xml = f'<root BTCPP_format="4"><BehaviorTree ID="T">{body}</BehaviorTree></root>'
    tree = make_host_tree(xml, world, record=True)
    return tick_until_done(tree, world, timeout), tree


def statuses(tree, index: int):
    return [s.statuses[index] for s in tree.history]


def test_registry_builds_every_skill_from_xml_and_rejects_unknown_ports():
    reg = skill_registry()
    for name in SKILLS:
        assert reg.get(name).category == "Action"
    xml = '<root BTCPP_format="4"><BehaviorTree ID="T"><CartesianMove target="a" speed="1"/>'
    xml += "</BehaviorTree></root>"
    with pytest.raises(ValueError, match="<string>:1: .*unknown port 'speed'"):
        bt.build(bt.parse_xml(xml), reg)
    with pytest.raises(ValueError, match="missing required port"):
        bt.build(bt.parse_xml(xml.replace(' target="a" speed="1"', "")), reg)


def test_joint_move_runs_then_succeeds_and_fails_with_reasons(world):
    q_goal = K.HOME_Q + np.array([0.4, 0.2, -0.3, 0.2, 0.3, 0.5])
    world.frames.set_configuration("reach", q_goal)
    s, tree = run(world, '<JointMove configuration="reach"/>')
    assert s == bt.SUCCESS
    st = statuses(tree, 0)
    assert st[0] == bt.RUNNING and st[-1] == bt.SUCCESS and set(st[:-1]) == {bt.RUNNING}
    np.testing.assert_allclose(world.q, q_goal, atol=world.limits.settle_tol)
    # the trapezoid takes about dq / v + v / a; the elbow's speed limit sets v here
    assert len(st) * world.dt > 0.3 / world.qd_limit[2]
    s, tree = run(world, '<JointMove configuration="nowhere"/>')
    assert s == bt.FAILURE and "no params named 'nowhere'" in tree.blackboard["reason"]
    world.frames.set_configuration("bad", K.HOME_Q + [0, 0, 4.0, 0, 0, 0])  # elbow beyond pi
    s, tree = run(world, '<JointMove configuration="bad"/>')
    assert s == bt.FAILURE and "outside the limits" in tree.blackboard["reason"]


def test_cartesian_move_reaches_a_frame_and_reports_unreachable_and_collision(world):
    world.frames.add_frame("goal", se3([0.5, 0.25, 0.3], DOWN))
    world.frames.add_frame("tilt", se3([0, 0, -0.05], np.eye(3)), parent="goal")
    s, tree = run(world, '<CartesianMove target="goal" offset="tilt"/>')
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    T_goal = world.frames.world("goal") @ world.frames.local("tilt")
    dp, da = pose_error(world.tcp_pose(), T_goal)  # measured joints through FK
    assert dp < 1e-3 and da < math.radians(0.5)
    world.frames.add_frame("far", se3([1.8, 0.0, 0.4], DOWN))
    s, tree = run(world, '<CartesianMove target="far"/>')
    assert s == bt.FAILURE and "unreachable" in tree.blackboard["reason"]
    assert np.max(np.abs(world.qd)) < 1e-2  # nothing moved
    world.frames.add_frame("under", se3([0.5, 0.25, -0.03], DOWN))  # below the table top
    s, tree = run(world, '<CartesianMove target="under" planner="line"/>')
    assert s == bt.FAILURE and "path collides" in tree.blackboard["reason"]
    assert "floor" in tree.blackboard["reason"]
    s, tree = run(world, '<CartesianMove target="under"/>')  # no planner can avoid it either
    assert s == bt.FAILURE and "goal configuration collides" in tree.blackboard["reason"]


def test_joint_move_plans_around_the_block_with_stomp_when_the_line_hits_it(world, kin):
    d, b = world.data, world.model.body("block").id
    p_block = d.xpos[b].copy()
    T_tcp = world.tcp_offset()
    for name, y in (("left", 0.28), ("right", -0.08)):  # either side of the block, TCP low
        r = kin.ik(se3([0.6, y, 0.03], DOWN) @ np.linalg.inv(T_tcp), K.HOME_Q)
        assert r.ok
        world.frames.set_configuration(name, r.q)
    s, tree = run(world, '<JointMove configuration="left"/>')
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    s, tree = run(world, '<JointMove configuration="right" planner="line"/>')
    assert s == bt.FAILURE and "block" in tree.blackboard["reason"]  # the line sweeps it
    s, tree = run(world, '<JointMove configuration="right"/>', 15.0)
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    assert any("STOMP" in what for _, _, what in world.log)
    np.testing.assert_allclose(world.q, world.frames.configuration("right"), atol=5e-3)
    np.testing.assert_allclose(d.xpos[b], p_block, atol=1e-3)  # never touched


def test_halting_a_move_stops_the_arm_without_a_jump(world):
    world.frames.set_configuration("far", K.HOME_Q + np.array([1.2, 0, 0, 0, 0, 0]))
    s, tree = run(world, '<Timeout msec="400"><JointMove configuration="far"/></Timeout>')
    assert s == bt.FAILURE
    assert 1 in tree.history[-1].halted  # the JointMove leaf was halted by the Timeout
    q_halt, qd_halt = world.q_cmd.copy(), world.qd_cmd.copy()
    steps = []
    for _ in range(400):
        world.step()
        steps.append(np.max(np.abs(world.qd_cmd)))
    # the reference decelerates at stop_accel: it stops within v^2 / (2 a) and never jumps
    v = np.max(np.abs(qd_halt))
    assert v > 0.1
    travel = np.max(np.abs(world.q_cmd - q_halt))
    assert travel <= v**2 / (2 * world.limits.stop_accel) + v * world.dt + 1e-9
    assert np.max(np.diff(steps)) <= 1e-9  # speed never increases
    assert np.max(np.abs(world.qd)) < 5e-3  # the arm itself is at rest 0.8 s later


def _floor_force(world):
    m, d = world.model, world.data
    floor, f, total = m.geom("floor").id, np.zeros(6), 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        if floor in (c.geom1, c.geom2) and m.body_rootid[m.geom_bodyid[c.geom1 + c.geom2 - floor]] \
                == m.body(K.GRIPPER).id:  # fmt: skip
            mujoco.mj_contactForce(m, d, i, f)
            total += f[0]
    return total


def test_compliant_move_presses_with_the_commanded_force_and_stops_at_a_limit(world):
    world.frames.add_frame("above", se3([0.5, 0.2, 0.01], DOWN))  # 1 cm over the table
    world.frames.add_frame("press", se3([0.5, 0.2, -0.01], DOWN))  # 1 cm into it
    s, _ = run(world, '<Sequence><CartesianMove target="above"/><ZeroForceTorque/></Sequence>')
    assert s == bt.SUCCESS
    xml = ('<CompliantMove target="press" wrench="0;0;-8;0;0;0" force_axes="0;0;1;0;0;0" '
           'timeout="3"/>')  # fmt: skip
    s, tree = run(world, xml, 10.0)
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    forces = []
    for _ in range(100):  # the servo holds where the controller converged
        world.step()
        forces.append(_floor_force(world))
    assert abs(np.mean(forces) - 8.0) < 0.8  # contact force, independent of the F/T sensor
    s, tree = run(world, xml.replace("-8", "-30").replace('<CompliantMove', '<CompliantMove '
                                                          'force_limit="15"'))  # fmt: skip
    assert s == bt.FAILURE and "force limit" in tree.blackboard["reason"]


def test_replay_move_reanchors_a_recording_at_a_new_reference_and_end(world):
    from bttamp.manipulation import cartesian_path

    # a recorded exit move, relative to a rack frame at the origin of its recording
    rack0 = se3([0.5, 0.3, 0.2], np.eye(3))
    a = se3([0.0, 0.0, 0.2], DOWN)
    b = se3([0.0, -0.1, 0.3], DOWN)
    world.frames.set_trajectory("exit", cartesian_path(a, b, 0.2, 1.0, 0.8, 4.0), frame="rack")
    world.frames.add_frame("rack", rack0)
    world.frames.add_frame("end", se3([0.45, 0.15, 0.45], DOWN))
    s, tree = run(world, '<ReplayMove trajectory="exit" reference="rack" end="end"/>')
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    dp, da = pose_error(world.tcp_pose(), world.frames.world("end"))
    assert dp < 1e-3 and da < math.radians(0.5)
    s, tree = run(world, '<ReplayMove trajectory="nope"/>')
    assert s == bt.FAILURE and "nope" in tree.blackboard["reason"]
    world.frames.add_frame("gone", se3([2.0, 0, 0.3], DOWN))
    s, tree = run(world, '<ReplayMove trajectory="exit" reference="rack" end="gone"/>')
    assert s == bt.FAILURE and "out of reach" in tree.blackboard["reason"]


def test_frames_go_into_the_metric_store_and_removal_reports_reasons(scene_gripper, kin, tmp_path):
    store = SQLiteMetricStore(tmp_path / "kb.sqlite")
    world = ArmWorld(scene_gripper, kin, FrameStore(store))
    xml = ('<Sequence><AddFrame frame="rack" pose="0.2;0.6;0;0.7071068;0;0;0.7071068"/>'
           '<AddFrame frame="slot" parent="rack" pose="0.1;0;0.4;1;0;0;0"/>'
           '<AddFrame frame="here" source="tcp"/></Sequence>')  # fmt: skip
    s, _ = run(world, xml)
    assert s == bt.SUCCESS
    rec = store.query("slot")  # the knowledge base's own record
    assert rec.kind == "frame" and rec.frame == "rack"
    # rack yaw 90 deg: slot's x offset points along world y
    np.testing.assert_allclose(world.frames.world("slot")[:3, 3], [0.2, 0.7, 0.4], atol=1e-6)
    np.testing.assert_allclose(world.frames.world("here"), world.tcp_pose(), atol=1e-6)
    s, tree = run(world, '<RemoveFrame frame="rack"/>')
    assert s == bt.FAILURE and "child frames ['slot']" in tree.blackboard["reason"]
    s, tree = run(world, '<AddFrame frame="x" parent="nowhere"/>')
    assert s == bt.FAILURE and "no frame named 'nowhere'" in tree.blackboard["reason"]
    s, _ = run(world, '<Sequence><RemoveFrame frame="slot"/><RemoveFrame frame="rack"/></Sequence>')
    assert s == bt.SUCCESS and not world.frames.has_frame("rack")


def test_zero_force_torque_tares_at_rest_and_refuses_while_moving(world):
    world.ft_bias = np.zeros(6)
    assert np.linalg.norm(world.wrench()[:3]) > 5.0  # the gripper's weight
    s, _ = run(world, '<ZeroForceTorque duration="0.02"/>')
    assert s == bt.SUCCESS
    assert np.linalg.norm(world.wrench()[:3]) < 0.05
    world.frames.set_configuration("away", K.HOME_Q + [0.5, 0, 0, 0, 0, 0])
    xml = ('<Parallel success_count="2" failure_count="1"><JointMove configuration="away"/>'
           '<ZeroForceTorque duration="0.5"/></Parallel>')  # fmt: skip
    s, tree = run(world, xml)
    assert s == bt.FAILURE and "arm moving" in tree.blackboard["reason"]
    assert isinstance(world.motion, Stop)  # the failed Parallel halted JointMove: arm stops


def test_pick_and_place_moves_the_block_and_fails_on_an_empty_grasp(world):
    d, b = world.data, world.model.body("block").id
    z = d.xpos[b][2]
    world.frames.add_frame("block", se3(d.xpos[b].copy(), DOWN))  # as perception would
    world.frames.add_frame("drop", se3([0.6, -0.1, z + 0.002], DOWN))
    s, tree = run(world, '<PickAndPlace object="block" place="drop"/>', 20.0)
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    np.testing.assert_allclose(d.xpos[b][:2], [0.6, -0.1], atol=3e-3)
    assert abs(d.xpos[b][2] - z) < 2e-3  # resting on the table again
    world.frames.add_frame("empty", se3([0.5, 0.3, z], DOWN))
    s, tree = run(world, '<PickAndPlace object="empty" place="drop"/>', 20.0)
    assert s == bt.FAILURE and "closed on nothing" in tree.blackboard["reason"]


def test_tool_changer_locks_the_driver_from_the_rack_and_refuses_when_not_seated(kin):
    sc = make_arm_scene(ArmSceneConfig(task=False))
    world = ArmWorld(sc, kin)
    s, tree = run(world, '<ToolChanger state="lock"/>')  # at home, tools 0.5 m away
    assert s == bt.FAILURE and "not seated" in tree.blackboard["reason"]
    drv = sc.model.body(K.DRIVER).id
    T_tool = se3(world.data.xpos[drv].copy(), world.data.xmat[drv].reshape(3, 3).copy())
    world.frames.add_frame("driver_dock", T_tool)
    world.frames.add_frame("above", se3([0, 0, -0.1], np.eye(3)))  # tool z points down
    xml = ('<Sequence><CartesianMove target="driver_dock" offset="above" tcp="coupling"/>'
           '<CartesianMove target="driver_dock" tcp="coupling" v_max="0.05"/>'
           '<ToolChanger state="lock"/>'
           '<CartesianMove target="driver_dock" offset="above" tcp="coupling"/></Sequence>')  # fmt: skip
    s, tree = run(world, xml, 15.0)
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    assert mech.tool_in_hand(sc, world.data) == K.DRIVER
    gap = world.data.xpos[drv] - world.data.site_xpos[sc.coupling_site]
    assert np.linalg.norm(gap) < 1e-3 and world.data.xpos[drv][2] > T_tool[2, 3] + 0.09
    s, tree = run(world, '<GripperCommand command="close"/>')  # the driver is in hand
    assert s == bt.FAILURE and "needs the gripper in hand" in tree.blackboard["reason"]
    s, _ = run(world, '<ToolChanger state="open"/>')
    assert s == bt.SUCCESS and mech.tool_in_hand(sc, world.data) is None
    s, tree = run(world, '<ToolChanger state="half"/>')
    assert s == bt.FAILURE and "expected 'lock' or 'open'" in tree.blackboard["reason"]


@GL
@pytest.mark.parametrize("mode,tol", [("pbvs", 1e-3), ("ibvs", 0.5)])
def test_visual_servo_centres_the_camera_over_the_rack_marker(world, mode, tol):
    site = world.model.site("marker_rack").id
    p = world.data.site_xpos[site].copy()
    world.frames.add_frame("look", se3(p + [0.03, -0.09, 0.25], DOWN))
    xml = (f'<Sequence><CartesianMove target="look" tcp="coupling"/><VisualServo '
           f'target="tool_rack" mode="{mode}" tol="{tol}" gain="2.5"/></Sequence>')  # fmt: skip
    s, tree = run(world, xml, 12.0)
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    T_m = se3(p, world.data.site_xmat[site].reshape(3, 3))
    T_cm = np.linalg.inv(world.camera.pose(world.data)) @ T_m  # ground truth from the sim
    T_star = se3([0, 0, 0.2], DOWN)
    dp, da = pose_error(T_cm, T_star)
    assert dp < 2e-3 and da < math.radians(1.0), (dp, math.degrees(da))


@GL
def test_visual_servo_fails_when_the_marker_is_not_in_view_and_add_frame_from_marker(world):
    s, tree = run(world, '<VisualServo marker_id="7"/>')
    assert s == bt.FAILURE and "marker 7 not in view" in tree.blackboard["reason"]
    site = world.model.site("marker_rack").id
    p = world.data.site_xpos[site].copy()
    world.frames.add_frame("look", se3(p + [0.0, -0.07, 0.22], DOWN))
    s, tree = run(world, '<Sequence><CartesianMove target="look" tcp="coupling"/>'
                  '<AddFrame frame="rack_marker" source="marker" marker="tool_rack"/></Sequence>')  # fmt: skip
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    T_m = se3(p, world.data.site_xmat[site].reshape(3, 3))
    dp, da = pose_error(world.frames.world("rack_marker"), T_m)
    assert dp < 2e-3 and da < math.radians(2.0)


def test_the_planning_executors_init_tree_runs_on_these_skills(world):
    """The action trees of ``planning/trees`` use string-only skill models: the skills read
    their own defaults for the ports those models lack, and the world from key "kb"."""
    from bttamp.manipulation.planning import _executor as ex
    from bttamp.manipulation.planning._skills import skill_registry as planning_registry

    world.frames.set_configuration("home", K.HOME_Q)
    tree = bt.build(bt.read_xml(ex.TREES_PATH), planning_registry(), main="init_robot")
    host = bt.HostTree(tree, SKILLS, blackboard={"arg0": "ur10e", "kb": world})
    world.frames.set_configuration("start", K.HOME_Q + [0.3, 0, 0, 0, 0, 0])
    world.q_cmd = world.frames.configuration("start")  # the arm is away from home
    for _ in range(300):
        world.step()
    assert tick_until_done(host, world, 10.0) == bt.SUCCESS
    np.testing.assert_allclose(world.q, K.HOME_Q, atol=world.limits.settle_tol)
    assert np.linalg.norm(world.wrench()[:3]) < 0.05  # ZeroForceTorque ran


@GL
def test_detect_object_with_fiducial_perception_measures_the_module_and_its_ports(kin):
    """``perception: fiducial``: DetectObject finds the module from its ArUco marker in one
    wrist-camera image taken from a view pose over the marker's prior (the scene layout), and
    a port estimate is that module pose times the port's pose in the module's CAD. Checked
    against the simulation's true poses: module and port within 1 mm; the recorded port error
    is the estimate's offset from the true port by its definition; an injected fault estimate
    (30 mm) takes precedence over the measurement."""
    from bttamp.manipulation import _assembly as asm

    w = ArmWorld(make_arm_scene(ArmSceneConfig(tool_in_hand=K.GRIPPER)), kin)
    w.advance(0.1)
    w.binding = asm.AssemblyBinding.default(["dsub", "iec"])
    w.bench = asm.BenchBridge(w.scene.cfg.geometries(), 1e-3, np.random.default_rng(0))
    w.perception = "fiducial"
    w.bench.faults["module_port1"] = 0.03
    s, tree = run(w, '<Sequence><DetectObject object="module_a"/>'
                  '<DetectObject object="module_port0"/><DetectObject object="module_port1"/>'
                  "</Sequence>", 30.0)  # fmt: skip
    assert s == bt.SUCCESS, tree.blackboard["reason"]
    T_mod = w.frames.world("module_a")
    dp, da = pose_error(T_mod, asm._body_T(w, K.MODULE))
    assert dp < 1e-3 and da < math.radians(0.5), (dp, math.degrees(da))
    T_true = asm._body_T(w, "port_dsub")
    T_est = T_mod @ asm._in_module(w.model, "body", "port_dsub")
    err = w.bench.errors["module_port0"]
    assert np.linalg.norm(err[:3]) < 1e-3, err
    np.testing.assert_allclose(T_est[:3, :3] @ err[:3], T_true[:3, 3] - T_est[:3, 3], atol=1e-9)
    assert np.linalg.norm(w.bench.errors["module_port1"][:3]) == pytest.approx(0.03)
