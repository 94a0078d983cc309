"""Connector insertion and removal on the arm: the insertion skills' phases driving ``ArmWorld``.

The phase policies of ``skills/insertion_phases`` (Meet, Recover, Search, Embed, Lock, PullTest,
Unlock, Extract) run unchanged, composed by ``skills/insertion_tree`` (``insert_tree``,
``unplug_tree``); instead of the insertion bench's ``InsertionPlant`` they see
``ArmInsertionPlant``, and the command they emit drives ``ArmInsertionMotion``, the parallel
force/position law (thesis eq. 5.6-5.9) closed around the UR10e at the plug tip:

    pi = K_px (x_d - x) + K_pf (lambda_d - lambda_hat) + v_ff                 (5.6, 5.8, 5.9)

with x the plug-tip pose in the *estimated* hole frame (position m, rotation vector rad) from
the arm's forward kinematics and the grasp (the tip's pose in the TCP frame, measured when the
fingers closed: a tight grasp, thesis §5.6.3), lambda_hat the tared, low-pass filtered wrist F/T
wrench moved to the tip and rotated into the hole frame (eq. 5.10 with the plug as the grasped
object), and the twist pi turned into joint rates by damped least squares and integrated into
the servo reference every physics step (``speedj``), exactly as the bench integrates it into its
hand servo. Depth is measured against the estimated mouth, as on the bench. The plug is carried
by the 2F-85's fingers (friction), and every contact - plug in the storage port, plug on the
module's port walls - is the arm scene's physics (``arm_connectors`` primitives, clearance
>= 0.1 mm).

Supported: every lock (``ARM_LOCKS``): "none" (D-Sub, IEC, HDMI), "twist" (BNC), "tab" (RJ45).

- tab: at the nominal grasp the pads squeeze the latch lever, which stands proud of the handle
  (-0.067 rad, against its stop), so unplugging from storage works as a hand does it, and the
  seat works; the catch cannot snap while squeezed, so ``_tab_lock`` opens the fingers after
  the seat (the lever springs out to 0.123 rad), re-grasps ``TAB_REGRASP`` higher, on the
  handle alone, and runs Lock/PullTest: the latch, not the squeeze, holds the 10 N pull.
  Session 4 measured this pull failing (the plug crept out 2.1 mm in 0.5 s): the friction
  grasp leaves the plug up to its 0.2 mm clearance off the jack's axis, and the catch, which
  overlapped the lips by 0.21 mm, met them on its steep outer face, which cams the lever in.
  Session 5: the catch has a flat shoulder (``arm_connectors._tab_lever``) that overlaps the
  lips by 0.7 mm at rest; measured on the arm (CPU here): seat + pull test pass at estimate
  errors (0.5, 0.5), (0, 1), (-0.7, -0.7), (0.9, -0.3) and (0, 0) mm.
- twist: the wrist turns the plug with the fingers (no slip, 0.05 N m) at ``turn_speed`` 0.8
  rad/s (the wrist's rate limit is 1.12 rad/s; the bench's 1.5 rad/s lagged, "turn blocked").
  The plug is grasped ``GRASP_RISE_LOCK["twist"]`` (2 mm below the handle centre): at the
  default 6 mm one pad closed on a line, the plug pivoted about it under the bayonet's 5-10 N
  lateral forces (0.35-0.44 rad of tilt from 17-35 deg into the unlock) and the extraction
  stalled at 19 N ("still locked"); with both pads flat the unlock turns 90 deg with 0.004-0.009
  rad of tilt and the extraction comes out at 3 N (measured, CPU here: unplug from storage,
  insert, Lock and PullTest at estimate errors (1, 0), (0, 1), (-0.7, -0.7), (0.3, -0.9) mm).
"""

from __future__ import annotations

import numpy as np

from bttamp.bt import FAILURE, RUNNING, SUCCESS
from bttamp.manipulation._arm_control import dls
from bttamp.manipulation._compliance import ComplianceGains, compliance_twist
from bttamp.manipulation._kinematics import se3
from bttamp.manipulation._skill_base import SkillError
from bttamp.manipulation._trajectory import so3_log
from bttamp.manipulation._world import Motion
from bttamp.sim import arm_connectors as ac

