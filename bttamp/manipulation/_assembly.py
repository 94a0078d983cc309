"""The §5.6.1 assembly task on the physical world: knowledge-base names bound to the scene, the
task-level leaves of the action trees (``assembly_trees.xml``), and the module's output check.

The executor passes knowledge-base instance names (``module_a``, ``new_site``, ``conn0``...) as
``arg0..argN``; ``AssemblyBinding`` maps them onto the scene (``module``, install location 1,
``plug_dsub``...). The world carries the binding as ``world.binding`` and the connector bridge
as ``world.bench``.

| leaf | what it does on the world | fails when |
| --- | --- | --- |
| ``AttachTool`` | coupling over the tool's dock (rack frame of the frame store), down, lock, up | path collides, tool not seated (a moved rack) |
| ``DetachTool`` | tool over its dock, down to 2 mm above the rails, unlock, up | path collides |
| ``LocateRack`` | re-measures the rack frame from its fiducial (the marker site's pose) | - |
| ``DriveNuts`` | ``NutDriver`` on every stud of a location (unfasten: nuts to the tray; fasten: fetch loose nuts) | as ``NutDriver`` |
| ``DetectObject`` | perception of an object (pose into the frame store) or a port (new port-pose estimate); ``world.perception == "fiducial"``: the module's ArUco marker in one wrist-camera image from a view pose (``locate_module``), ports from it and the module's CAD | unknown name, marker not in view |
| ``PickObject`` | the 2F-85 on the object's grasp site, close, lift | empty grasp, collision |
| ``PlaceObject`` | carry so that the object lands on a location (grasp offset measured), open, up | collision |
| ``ReseatConnector`` | (arm) the held plug slid/tilted in the fingers past ``_arm_insertion.RESEAT_SLIP``/``RESEAT_TILT``: back into its storage port, let go, grasp it again; else nothing | the re-insertion into storage failed |
| ``UnplugConnector`` / ``InsertConnector`` | ``world.plugging == "arm"`` (every lock): grasp, Unlock/Extract, carry, Meet/Search/Embed/Lock/PullTest on the arm (``_arm_insertion``); else the bench (below) | the phases failed; a seized plug (``inject_fault``) |

**On the arm** (``world.plugging = "arm"``, every connector: D-Sub, IEC, HDMI, BNC's twist
lock, RJ45's tab): the 2F-85 grasps the plug by its handle in the storage port, the insertion
phases unlock and pull it out and insert and lock it in the module port with the arm's
compliance controller, the fingers carry it in between, and the contact and the locks are the
arm scene's physics (``_arm_insertion``).

**Connector bridge** (``"bench"``). The insertion skills (``skills/insertion_*``) run on their bench (a plug
on a stiff 6-axis servo over one port), not on the arm. Here the arm moves to the storage plug
or the module port in the world and the contact phase runs on a bench of the same connector
variant with the port offset by the current port-pose estimate error; the leaf then takes the
bench's simulated time in the world. On a bench success the world's plug is set into the port
at its seated pose (``arm_connectors.insert_offset``; bayonets twisted) and stays there under
the world's physics. The plug is not carried by the world's gripper in between.

Object poses come from the simulation state (the stand-in for the keypoint and fiducial
perception of §5.4) and the port-pose estimate has a sampled error (``BenchBridge``), unless
``world.perception == "fiducial"``: then DetectObject measures the module from its ArUco
marker (OpenCV on a rendered wrist-camera image, needs ``MUJOCO_GL=egl``) and each port
estimate is that module pose times the port's pose in the module's CAD, its error the
measured one (CPU here: module 0.2 mm, ports 0.1 mm sideways and 0.2-0.3 mm in depth, 1-1.4
mrad). An injected ``failed_insertion`` estimate still takes precedence. The plug pose in the
fingers is re-measured from the sim state before each insertion (in-hand keypoints).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from bttamp import bt
from bttamp.manipulation import _arm_insertion as ai
from bttamp.manipulation._frames import T_to_pose7
from bttamp.manipulation._kinematics import se3
from bttamp.manipulation._skill_base import Skill, SkillError, register
from bttamp.manipulation._skills import gripper, line_motion
from bttamp.manipulation._skills_nut import Z_SAFE, NutDriver
from bttamp.sim import arm_connectors as ac
from bttamp.sim import arm_constants as K
from bttamp.sim import arm_mechanisms as mech
from bttamp.sim import arm_tools

__all__ = [
    "AssemblyBinding",
    "BenchBridge",
    "inject_fault",
    "module_output",
    "move_rack",
    "plug_seated",
]

_S, _F, _I = bt.Str, bt.Float, bt.Input
_UP = 0.1  # m, tool approach height above its dock


@dataclasses.dataclass(frozen=True)
class AssemblyBinding:
    """Knowledge-base names -> scene names (``knowledge.assembly_scene_xml``'s instances).

    Attributes:
      tools: KB tool -> scene tool; rack: KB rack; module: KB module; locations: KB location
      -> install location index (0 = A, 1 = B); connectors: KB connector -> category; ports: KB
      port -> scene port body (``park_<cat>`` in storage, ``port_<cat>`` on the module).
    """

    tools: dict
    rack: str
    module: str
    locations: dict
    connectors: dict
    ports: dict

    @classmethod
    def default(cls, categories) -> AssemblyBinding:
        """The binding of ``assembly_scene_xml(len(categories), 2)`` with connector i of
        category ``categories[i]``."""
        return cls(
            tools={"gripper_2f85": K.GRIPPER, "nut_driver": K.DRIVER},
            rack="rack",
            module="module_a",
            locations={"old_site": 0, "new_site": 1},
            connectors={f"conn{i}": c for i, c in enumerate(categories)},
            ports={
                **{f"storage_port{i}": f"park_{c}" for i, c in enumerate(categories)},
                **{f"module_port{i}": f"port_{c}" for i, c in enumerate(categories)},
            },
        )

    def lookup(self, table: str, name: str):
        d = getattr(self, table)
        if name not in d:
            raise SkillError(f"{name!r} is not a bound {table[:-1]} (known: {sorted(d)})")
        return d[name]


def _binding(skill) -> AssemblyBinding:
    b = getattr(skill.world, "binding", None)
    if b is None:
        raise SkillError("the world has no AssemblyBinding (world.binding)")
    return b


def _body_T(world, body: str) -> np.ndarray:
    b = world.model.body(body).id
    return se3(world.data.xpos[b].copy(), world.data.xmat[b].reshape(3, 3).copy())


def _site_T(world, site: str) -> np.ndarray:
    s = world.model.site(site).id
    return se3(world.data.site_xpos[s].copy(), world.data.site_xmat[s].reshape(3, 3).copy())


def dock_T(world, tool: str, rack: str) -> np.ndarray:
    """(4, 4) believed world pose of ``tool``'s resting frame: rack frame (frame store) x the
    slot's dock pose (``arm_tools.dock_pose``)."""
    p, q = arm_tools.dock_pose(tool)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, float))
    return world.frames.world(rack) @ se3(p, R.reshape(3, 3))


