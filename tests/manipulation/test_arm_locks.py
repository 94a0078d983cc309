"""The connector locks are physical on the arm (C MuJoCo): a plug held by the 2F-85's fingers,
pulled 10 N by the arm's compliance controller (the insertion issue's PullTest phase through
``_arm_insertion``), stays in its port while locked and comes out once unlocked. Nothing is
scripted: the plug is a free body, the lock is contact (BNC lugs behind the sleeve; RJ45
catch behind the jack's lips)."""

import pytest

from bttamp import bt
from bttamp.manipulation import SKILLS, ArmKinematics, ArmWorld, make_host_tree, tick_until_done
from bttamp.manipulation import _arm_insertion as ai
from bttamp.manipulation import _assembly as asm
from bttamp.manipulation._skills import gripper
from bttamp.sim import arm_constants as K
from bttamp.sim.arm import ArmSceneConfig, make_arm_scene

pytestmark = pytest.mark.filterwarnings("ignore:Attach conflict")


class _PullOnArm(asm._Task):
    """Runs ``world.steps`` on the storage plug of ``category``: each (rise, phase) grasps the
    plug ``rise`` m above its handle centre (None: keep the grasp; else open, go up and grasp
    again; the F/T zeroed on the empty gripper plus the plug's weight, so that the pull test's
    10 N is the force on the plug) and runs the insertion phase; records (phase, status, reason, rise m of the plug's
    tip over the phase) in ``world.pulls``."""

    NAME = "TestPullOnArm"
    PORTS = (bt.Input("category", bt.Str, None, ""),)

    def run(self):
        w = self.world
        g = w.scene.cfg.geometries()[self.get("category")]
        body = f"plug_{g.category}"
        p = ai._params(g)
        for rise, name in w.steps:
            if rise is not None:
                if w.held is not None:
                    w.stop()
                    yield from gripper(self, "open")
                    w.held, w.payload = None, ()
                plant, mem = yield from ai.grasp_on_arm(self, g, body, 0.02, rise=rise,
                                                        tare="empty")  # fmt: skip
            z0 = ai.tip_pose(w, body)[2, 3]
            status, reason = yield from ai.run_phases(w, plant, bt.Leaf(name), p, mem, 10.0)
            w.pulls.append((name, status, reason, ai.tip_pose(w, body)[2, 3] - z0))
        w.stop()


@pytest.fixture(scope="module")
def pull_skill():
    SKILLS[_PullOnArm.NAME] = _PullOnArm
    yield
    del SKILLS[_PullOnArm.NAME]


def _pulls(category, steps):
    w = ArmWorld(make_arm_scene(ArmSceneConfig(tool_in_hand=K.GRIPPER)), ArmKinematics())
    w.advance(0.1)
    w.binding = asm.AssemblyBinding.default([category])
    w.plugging, w.pulls, w.steps, w.held = "arm", [], steps, None
    ai.set_connector_friction(w)
    xml = (f'<root BTCPP_format="4"><BehaviorTree ID="T"><TestPullOnArm category="{category}"/>'
           "</BehaviorTree></root>")  # fmt: skip
    assert tick_until_done(make_host_tree(xml, w), w, 60.0, 0.01) == bt.SUCCESS
    return w.pulls


def test_bnc_on_the_arm_holds_10N_locked_and_pulls_out_unlocked(pull_skill):
    g = make_arm_scene().cfg.geometries()["bnc"]
    steps = [(ai.grasp_rise(g), "PullTest"), (None, "Unlock"), (None, "PullTest")]
    (_, locked, _, rise0), (_, unlock, why, _), (_, free, reason, rise1) = _pulls("bnc", steps)
    travel = ai._params(g).pull_travel
    assert locked == bt.SUCCESS and rise0 < 0.5 * travel, rise0  # the lugs hold the sleeve
    assert unlock == bt.SUCCESS, why  # turned back 90 deg in the fingers
    # the pull test stops at its travel limit (measured through the grasp): the true tip rose
    assert free == bt.FAILURE and "pulled out" in reason, reason
    assert rise1 > 0.8 * travel, rise1


def test_rj45_on_the_arm_holds_10N_latched_and_pulls_out_with_the_lever_squeezed(pull_skill):
    """Grasped above the latch lever (the handle alone) the catch holds the 10 N pull behind
    the jack's lips; grasped at the nominal height the pads squeeze the lever in (the unlock:
    a hand's thumb on the tab) and the same pull draws the plug out."""
    g = make_arm_scene().cfg.geometries()["rj45"]
    steps = [(ai.GRASP_RISE + ai.TAB_REGRASP, "PullTest"), (ai.grasp_rise(g), "PullTest")]
    (_, locked, why, rise0), (_, free, reason, rise1) = _pulls("rj45", steps)
    travel = ai._params(g).pull_travel
    assert locked == bt.SUCCESS and rise0 < 0.5 * travel, (why, rise0)
    assert free == bt.FAILURE and "pulled out" in reason, reason
    assert rise1 > 0.8 * travel, rise1