__all__ = [
    "ARM_LOCKS",
    "ArmInsertionMotion",
    "ArmInsertionPlant",
    "HeldPlug",
    "grasp_on_arm",
    "grasp_rise",
    "grasp_slip",
    "payload_wrench",
    "release_gap",
    "reseat_on_arm",
    "tip_wrench",
]

ARM_LOCKS = ("none", "twist", "tab")
# m: the 2F-85's pads swing 8.6 mm below the pinch point as they close and reach 18 mm below
# it; at the handle's centre they closed on the port walls (0.7 mm wider than the handle)
# instead of the handle. 6 mm higher their lower edge is level with the handle's bottom.
GRASP_RISE = 0.006
# m, grasp height by lock type where it differs from ``GRASP_RISE``. BNC (twist): at 4-6 mm
# one 2F-85 pad closed on the handle along a single line (measured, session 5: two contacts
# of 24 N at one height on the left pad, against 8 contacts of 5-6 N over the whole face on the
# right), a line the plug pivots about; the twist's lateral contact forces then tilted it
# 0.35-0.44 rad in the pads and the extraction stalled ("still locked"). At 0 mm and below both
# pads lie flat on the handle faces (8 contacts each) and the unlock turns with 0.004-0.009 rad
# of tilt; measured unplug from storage: rise 0.004 ok but 0.084 rad tilt, 0.002 failed,
# 0.000/-0.002/-0.006 ok. -2 mm sits in the middle of the clean range (the pads reach 2 mm
# below the handle, beside the sleeve, which is narrower).
GRASP_RISE_LOCK = {"twist": -0.002}
# The fingers hold the plug by friction: a contact torque pivots it in the pads, so rotating
# the TCP to null the torque (the phases' compliant rotations, made for the bench's rigid
# grasp) winds the wrist up without relieving it (measured: 0.5 rad in a search). On the arm
# the rotations are position-held at the phases' stiff gain; x, y, z follow the phases.
HOLD_ROTATION = True
# PhaseParams overrides on the arm. The bottom-out probe (4 N along +-x, +-y at the bottom;
# "beside the port" if the tip moves more than probe_travel) measures the tip through the TCP
# and the grasp, so it sees the pads' compliance: with a D-Sub seated (its true tip moved
# 0.4 mm, the port's play) the TCP-derived tip moved 1.2-1.3 mm for some estimate errors
# (-0.8, 0) and (-0.1, 0.79) mm, over the 1.2 mm of session 3: a false miss, whose recorded
# "miss" at the true port sent the next searches away from it, and whose jams slid the plug
# 5 mm up the pads (then every attempt failed: the session-3 task failures). The pads'
# deflection is static (it does not grow with time) while a free tip moves k_f f t = 0.002 x
# 4 x 0.5 = 4 mm in 0.5 s, so the probe lasts 0.5 s per direction and the limit is 2 mm
# (measured, unplug + insert on a fresh world each: 19 of 19 at random directions, D-Sub 10
# at 1 mm and 3 at 2.5 mm, IEC 6 at 1 mm, seated 0.29-0.33 mm from the seated pose; and the
# two failing errors above, fresh and after the 30 mm failed first attempt).
# turn_speed: the wrist joints' rate limit is 1.12 rad/s (``ArmWorld.qd_limit``), so the
# bench's 1.5 rad/s twist lagged 0.3 rad ("turn blocked"); 0.8 rad/s on the arm.
ARM_PHASE = {"probe_travel": 2.0e-3, "probe_time": 0.5, "turn_speed": 0.8}
TAU_FILTER = 0.05  # s, F/T low-pass on the arm (the bench: 5 ms)
_Z6 = np.zeros(6)
_DOWN = np.diag([1.0, -1.0, -1.0])  # TCP z down the plug's -z, fingers closing along plug y