def move_rack(world, shift) -> None:
    """Moves the tool rack and the tools resting in it by ``shift`` (3,) m (a fault: someone
    moved the rack after it was surveyed; the frame store still has the old pose)."""
    m, d = world.model, world.data
    m.body_pos[m.body(K.RACK).id] += np.asarray(shift, float)
    for tool in K.TOOLS:
        if world.tool() != tool:
            adr = m.jnt_qposadr[m.joint(tool + "_free").id]
            d.qpos[adr : adr + 3] += shift
    mujoco.mj_forward(m, d)


def inject_fault(world, kind: str, target: str, count: int) -> None:
    """Makes the next ``count`` attempts of ``kind`` on ``target`` fail in the world (faults that
    outlast an action tree's retries, so that the executor must halt and replan):

    - ``"lock"``, a scene tool: the quick changer does not lock when the coupling is seated
      (low air pressure); AttachTool backs off and fails;
    - ``"stuck"``, a KB port: the plug in it is seized; UnplugConnector's extraction stalls
      and fails.
    """
    if kind not in ("lock", "stuck"):
        raise ValueError(f"inject_fault: kind {kind!r}; expected 'lock' or 'stuck'")
    faults = world.__dict__.setdefault("faults", {})
    faults[(kind, target)] = faults.get((kind, target), 0) + int(count)


def take_fault(world, kind: str, target: str) -> bool:
    """True (and one fewer left) when an injected fault fires on this attempt."""
    faults = getattr(world, "faults", {})
    if faults.get((kind, target), 0) > 0:
        faults[(kind, target)] -= 1
        world.note("fault", f"{kind} fault on {target} ({faults[(kind, target)]} left)")
        return True
    return False


class _Task(Skill):
    """Base of the task leaves: moves of the TCP with collision-checked straight lines."""

    def move(self, T, tcp="auto", v=0.2, allow=()):
        """To the TCP pose ``T``; more than 2 cm sideways: up to the transit height first, across
        (turning to ``T``'s orientation), then straight down."""
        w = self.world
        here = w.tcp_pose(tcp, commanded=True)
        via = []
        if np.linalg.norm((T - here)[:2, 3]) > 0.02:
            z = max(Z_SAFE + (0.2 if tcp == "coupling" else 0.0), here[2, 3], T[2, 3])
            a, b = here.copy(), T.copy()
            a[2, 3] = b[2, 3] = z
            via = [a, b]
        for goal in (*via, T):
            if (
                np.linalg.norm(goal[:3, 3] - w.tcp_pose(tcp, commanded=True)[:3, 3]) > 1e-4
                or goal is T
            ):
                yield from self.motion(line_motion(w, goal, tcp, v, 1.0, allow, planner="auto"))


@register
class AttachTool(_Task):
    NAME = "AttachTool"
    DESCRIPTION = "take a tool from its rack slot with the quick changer (Table 5.2 Attach)"
    PORTS = (_I("tool", _S, None, "KB tool name"), _I("rack", _S, None, "KB rack name (frame)"))

    def run(self):
        w, b = self.world, _binding(self)
        tool = b.lookup("tools", self.get("tool"))
        if w.tool() is not None:
            raise SkillError(f"cannot attach {tool}: {w.tool()} is in hand")
        T = dock_T(w, tool, self.get("rack"))
        up = se3([0, 0, -_UP], np.eye(3))  # the tool's z points down
        yield from self.move(T @ up, "coupling")
        yield from self.move(T, "coupling", v=0.05)
        if take_fault(w, "lock", tool):
            yield from self.wait(0.3)
            yield from self.move(T @ up, "coupling", v=0.1)  # back off, the tool stays docked
            raise SkillError(f"tool changer did not lock {tool} (no lock feedback in 0.3 s)")
        r = mech.set_tool_lock(w.scene, w.data, tool, True)
        if not r.ok:
            raise SkillError(r.reason)
        yield from self.wait(0.1)
        yield from self.move(T @ up, "coupling", v=0.1)


@register
class DetachTool(_Task):
    NAME = "DetachTool"
    DESCRIPTION = "put the tool in hand back into its rack slot (Table 5.2 Detach)"
    PORTS = (_I("tool", _S, None, "KB tool name"), _I("rack", _S, None, "KB rack name (frame)"))

    def run(self):
        w, b = self.world, _binding(self)
        tool = b.lookup("tools", self.get("tool"))
        if w.tool() != tool:
            raise SkillError(f"cannot detach {tool}: in hand is {w.tool()}")
        T = dock_T(w, tool, self.get("rack"))
        if tool == K.GRIPPER:  # open fingers span the fork's 80 mm gap: close them on nothing
            w.data.ctrl[w.model.actuator(K.GRIPPER_ACTUATOR).id] = 255.0
            yield from self.wait(0.5)
        yield from self.move(T @ se3([0, 0, -_UP], np.eye(3)), "coupling")
        yield from self.move(T @ se3([0, 0, -0.002], np.eye(3)), "coupling", v=0.05)
        mech.set_tool_lock(w.scene, w.data, tool, False)
        yield from self.wait(0.3)
        yield from self.move(T @ se3([0, 0, -_UP], np.eye(3)), "coupling", v=0.1)