# Re-grasp thresholds: a plug pressed on a jam slides up the pads (measured: 0.15 mm per
# 15-20 N press, 5 mm over a failed attempt's jams); with the pads 4 mm above the mouth of a
# seated D-Sub at the nominal grasp, a plug slid 4 mm or more cannot be seated (the pads meet
# the port top: every later attempt "missed the port"). Past RESEAT_SLIP m of tip offset or
# RESEAT_TILT rad of tilt from the nominal grasp (measured: 0.43 mm after a clean grasp, the
# pads settle the plug), ``reseat_on_arm`` takes it again.
RESEAT_SLIP = 1.5e-3
# m: the RJ45 latch lever reaches 4 mm above the handle's bottom (its top 22 mm above the tip,
# the handle from 18 mm), where the pads at the nominal grasp reach down to; 5 mm higher the
# pads close on the handle alone (``_tab_lock``).
TAB_REGRASP = 0.005
RESEAT_TILT = 0.01
# m, each side between a released handle and the partly opened pads (``release_gap``). Fully
# open (93 mm between the pad centres) the fingers reached the neighbouring module port's
# plug 50 mm away: measured in the task, the BNC's release after its twist lock (fingers
# along the port row) pushed the seated IEC plug's handle 1.5 mm and unseated it.
RELEASE_CLEARANCE = 0.008


class HeldPlug:
    """A plug in the fingers. category; body: plug body name; T_tip: (4, 4) plug-tip frame in
    the TCP frame, measured when the fingers closed (re-measured before each insert attempt);
    T_grasp: (4, 4) the same for the nominal grasp (``GRASP_RISE`` above the handle centre,
    ``unplug_on_arm`` sets it); home: the port body
    it was taken from (where ``reseat_on_arm`` puts it back)."""

    def __init__(self, category: str, body: str, T_tip: np.ndarray, home: str | None = None):
        self.category, self.body, self.T_tip = category, body, np.asarray(T_tip, float)
        self.T_grasp, self.home = self.T_tip.copy(), home

    def slip(self, T_tip: np.ndarray) -> tuple[float, float]:
        """(m, rad): offset of the tip and tilt of its axis between ``T_tip`` (a measurement)
        and the nominal grasp."""
        T_tip = np.asarray(T_tip, float)
        c = float(np.clip(self.T_grasp[:3, 2] @ T_tip[:3, 2], -1.0, 1.0))
        return float(np.linalg.norm(T_tip[:3, 3] - self.T_grasp[:3, 3])), float(np.arccos(c))


def tip_wrench(world, T_hole: np.ndarray, p_tip: np.ndarray, lam=None) -> np.ndarray:
    """(6,) tared wrench the plug applies on the environment, hole axes, torque about the tip.

    ``ArmWorld.wrench`` (or ``lam``, (6,) in its convention) is world-axes with the torque
    about the F/T site s; about the tip p it is tau_p = tau_s + (s - p) x f (eq. 5.10's
    lever), then both parts are rotated into the hole frame."""
    lam = world.wrench() if lam is None else np.asarray(lam, float)
    s = world.data.site_xpos[world.scene.ft_site]
    f, tau = lam[:3], lam[3:] + np.cross(s - p_tip, lam[:3])
    R = T_hole[:3, :3]
    return np.r_[R.T @ f, R.T @ tau]