@register
class LocateRack(Skill):
    NAME = "LocateRack"
    DESCRIPTION = "re-measure the rack frame from its fiducial and update the frame store"
    PORTS = (_I("rack", _S, None, "KB rack name (frame)"),)

    def run(self):
        w = self.world
        p, q = arm_tools.rack_marker_pose()
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.asarray(q, float))
        T = _site_T(w, "marker_rack") @ np.linalg.inv(se3(p, R.reshape(3, 3)))
        old = w.frames.world(self.get("rack"))
        w.frames.add_frame(self.get("rack"), T, stamp=w.time)
        w.note(self.node.path, f"rack frame moved by {np.round((T - old)[:3, 3] * 1e3, 1)} mm")
        return
        yield


@register
class DriveNuts(NutDriver):
    NAME = "DriveNuts"
    DESCRIPTION = "NutDriver on every stud of a location (Table 5.2 Fasten/Unfasten)"
    PORTS = (
        _I("location", _S, None, "KB location name"),
        _I("direction", _S, None, "'ccw' (unfasten) or 'cw' (fasten)"),
        *(p for p in NutDriver.PORTS if p.name not in ("stud", "direction", "place")),
    )

    def get(self, port):
        if port == "stud":
            return self._stud
        if port == "place":
            return K.NUT_TRAY
        return super().get(port)

    def run(self):
        w, b = self.world, _binding(self)
        loc = b.lookup("locations", self.get("location"))
        for k in range(2):
            self._stud = K.stud_name(loc, k)
            on = any(mech.nut_on(w.scene, w.data, j) == self._stud for j in range(2))
            if on == (self.get("direction") == "cw"):
                continue  # already fastened / already off (a retry resumes here)
            yield from NutDriver.run(self)


@register
class DetectObject(_Task):
    NAME = "DetectObject"
    DESCRIPTION = "perceive an object (pose into the frame store) or a port (pose estimate)"
    PORTS = (_I("object", _S, None, "KB name of a module, connector or port"),)

    def run(self):
        w, b = self.world, _binding(self)
        name = self.get("object")
        fiducial = getattr(w, "perception", "sim") == "fiducial"
        if name == b.module:
            T = (yield from locate_module(self)) if fiducial else _body_T(w, K.MODULE)
            w.frames.add_frame(name, T, stamp=w.time)
        elif name in b.ports:
            if fiducial and name not in w.bench.faults:  # an injected fault takes precedence
                w.bench.errors[name] = yield from port_estimate_error(self, b.ports[name])
            else:
                w.bench.perceive(name)
        elif name not in b.connectors:
            raise SkillError(f"nothing to detect for {name!r}")
        yield from self.wait(0.05)


def _in_module(model, T_local_of, name: str) -> np.ndarray:
    """(4, 4) pose of a site or body ``name`` in the module body's frame, from the model's
    local poses (the module's CAD), composed up the body tree."""
    if T_local_of == "site":
        i = model.site(name).id
        T, body = _pq_T(model.site_pos[i], model.site_quat[i]), int(model.site_bodyid[i])
    else:
        T, body = np.eye(4), model.body(name).id
    mod = model.body(K.MODULE).id
    while body != mod:
        if body == 0:
            raise SkillError(f"{name!r} is not part of the module")
        T = _pq_T(model.body_pos[body], model.body_quat[body]) @ T
        body = int(model.body_parentid[body])
    return T


def _pq_T(p, q) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, float))
    return se3(np.asarray(p, float), R.reshape(3, 3))


VIEW_STANDOFF = 0.25  # m, wrist camera to the module's marker for the fiducial view


def locate_module(skill, standoff: float = VIEW_STANDOFF):
    """Generator: the module's pose from its ArUco marker (§5.4's fiducial perception): the
    wrist camera is moved ``standoff`` m over the marker's believed pose (the frame store's
    module frame, else the scene's survey pose) facing it, one image is taken, the marker is
    detected (OpenCV, ``_fiducials``) and the module frame follows from the marker's pose in
    the module (the CAD). Returns the (4, 4) world pose through ``StopIteration.value``."""
    from bttamp.manipulation._skills_vision import camera, detect, goal_marker_pose

    w = skill.world
    T_mm = _in_module(w.model, "site", "marker_module")
    name = _binding(skill).module
    # not surveyed yet: the scene's layout stands in for the survey
    T_prior = w.frames.world(name) if w.frames.has_frame(name) else _body_T(w, K.MODULE)
    cam = camera(w)
    T_tcp_cam = np.linalg.inv(w.tcp_pose()) @ cam.pose(w.data)
    T_cam = T_prior @ T_mm @ np.linalg.inv(goal_marker_pose(standoff))
    held = getattr(w, "held", None)  # a plug in the fingers moves with the hand
    yield from skill.move(T_cam @ np.linalg.inv(T_tcp_cam), allow=(held.body,) if held else ())
    yield from skill.wait(0.3)
    cam, det = detect(w, K.MARKER_IDS["module"])
    if det is None:
        raise SkillError(f"module marker {K.MARKER_IDS['module']} not in view")
    return cam.pose(w.data) @ det.T_cam_marker @ np.linalg.inv(T_mm)


def port_estimate_error(skill, port_body: str):
    """Generator: the port-pose estimate from the module's fiducial (``locate_module``) and the
    port's pose in the module (the CAD); returns its error (6,) against the true port (the
    sim state, which only scores it): position m in the port frame, rotation rad."""
    from bttamp.manipulation._trajectory import so3_log

    w = skill.world
    T_mod = yield from locate_module(skill)
    w.frames.add_frame(_binding(skill).module, T_mod, stamp=w.time)
    T_est = T_mod @ _in_module(w.model, "body", port_body)
    E = np.linalg.inv(T_est) @ _body_T(w, port_body)  # true = estimate (+) error
    return np.r_[E[:3, 3], so3_log(E[:3, :3])]


@register
class PickObject(_Task):
    NAME = "PickObject"
    DESCRIPTION = "grasp an object at its grasp site and lift it (Table 5.2 Pick)"
    PORTS = (_I("object", _S, None, "KB object name"), _I("lift", _F, 0.08, "m"))

    def run(self):
        w, b = self.world, _binding(self)
        if self.get("object") != b.module:
            raise SkillError(f"PickObject knows the module only, not {self.get('object')!r}")
        T = _site_T(w, "module_grasp")
        up = se3([0, 0, self.get("lift")], np.eye(3))
        yield from gripper(self, "open")
        yield from self.move(up @ T, allow=(K.MODULE,))
        yield from self.move(T, v=0.05, allow=(K.MODULE,))
        yield from gripper(self, "close")
        # the grasp as closed on the level object: placing reproduces it (the object may hang
        # tilted in the fingers while carried and levels again on its seat)
        w.grasp = np.linalg.inv(w.tcp_pose()) @ _body_T(w, K.MODULE)
        w.payload = (K.MODULE,)  # UR set_payload
        yield from self.move(up @ T, v=0.1, allow=(K.MODULE,))


@register
class PlaceObject(_Task):
    NAME = "PlaceObject"
    DESCRIPTION = "set the held object down on a location and let go (Table 5.2 Place)"
    PORTS = (_I("object", _S, None, "KB object name"), _I("location", _S, None, "KB location"),
             _I("lift", _F, 0.08, "m"))  # fmt: skip

    def run(self):
        w, b = self.world, _binding(self)
        loc = b.lookup("locations", self.get("location"))
        T_grasp = getattr(w, "grasp", None)  # measured when the fingers closed (PickObject)
        if T_grasp is None:
            raise SkillError(f"no grasp recorded for {self.get('object')!r}: pick it first")
        T_goal = _site_T(w, K.INSTALL_SITES[loc]) @ se3([0, 0, 5e-4], np.eye(3))
        T = T_goal @ np.linalg.inv(T_grasp)
        up = se3([0, 0, self.get("lift")], np.eye(3))
        yield from self.move(up @ T, allow=(K.MODULE,))
        yield from self.move(T, v=0.03, allow=(K.MODULE,))
        yield from gripper(self, "open")
        w.grasp, w.payload = None, ()
        yield from self.move(up @ T, v=0.1, allow=(K.MODULE,))