class ArmInsertionMotion(Motion):
    """Eq. 5.6-5.9 at the plug tip, every physics step (module docstring).

    Args:
      world: ``ArmWorld``; plug: ``HeldPlug``; T_hole: (4, 4) estimated hole frame, world.
      tau_filter: s, F/T low-pass time constant; v_max: (m/s, rad/s) twist limits (the
        bench's); force_limit: N, |lambda| above which the motion fails (the arm's safety);
        bias: (6,) ``ArmWorld.wrench`` that reads zero (default: the reading now, the plug in
        hand; ``grasp_on_arm``'s tare "empty": the empty gripper's reading plus the plug's
        weight, ``payload_wrench``).
    """

    def __init__(self, world, plug: HeldPlug, T_hole, tau_filter=TAU_FILTER, v_max=(0.05, 2.0),
                 force_limit: float = 40.0, bias=None):  # fmt: skip
        from bttamp.manipulation.skills.insertion_phases import hold

        self.plug, self.T_hole = plug, np.asarray(T_hole, float)
        self.T_inv = np.linalg.inv(self.T_hole)
        self.alpha = world.dt / (tau_filter + world.dt)
        self.v_max = np.r_[np.full(3, v_max[0]), np.full(3, v_max[1])]
        self.force_limit = force_limit
        x, p = self.pose(world)
        self.bias = tip_wrench(world, self.T_hole, p, bias)  # Zero F/T with the plug in hand
        self.lam = np.zeros(6)
        self.command = hold(x)
        self.hold_rotation, self.kp_rot = HOLD_ROTATION, float(self.command.kp_x[3])

    def pose(self, world, commanded: bool = False):
        """((6,) tip pose in the hole frame, (3,) world tip position)."""
        T = world.tcp_pose(commanded=commanded) @ self.plug.T_tip
        Tr = self.T_inv @ T
        return np.r_[Tr[:3, 3], so3_log(Tr[:3, :3])], T[:3, 3]

    def step(self, world, dt):
        x, p = self.pose(world)
        raw = tip_wrench(world, self.T_hole, p) - self.bias
        self.lam += self.alpha * (raw - self.lam)
        if np.linalg.norm(raw[:3]) > self.force_limit:
            world.fail_motion(self, f"force limit: {np.linalg.norm(raw[:3]):.1f} N > "
                              f"{self.force_limit:.0f} N at the plug tip")  # fmt: skip
            return
        c = self.command
        kp_x, kp_f, lam_d, v_ff = c.kp_x, c.kp_f, c.lam_d, c.v_ff
        if self.hold_rotation:  # the orientation held stiffly (see ``HOLD_ROTATION``)
            kp_x = np.r_[kp_x[:3], np.maximum(kp_x[3:], self.kp_rot)]
            kp_f, lam_d = np.r_[kp_f[:3], _Z6[3:]], np.r_[lam_d[:3], _Z6[3:]]
        gains = ComplianceGains(kp_x, _Z6, kp_f, _Z6)
        pi = compliance_twist(gains, c.x_d - x, _Z6, lam_d, self.lam, _Z6, _Z6) + v_ff
        pi = np.clip(pi, -self.v_max, self.v_max)  # (5.6): hole axes, about the tip
        R = self.T_hole[:3, :3]
        v, w = R @ pi[:3], R @ pi[3:]
        q = world.q
        p_c = world.kin.fk(q)[:3, 3]
        qd = dls(world.kin.jacobian(q), np.r_[v + np.cross(w, p_c - p), w], 1e-3)
        world.set_reference(world.q_cmd + np.clip(qd, -world.qd_limit, world.qd_limit) * dt, dt)


class ArmInsertionPlant:
    """What the insertion tree's leaves see (``InsertionPlant``'s interface: ``time``,
    ``obs()``, ``command``) over an ``ArmInsertionMotion`` running on the world."""

    def __init__(self, world, motion: ArmInsertionMotion, geometry: ac.ConnectorGeometry):
        from bttamp.manipulation.skills.insertion_world import mouth_height

        self.world, self.motion, self.g = world, motion, geometry
        self.mouth = mouth_height(geometry)

    @property
    def time(self) -> float:
        return self.world.time

    @property
    def command(self):
        return self.motion.command

    @command.setter
    def command(self, c):
        self.motion.command = c

    def obs(self):
        from bttamp.manipulation.skills.insertion_phases import Obs

        x, _ = self.motion.pose(self.world)
        return Obs(self.world.time, x, self.motion.lam.copy(), self.mouth - float(x[2]))


def release_gap(world, body: str, g: ac.ConnectorGeometry) -> float:
    """m between the pads to release (or come down around) plug ``body``: its handle's extent
    across the fingers (plug y; RJ45: with the latch lever, which stands up to 3.7 mm proud)
    plus ``RELEASE_CLEARANCE`` each side."""
    half = float(world.model.geom_size[world.model.geom(body + "_handle").id][1])
    lever = 0.0037 if g.lock == "tab" else 0.0
    return 2.0 * (half + RELEASE_CLEARANCE) + lever


def grasp_rise(g: ac.ConnectorGeometry) -> float:
    """m, the nominal grasp height of connector ``g`` above its handle's centre
    (``GRASP_RISE_LOCK`` by lock type, else ``GRASP_RISE``)."""
    return GRASP_RISE_LOCK.get(g.lock, GRASP_RISE)