class BenchBridge:
    """Runs the insertion issue's Insert/Unplug trees on a bench of each connector (see the
    module docstring) and records the outcomes.

    Args:
      geometries: category -> ``ConnectorGeometry`` of the scene.
      position_error: m, radius of the uniform port-position estimate error.
      rng: ``np.random.Generator``.
      timeout: s per bench run.
    """

    def __init__(self, geometries, position_error: float, rng, timeout: float = 60.0):
        self.geometries, self.position_error, self.rng = geometries, position_error, rng
        self.timeout = timeout
        self.errors: dict[str, np.ndarray] = {}  # port -> (6,) current estimate error
        self.faults: dict[str, float] = {}  # port -> error m of the next estimate (a fault)
        self.results: dict[str, dict] = {}  # KB port -> outcome of the last insert there
        self.runs: list[tuple[str, str, bool, float]] = []  # (skill, port, ok, sim s)

    def perceive(self, port: str) -> np.ndarray:
        """A new port-pose estimate; returns its error (6,) (position m, rotation rad)."""
        if port in self.faults:
            r, a = self.faults.pop(port), 0.0
        else:
            r = self.position_error * math.sqrt(self.rng.uniform())
            a = self.rng.uniform(0, 2 * math.pi)
        self.errors[port] = np.array([r * math.cos(a), r * math.sin(a), 0, 0, 0, 0])
        return self.errors[port]

    def run(self, kind: str, category: str, port: str):
        """Runs 'insert' or 'unplug' on the bench; returns (ok, simulated s, reason)."""
        from bttamp.manipulation.skills.insertion_contact import (
            connector_entry,
            params_from_entry,
            pull_travel,
        )
        from bttamp.manipulation.skills.insertion_control import InsertionPlant
        from bttamp.manipulation.skills.insertion_phases import InsertionMemory
        from bttamp.manipulation.skills.insertion_tree import (
            insert_tree,
            make_tree,
            run_tree,
            unplug_tree,
        )
        from bttamp.manipulation.skills.insertion_world import make_bench

        g = self.geometries[category]
        err = self.errors.get(port)
        err = self.perceive(port) if err is None else err
        p = params_from_entry(connector_entry(g), None, travel=pull_travel(g))
        plant = InsertionPlant(make_bench(g, err))
        mem = InsertionMemory()
        tree = make_tree(insert_tree("spiral", p.phase.embed_attempts, p.phase.search_attempts),
                         plant, p, mem)  # fmt: skip
        ok = run_tree(tree, plant, self.timeout) == bt.SUCCESS
        t0 = plant.time
        if kind == "unplug" and ok:  # the insert was the set-up: the plug sat in storage
            t0 = plant.time
            tree = make_tree(unplug_tree(), plant, p, mem)
            ok = run_tree(tree, plant, self.timeout) == bt.SUCCESS
            dt = plant.time - t0
        else:
            dt = t0
        reason = "" if ok else next((e for _, _, e in reversed(mem.log) if "FAIL" in e), "failed")
        depth = plant.bench.depth()
        if kind == "insert":
            self.results[port] = {"ok": ok, "depth": depth, "locked": bool(mem.locked) or ok,
                                  "error_mm": float(np.linalg.norm(err[:3]) * 1e3)}  # fmt: skip
        self.runs.append((kind, port, ok, dt))
        self.errors.pop(port, None)  # the estimate is used up: the next attempt re-perceives
        return ok, dt, reason


class _Connector(_Task):
    PORTS = (_I("object", _S, None, "KB connector"), _I("port", _S, None, "KB port"),
             _I("hover", _F, 0.05, "m above the plug/port the gripper waits"))  # fmt: skip
    KIND = ""

    def run(self):
        w, b = self.world, _binding(self)
        cat = b.lookup("connectors", self.get("object"))
        port = self.get("port")
        body = b.lookup("ports", port)
        if w.tool() != K.GRIPPER:
            raise SkillError(f"{self.NAME} needs the gripper in hand (in hand: {w.tool()})")
        g = w.scene.cfg.geometries()[cat]
        if getattr(w, "plugging", "bench") == "arm" and g.lock in ai.ARM_LOCKS:
            yield from self.on_arm(w, g, cat, port, body)
            return
        T = _body_T(w, body)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])
        yield from self.move(se3([0, 0, self.get("hover") + 0.05], np.eye(3)) @ T)
        if self.KIND == "unplug" and take_fault(w, "stuck", port):
            yield from self.wait(2.0)
            raise SkillError(f"unplug of {self.get('object')} at {port}: the plug is seized "
                             "(extraction stalled at the force limit)")  # fmt: skip
        ok, dt, reason = w.bench.run(self.KIND, cat, port)
        yield from self.wait(dt)
        if not ok:
            raise SkillError(f"{self.KIND} of {self.get('object')} at {port} failed on the "
                             f"bench: {reason}")  # fmt: skip
        if self.KIND == "insert":
            seat_plug(w, cat, body)

    def on_arm(self, w, g, cat, port, body):
        """The contact on the arm (``_arm_insertion``): the fingers carry the plug."""
        hover, t0 = self.get("hover"), w.time
        if self.KIND == "unplug":
            if take_fault(w, "stuck", port):
                yield from self.move(
                    se3([0, 0, hover], np.eye(3)) @ ai.grasp_pose(w, f"plug_{cat}")
                )
                yield from self.wait(2.0)
                raise SkillError(f"unplug of {self.get('object')} at {port}: the plug is "
                                 "seized (extraction stalled at the force limit)")  # fmt: skip
            rise = self.get("grasp_rise")
            yield from ai.unplug_on_arm(self, g, f"plug_{cat}", hover, rise=rise)
            w.bench.runs.append(("unplug-arm", port, True, w.time - t0))
            return
        if getattr(w, "held", None) is None and w.bench.results.get(port, {}).get("ok"):
            if plug_seated(w, cat, body):  # a retry after a failure past the release
                w.note(self.node.path, f"{cat} plug already seated in {port}")
                return
        err = w.bench.errors.get(port)
        err = w.bench.perceive(port) if err is None else err
        w.bench.errors.pop(port, None)  # used up: a retry re-perceives
        res = {"ok": False, "locked": False, "error_mm": float(np.linalg.norm(err[:3]) * 1e3),
               "arm": True}  # fmt: skip
        w.bench.results[port] = res
        try:
            mem = yield from ai.insert_on_arm(self, g, body, err, hover)
        except SkillError:
            w.bench.runs.append(("insert-arm", port, False, w.time - t0))
            raise
        # the PullTest passed (locks) or there is none to test (friction fits)
        res.update(ok=True, locked=bool(mem.locked) or g.lock == "none")
        w.bench.runs.append(("insert-arm", port, True, w.time - t0))


@register
class UnplugConnector(_Connector):
    NAME = "UnplugConnector"
    DESCRIPTION = "unplug a connector from a port (insertion bench for the contact phase)"
    KIND = "unplug"
    PORTS = (*_Connector.PORTS,
             _I("grasp_rise", _F, math.nan, "m, arm grasp height above the handle centre; "
                "NaN: the connector's nominal (_arm_insertion.grasp_rise)"))  # fmt: skip


@register
class InsertConnector(_Connector):
    NAME = "InsertConnector"
    DESCRIPTION = "insert the held connector into a port (insertion bench for the contact phase)"
    KIND = "insert"