def grasp_pose(world, body: str, rise: float = GRASP_RISE) -> np.ndarray:
    """(4, 4) TCP pose grasping plug ``body`` by its handle, ``rise`` m above the handle's
    centre (the ``_grasp`` site)."""
    s = world.model.site(body + "_grasp").id
    T = se3(world.data.site_xpos[s].copy(), world.data.site_xmat[s].reshape(3, 3).copy())
    return T @ se3([0, 0, rise], _DOWN)


def tip_pose(world, body: str) -> np.ndarray:
    s = world.model.site(body + "_tip").id
    return se3(world.data.site_xpos[s].copy(), world.data.site_xmat[s].reshape(3, 3).copy())


def run_phases(world, plant, tree_node, params, memory, timeout: float):
    """Generator: ticks the insertion tree once per executor tick (the skill's yield) until it
    ends, the motion fails or ``timeout`` s pass; returns (status, reason)."""
    from bttamp.manipulation.skills.insertion_tree import make_tree

    tree = make_tree(tree_node, plant, params, memory)
    t_end = world.time + timeout
    while True:
        if plant.motion.status == FAILURE:
            tree.halt()
            return FAILURE, plant.motion.reason
        s = tree.tick(world.time)
        if s == SUCCESS:
            return SUCCESS, ""
        if s != RUNNING:
            reason = next((e for _, _, e in reversed(memory.log) if "FAIL" in e), "failed")
            return FAILURE, reason
        if world.time >= t_end:
            tree.halt()
            return FAILURE, f"timeout after {timeout:.0f} s"
        yield


def check_lock(g: ac.ConnectorGeometry) -> None:
    if g.lock not in ARM_LOCKS:
        raise SkillError(f"{g.category}: lock {g.lock!r} is not supported on the arm "
                         f"({ARM_LOCKS}); use plugging 'bench' for it")  # fmt: skip


def _params(g):
    from bttamp.manipulation.skills.insertion_contact import (
        connector_entry,
        params_from_entry,
        pull_travel,
    )

    return params_from_entry(connector_entry(g), ARM_PHASE, travel=pull_travel(g))


def _home_port(world, body: str) -> str | None:
    """The port body plug ``body`` sits in now (its tip within 5 mm of a port's seated pose),
    or None."""
    p = world.data.xpos[world.model.body(body).id]
    best, name = 5e-3, None
    for b in range(world.model.nbody):
        n = world.model.body(b).name
        if n.startswith(("park_", "port_")):
            d = float(np.linalg.norm(world.data.xpos[b][:2] - p[:2]))
            if d < best:
                best, name = d, n
    return name


def payload_wrench(world, body: str) -> np.ndarray:
    """(6,) ``ArmWorld.wrench`` of plug ``body``'s weight hanging in the fingers (its model mass
    at its centre of mass; UR's set_payload): f = (0, 0, +m g) in that convention (measured:
    a BNC plug, 30.8 g, read +0.299 N of z in free air against the empty gripper), torque
    (c - s) x f about the F/T site s."""
    m, d = world.model, world.data
    b = m.body(body).id
    f = np.array([0.0, 0.0, -float(m.body_subtreemass[b]) * float(m.opt.gravity[2])])
    return np.r_[f, np.cross(d.subtree_com[b] - d.site_xpos[world.scene.ft_site], f)]