@register
class ReseatConnector(_Task):
    NAME = "ReseatConnector"
    DESCRIPTION = "re-grasp the held connector if it slid in the fingers (back into its home port)"
    PORTS = (_I("object", _S, None, "KB connector"),
             _I("hover", _F, 0.05, "m above the port the gripper waits"))  # fmt: skip

    def run(self):
        w, b = self.world, _binding(self)
        cat = b.lookup("connectors", self.get("object"))
        plug = getattr(w, "held", None)
        if plug is None or plug.category != cat:  # bench plugging: nothing in the fingers
            return
        g = w.scene.cfg.geometries()[cat]
        slip, tilt, again = yield from ai.reseat_on_arm(self, g, self.get("hover"))
        msg = f"grasp slip {slip * 1e3:.2f} mm, tilt {tilt * 1e3:.1f} mrad"
        if again:
            s2, t2 = ai.grasp_slip(w)
            msg += f": re-grasped, now {s2 * 1e3:.2f} mm, {t2 * 1e3:.1f} mrad"
        w.note(self.node.path, msg)


def seat_plug(world, category: str, port_body: str) -> None:
    """Sets plug ``plug_<category>`` into ``port_body`` at its seated pose (bayonet twisted)."""
    m, d = world.model, world.data
    g = world.scene.cfg.geometries()[category]
    T = _body_T(world, port_body) @ se3([0, 0, ac.insert_offset(g)], np.eye(3))
    if g.lock == "twist":
        c, s = math.cos(ac.TWIST_ANGLE), math.sin(ac.TWIST_ANGLE)
        T = T @ se3([0, 0, 0], np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]))
    adr = m.jnt_qposadr[m.joint(f"plug_{category}_free").id]
    dadr = m.jnt_dofadr[m.joint(f"plug_{category}_free").id]
    d.qpos[adr : adr + 7] = T_to_pose7(T)
    d.qvel[dadr : dadr + 6] = 0.0
    mujoco.mj_forward(m, d)


def plug_seated(world, category: str, port_body: str, tol: float = 1e-3) -> bool:
    """Plug ``plug_<category>``'s frame is within ``tol`` m of its seated pose in ``port_body``
    (``arm_connectors.insert_offset``; the sim state stands in for perception)."""
    g = world.scene.cfg.geometries()[category]
    T_want = _body_T(world, port_body) @ se3([0, 0, ac.insert_offset(g)], np.eye(3))
    return bool(np.linalg.norm((_body_T(world, f"plug_{category}") - T_want)[:3, 3]) < tol)


def module_output(world, binding: AssemblyBinding, plugged: dict) -> dict:
    """The module's output check (§5.6.1 step 4), measured on the simulation.

    The module "reports a valid output" when it is seated at the install site with every nut
    threaded and on its seat, and every port that should carry a connector has its plug in
    place in the world (tip within 1 mm of the port's seated pose) and its bench insertion
    passed the lock's pull test.

    Args:
      plugged: KB connector -> KB port it must be in (the task's goal).
    Returns:
      {"valid": bool, plus one entry per check}.
    """
    m, d = world.model, world.data
    loc = binding.locations["new_site"]
    T_mod, T_site = _body_T(world, K.MODULE), _site_T(world, K.INSTALL_SITES[loc])
    out = {"module_offset_mm": float(np.linalg.norm((T_mod - T_site)[:3, 3]) * 1e3)}
    out["module_seated"] = bool(out["module_offset_mm"] < 2.0 and T_mod[2, 2] > math.cos(0.02))
    for k in range(2):
        stud = K.stud_name(loc, k)
        h = float(d.qpos[m.jnt_qposadr[m.joint(stud + "_ax").id]])
        out[f"{stud}_fastened"] = (
            any(mech.nut_on(world.scene, d, j) == stud for j in range(2)) and h < 3e-4
        )
    for conn, port in plugged.items():
        cat = binding.connectors[conn]
        body = binding.ports[port]
        bench = world.bench.results.get(port, {})
        out[f"{conn}_in_{port}"] = bool(
            plug_seated(world, cat, body) and bench.get("ok") and bench.get("locked")
        )
    out["valid"] = all(v for k, v in out.items() if isinstance(v, bool))
    return out