def grasp_on_arm(skill, g: ac.ConnectorGeometry, body: str, hover: float,
                 home: str | None = None, rise: float | None = None, tare: str = "grasp"):  # fmt: skip
    """Generator: open, come down over plug ``body`` in its port and close the fingers on its
    handle (``rise`` m above the handle's centre, default and NaN: the nominal grasp
    ``grasp_rise(g)``, where ``HeldPlug.T_grasp`` is); leaves ``world.held`` set (``home``: the
    port it came from, default the one it sits in). Returns (``ArmInsertionPlant`` on the plug
    with the hole frame where the robot holds it, ``InsertionMemory``): the tip (from the
    grasp) shifted back by the seated offset - the fingers locate the plug, no port estimate
    is needed.

    ``tare``: "grasp" zeroes the F/T with the plug grasped in its port, which includes what the
    closing pads press it into the port with (measured on a BNC: -2.3 to +3.8 N of z, by the
    opening the fingers closed from and how long they settled); "empty" zeroes it on the
    empty gripper's reading before the fingers close plus the plug's weight
    (``payload_wrench``), so that a phase's force is the force on the plug (a pull test)."""
    if tare not in ("grasp", "empty"):
        raise SkillError(f"grasp_on_arm: tare {tare!r}; expected 'grasp' or 'empty'")
    from bttamp.manipulation._skills import gripper
    from bttamp.manipulation.skills.insertion_phases import InsertionMemory

    w = skill.world
    check_lock(g)
    if getattr(w, "held", None) is not None:
        raise SkillError(f"cannot unplug {body}: {w.held.body} is in the fingers")
    nominal = grasp_rise(g)
    rise = nominal if rise is None or not np.isfinite(rise) else float(rise)
    T = grasp_pose(w, body, rise)
    T_nominal = np.linalg.inv(grasp_pose(w, body, nominal)) @ tip_pose(w, body)
    up = se3([0, 0, hover], np.eye(3))
    yield from gripper(skill, "open", release_gap(w, body, g))
    yield from skill.move(up @ T, allow=(body,))
    yield from skill.move(T, v=0.05, allow=(body,))
    if tare == "empty":
        yield from skill.wait(0.1)
    empty = w.wrench()
    yield from gripper(skill, "close")
    bias = empty + payload_wrench(w, body) if tare == "empty" else None
    home = home if home is not None else _home_port(w, body)
    plug = HeldPlug(g.category, body, np.linalg.inv(w.tcp_pose()) @ tip_pose(w, body), home)
    plug.T_grasp = T_nominal
    w.held, w.payload = plug, (body,)
    T_tip = w.tcp_pose() @ plug.T_tip
    T_hole = T_tip @ se3([0, 0, -ac.insert_offset(g)], np.eye(3))
    motion = w.run(ArmInsertionMotion(w, plug, T_hole, bias=bias))
    return ArmInsertionPlant(w, motion, g), InsertionMemory()


def unplug_on_arm(skill, g: ac.ConnectorGeometry, body: str, hover: float, timeout=30.0,
                  home: str | None = None, rise: float | None = None):  # fmt: skip
    """Generator (a skill's body): grasp plug ``body`` in its port by the handle
    (``grasp_on_arm``), Unlock and Extract it with the phases on the arm, lift it ``hover``
    m; leaves ``world.held`` set."""
    from bttamp.manipulation.skills.insertion_tree import unplug_tree

    w = skill.world
    plant, mem = yield from grasp_on_arm(skill, g, body, hover, home, rise)
    status, reason = yield from run_phases(w, plant, unplug_tree(), _params(g), mem, timeout)
    w.stop()
    if status != SUCCESS:
        raise SkillError(f"unplug of {body} on the arm failed: {reason}")
    yield from skill.move(se3([0, 0, hover], np.eye(3)) @ w.tcp_pose(commanded=True), v=0.05,
                          allow=(body,))  # fmt: skip


def insert_on_arm(skill, g: ac.ConnectorGeometry, port_body: str, error, hover: float,
                  timeout=60.0):  # fmt: skip
    """Generator: carry the held plug to ``hover`` m over the estimated port (the true port
    frame ``port_body`` displaced by the estimate's ``error`` (6,), as on the bench), 5 mm over
    its mouth, then Meet/Search/Embed/Lock/PullTest on the arm. On success the fingers open and
    the arm backs off; on failure it lifts the plug (still held) clear and raises.

    Returns the insertion memory (depth, locked) through ``StopIteration.value``."""
    from bttamp.manipulation.skills.insertion_phases import InsertionMemory
    from bttamp.manipulation.skills.insertion_tree import insert_tree
    from bttamp.manipulation.skills.insertion_world import mouth_height

    w = skill.world
    check_lock(g)
    plug = getattr(w, "held", None)
    if plug is None or plug.category != g.category:
        raise SkillError(f"insert into {port_body}: no {g.category} plug in the fingers")
    # in-hand perception before each attempt (the sim state stands in for keypoint
    # perception, as for every object pose here): a failed attempt that pressed the plug on
    # the module face can slip it in the pads, and a stale grasp misses every later attempt
    plug.T_tip = np.linalg.inv(w.tcp_pose()) @ tip_pose(w, plug.body)
    b = w.model.body(port_body).id
    T_true = se3(w.data.xpos[b].copy(), w.data.xmat[b].reshape(3, 3).copy())
    err = np.asarray(error, float)
    T_hole = T_true @ se3(-err[:3], np.eye(3))  # true = estimate (+) error
    T_start = T_hole @ se3([0, 0, mouth_height(g) + 0.005], np.eye(3)) @ np.linalg.inv(plug.T_tip)
    up = se3([0, 0, hover], np.eye(3))
    yield from skill.move(up @ T_start, allow=(plug.body,))
    yield from skill.move(T_start, v=0.03, allow=(plug.body,))
    yield from skill.wait(0.2)
    motion = w.run(ArmInsertionMotion(w, plug, T_hole))
    plant = ArmInsertionPlant(w, motion, g)
    mem = InsertionMemory()
    p = _params(g)
    tree = insert_tree("spiral", p.phase.embed_attempts, p.phase.search_attempts)
    if g.lock == "tab":  # Meet/Search/Embed with the lever squeezed; Lock/PullTest below
        tree = _seat_tree(tree)
    status, reason = yield from run_phases(w, plant, tree, p, mem, timeout)
    w.stop()
    if status != SUCCESS:
        yield from skill.move(up @ w.tcp_pose(commanded=True), v=0.05, allow=(plug.body,))
        raise SkillError(f"insert into {port_body} on the arm failed: {reason}")
    from bttamp.manipulation._skills import gripper

    if g.lock == "tab":
        yield from _tab_lock(skill, g, plug, T_hole, p, mem, port_body, timeout)
    yield from gripper(skill, "open", release_gap(w, plug.body, g))
    w.held, w.payload = None, ()
    yield from skill.move(up @ w.tcp_pose(commanded=True), v=0.05, allow=(plug.body,))
    return mem


def _seat_tree(tree):
    """The insert tree up to the seat: its Meet and search/embed retry, without Lock and
    PullTest (``insertion_tree.insert_tree``'s first two children)."""
    from bttamp import bt

    return bt.Sequence(*tree.children[:2], name="Seat")


def _tab_lock(skill, g, plug, T_hole, p, mem, port_body, timeout):
    """Generator: the tab lock on the arm (RJ45). The pads hold the plug across the latch
    lever, which stands proud of the handle: they squeeze it (measured: -0.067 rad, against
    its stop), as a hand holds a plug it inserts or unplugs, so the seated catch cannot snap
    behind the lips. After the seat the fingers open (the lever springs out behind the lips),
    the TCP rises ``TAB_REGRASP`` so that the pads close on the handle above the lever, and
    Lock (tabbed: pass) and PullTest run on that grasp: the latch, not the squeeze, holds
    the pull."""
    from bttamp import bt
    from bttamp.manipulation._skills import gripper

    w = skill.world
    yield from gripper(skill, "open", release_gap(w, plug.body, g))
    yield from skill.wait(0.2)
    T = se3([0, 0, TAB_REGRASP], np.eye(3)) @ w.tcp_pose(commanded=True)
    yield from skill.move(T, v=0.02, allow=(plug.body,))
    yield from skill.wait(0.1)
    empty = w.wrench()  # the pull test's zero: the empty gripper plus the plug's weight
    yield from gripper(skill, "close")
    plug.T_tip = np.linalg.inv(w.tcp_pose()) @ tip_pose(w, plug.body)
    motion = w.run(ArmInsertionMotion(w, plug, T_hole, bias=empty + payload_wrench(w, plug.body)))
    plant = ArmInsertionPlant(w, motion, g)
    test = bt.Sequence(bt.Leaf("Lock"), bt.Leaf("PullTest"), name="TabLock")
    status, reason = yield from run_phases(w, plant, test, p, mem, timeout)
    w.stop()
    if status != SUCCESS:
        yield from skill.move(se3([0, 0, 0.05], np.eye(3)) @ w.tcp_pose(commanded=True),
                              v=0.05, allow=(plug.body,))  # fmt: skip
        raise SkillError(f"insert into {port_body} on the arm failed: {reason}")


def grasp_slip(world) -> tuple[float, float]:
    """(m, rad) of the held plug's slip in the fingers (``HeldPlug.slip``), measured in hand
    now (the sim state stands in for the wrist camera's keypoints, as for every pose here)."""
    plug = world.held
    return plug.slip(np.linalg.inv(world.tcp_pose()) @ tip_pose(world, plug.body))


def reseat_on_arm(skill, g: ac.ConnectorGeometry, hover: float, timeout=60.0):
    """Generator: the re-grasp. When the held plug has slid or tilted in the fingers past
    ``RESEAT_SLIP`` / ``RESEAT_TILT`` (``grasp_slip``), put it back into the port it was taken
    from (its ``home``: a surveyed fixture, so the estimate error is 0) with the insertion
    phases, let go, and take it again by the handle (``unplug_on_arm``: grasp, Unlock/Extract,
    lift). Returns (slip m, tilt rad, re-grasped) through ``StopIteration.value``.

    The plug need not seat fully in its home port: it only has to stand in it while the fingers
    open and close again on the handle at the nominal height."""
    w = skill.world
    plug = w.held
    slip, tilt = grasp_slip(w)
    if slip <= RESEAT_SLIP and tilt <= RESEAT_TILT:
        return slip, tilt, False
    if plug.home is None:
        raise SkillError(f"{plug.body} slid {slip * 1e3:.1f} mm in the fingers and has no "
                         "home port to be re-grasped in")  # fmt: skip
    w.note("reseat", f"{plug.body} slid {slip * 1e3:.1f} mm / tilted {tilt * 1e3:.0f} mrad in "
           f"the fingers: back into {plug.home} and grasped again")  # fmt: skip
    home = plug.home
    try:
        yield from insert_on_arm(skill, g, home, np.zeros(6), hover, timeout)
    except SkillError as e:  # standing in the lead-in is enough if the fingers can let go
        if not _stands_in(w, plug.body, home, g):
            raise SkillError(f"re-grasp of {plug.body}: {e}") from e
        from bttamp.manipulation._skills import gripper

        yield from gripper(skill, "open", release_gap(w, plug.body, g))
        w.held, w.payload = None, ()
        yield from skill.move(se3([0, 0, hover], np.eye(3)) @ w.tcp_pose(commanded=True),
                              v=0.05, allow=(plug.body,))  # fmt: skip
    yield from unplug_on_arm(skill, g, plug.body, hover, home=home)
    return slip, tilt, True


def _stands_in(world, body: str, port: str, g) -> bool:
    """The plug's tip is inside ``port``'s mouth (within the clearance plus 1 mm sideways and
    at least 1 mm deep): it stands there when let go."""
    from bttamp.manipulation.skills.insertion_world import mouth_height

    b = world.model.body(port).id
    T = se3(world.data.xpos[b].copy(), world.data.xmat[b].reshape(3, 3).copy())
    x = np.linalg.inv(T) @ np.r_[tip_pose(world, body)[:3, 3], 1.0]
    return bool(np.linalg.norm(x[:2]) < g.clearance + 1e-3 and x[2] < mouth_height(g) - 1e-3)


def set_connector_friction(world, friction: float = 0.3) -> None:
    """Sliding friction of every plug and port collider in the world's model (the insertion
    bench's plastic/metal 0.3; the arm scene compiles them at MuJoCo's default 1.0, at which a
    plug tilted by a few mrad in a 0.1 mm clearance wedges). MuJoCo takes the larger of two
    geoms' coefficients, so the 2F-85 pads (0.6-0.7) still grip the handle at theirs."""
    m = world.model
    for g in range(m.ngeom):
        body = m.body(m.geom_bodyid[g]).name
        root = m.body(m.body_rootid[g] if False else m.body_rootid[m.geom_bodyid[g]]).name
        if body.startswith(("plug_", "park_", "port_")) or root.startswith("plug_"):
            m.geom_friction[g, 0] = friction
