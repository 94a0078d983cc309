"""The motion and trigger skills of thesis Table 5.1 (see ``_skill_base`` for the life cycle).

| skill | what it does | fails when |
| --- | --- | --- |
| ``JointMove`` | synchronised trapezoid/quintic to a stored configuration | unknown name, limits, collision, blocked |
| ``CartesianMove`` | IK at the goal, straight SE(3) line tracked by differential IK | unreachable, line leaves the workspace, collision, blocked |
| ``CompliantMove`` | the line as reference of the parallel force/position controller (eq. 5.6-5.9), in world axes or a grasped object's (eq. 5.10) | force limit, no convergence |
| ``ReplayMove`` | a stored path, re-anchored at the current TCP and an end frame | unknown path, unreachable, collision |
| ``ToolChanger`` | quick-change lock "lock"/"open" | tool not seated |
| ``AddFrame``/``RemoveFrame`` | frame store edits (pose, current TCP) | unknown parent/frame, children |
| ``ZeroForceTorque`` | averages the F/T reading into the tare | the arm moves |
| ``GripperCommand`` | 2F-85 open/close | close on nothing |
| ``PickAndPlace`` | open, approach, grasp, lift, carry, lower, release, retreat | any step |

Goals are frames of the world's ``FrameStore``: ``target`` is a frame, ``offset`` ("none" or a
frame name) is applied in the target frame with its *local* pose, so one "grasp" offset serves
every target. Poses are TCP poses; ``tcp="auto"`` is the TCP of the tool in hand.
"""

from __future__ import annotations

import math

import numpy as np

from bttamp import bt
from bttamp.manipulation._arm_control import CompliantController
from bttamp.manipulation._compliance import ComplianceGains, pose_error6
from bttamp.manipulation._frames import pose_to_T
from bttamp.manipulation._skill_base import PathCollision, Skill, SkillError, register
from bttamp.manipulation._trajectory import cartesian_path, joint_trajectory, reanchor
from bttamp.manipulation._world import Motion, Track, retime
from bttamp.sim import arm_constants as K
from bttamp.sim import arm_mechanisms as mech

_S, _F, _B = bt.Str, bt.Float, bt.Bool
_I = bt.Input
_ROBOT = _I("robot", _S, "ur10e", "robot instance (one arm here)")
_TARGET = (
    _I("target", _S, None, "goal frame (frame store)"),
    _I("offset", _S, "none", "'none' or a frame whose local pose applies in the target frame"),
    _I("tcp", _S, "auto", "'auto' (tool in hand), 'coupling' or a site of the tool"),
)
_LINE_TOL = 1e-3  # m, differential-IK residual allowed along a straight line
_PLANNER = _I("planner", _S, "auto", "'line', 'stomp', or 'auto' (STOMP when the line collides)")


def goal_pose(world, target: str, offset: str) -> np.ndarray:
    T = world.frames.world(target)
    return T if offset in ("none", "") else T @ world.frames.local(offset)


def line_motion(world, T_goal, tcp: str, v: float, w: float, allow=(), planner="line") -> Track:
    """Plans a straight TCP line from the current pose to ``T_goal``: IK at the goal (reports
    unreachable), the line by differential IK (reports leaving the workspace or the joint
    limits), a collision check (reports the pair); returns the ``Track`` motion.

    ``planner``: "line" (only the line), "stomp" (a collision-free joint path to the IK goal)
    or "auto" (the line, and STOMP when the line collides or leaves the workspace)."""
    T_tcp = world.tcp_offset(tcp)
    ik = world.kin.ik(T_goal @ np.linalg.inv(T_tcp), world.q_cmd)
    if not ik.ok:
        raise SkillError(ik.reason)
    if planner == "stomp":
        return stomp_motion(world, ik.q, allow)
    try:
        return _line(world, T_goal, T_tcp, tcp, v, w, allow)
    except SkillError as e:
        if planner != "auto":
            raise
        world.note("planner", f"straight line rejected ({e}); planning with STOMP")
        return stomp_motion(world, ik.q, allow)


def stomp_motion(world, q_goal, allow=()) -> Track:
    from bttamp.manipulation._motion_plan import plan_joint_path

    hits = world.collisions(np.asarray(q_goal)[None], allow)
    if hits:  # no path can avoid a collision at the goal itself
        _, a, b, pen = hits[0]
        raise SkillError(f"goal configuration collides: {a} with {b} ({pen * 1e3:.1f} mm)")
    times, qs = plan_joint_path(world, q_goal, allow)
    return Track(times, qs, world.time)


def _line(world, T_goal, T_tcp, tcp, v, w, allow):
    # plans start at the servo reference, so the reference never jumps
    path = cartesian_path(world.tcp_pose(tcp, True), T_goal, v, w, 4 * v, 4 * w)
    qs, (dp, da) = world.cartesian_to_joint(path.poses, T_tcp, world.q_cmd)
    if dp > _LINE_TOL or da > math.radians(0.5):
        raise SkillError(f"straight line leaves the workspace (residual {dp * 1e3:.1f} mm)")
    bad = [i for i, q in enumerate(qs) if not world.kin.within_limits(q)]
    if bad:
        raise SkillError(f"straight line passes the joint limits at s={bad[0] / len(qs):.2f}")
    return Track(retime(path.times, qs, world.qd_limit), qs, world.time).checked(world, allow)


@register
class JointMove(Skill):
    NAME = "JointMove"
    DESCRIPTION = "synchronised joint move to a stored configuration (Table 5.1)"
    PORTS = (
        _ROBOT,
        _I("configuration", _S, None, "configuration name (frame store), e.g. 'home'"),
        _I("v_max", _F, 1.0, "rad/s per joint"),
        _I("a_max", _F, 2.0, "rad/s^2 per joint"),
        _I("profile", _S, "trapezoid", "'trapezoid' or 'quintic'"),
        _PLANNER,
    )

    def run(self):
        w = self.world
        q1 = w.frames.configuration(self.get("configuration"))
        if not w.kin.within_limits(q1):
            raise SkillError(f"configuration {self.get('configuration')!r} is outside the limits")
        v = np.minimum(self.get("v_max"), w.qd_limit)
        traj = joint_trajectory(w.q_cmd, q1, v, self.get("a_max"), self.get("profile"))
        times = np.linspace(0.0, traj.duration, max(2, int(traj.duration / 0.004) + 1))
        planner = self.get("planner")
        if planner == "stomp":
            m = stomp_motion(w, q1)
        else:
            try:
                m = Track(times, traj.sample(times)[0], w.time).checked(w)
            except PathCollision as e:
                if planner != "auto":
                    raise
                w.note(self.node.path, f"straight joint path rejected ({e}); planning with STOMP")
                m = stomp_motion(w, q1)
        yield from self.motion(m)


@register
class CartesianMove(Skill):
    NAME = "CartesianMove"
    DESCRIPTION = "IK planning and tracking of a straight line to a pose in SE(3) (Table 5.1)"
    PORTS = (*_TARGET, _I("v_max", _F, 0.25, "m/s"), _I("w_max", _F, 1.0, "rad/s"), _PLANNER)

    def run(self):
        w = self.world
        T = goal_pose(w, self.get("target"), self.get("offset"))
        yield from self.motion(line_motion(w, T, self.get("tcp"), self.get("v_max"),
                                           self.get("w_max"), planner=self.get("planner")))  # fmt: skip


class Compliant(Motion):
    """The parallel force/position controller tracking a moving pose reference (eq. 5.6-5.9).

    ``path`` holds TCP poses; with ``T_obj`` (a grasped object's frame in the TCP frame) the
    controller runs in the object frame about its origin (eq. 5.10) and ``lam_d``, the gains
    and the convergence test are in object axes.

    Succeeds at the end of the path once position axes are within 1 mm and force axes within
    10 % (or 1 N) of their goals, or when the force along ``v_dir`` reaches ``stop_force``
    (the meet condition, eq. 5.11); fails at ``force_limit`` or after ``timeout``.
    """

    def __init__(self, world, path, T_tcp, gains, lam_d, force_limit, stop_force, timeout,
                 T_obj=None):  # fmt: skip
        self.path, self.lam_d, self.t0 = path, np.asarray(lam_d, float), world.time
        self.ctl = CompliantController(world.scene, world.kin, gains, T_tcp, T_obj=T_obj)
        self.T_obj = np.eye(4) if T_obj is None else T_obj
        self.force_axes = gains.kp_x == 0
        self.force_limit, self.stop_force, self.timeout = force_limit, stop_force, timeout
        d = path.poses[-1][:3, 3] - path.poses[0][:3, 3]
        self.v_dir = d / max(np.linalg.norm(d), 1e-9)

    def step(self, world, dt):
        t = world.time - self.t0
        i = min(int(np.searchsorted(self.path.times, t)), len(self.path.times) - 1)
        T_d = self.path.poses[i] @ self.T_obj
        self.ctl.bias, self.ctl.q_cmd = world.ft_bias, world.q_cmd.copy()
        self.ctl.step(world.data, T_d, self.lam_d, dt)
        world.set_reference(self.ctl.q_cmd, dt)
        lam = self.ctl.wrench(world.data)
        f = float(np.linalg.norm(lam[:3]))
        if f > self.force_limit:
            return world.fail_motion(self, f"force limit: {f:.1f} N > {self.force_limit:.1f} N")
        if (
            self.stop_force > 0
            and self.v_dir @ self.ctl.axes(world.data) @ lam[:3] >= self.stop_force
        ):
            return self.finish(bt.SUCCESS)
        if t < self.path.duration:
            return
        R = self.ctl.axes(world.data)
        err = pose_error6(self.path.poses[-1] @ self.T_obj, self.ctl.tcp_pose(world.data))
        err = np.concatenate([R.T @ err[:3], R.T @ err[3:]])  # control axes
        pos_ok = np.all(np.abs(err[:3][~self.force_axes[:3]]) < 1e-3)
        ferr = np.abs(lam - self.lam_d)[self.force_axes]
        f_ok = np.all(ferr < np.maximum(1.0, 0.1 * np.abs(self.lam_d[self.force_axes])))
        if pos_ok and f_ok and t > self.path.duration + 0.2:
            self.finish(bt.SUCCESS)
        elif t > self.path.duration + self.timeout:
            world.fail_motion(self, f"compliant move did not converge in {self.timeout} s "
                              f"(pose error {np.linalg.norm(err[:3]) * 1e3:.1f} mm)")  # fmt: skip


@register
class CompliantMove(Skill):
    NAME = "CompliantMove"
    DESCRIPTION = "move to a pose with the parallel force/position controller (eq. 5.6-5.9)"
    PORTS = (
        *_TARGET,
        _I("wrench", bt.Array(6), np.zeros(6), "desired wrench on the environment, world, N|N m"),
        _I(
            "force_axes",
            bt.Array(6),
            np.zeros(6),
            "1 = force-controlled axis (world x y z rx ry rz)",
        ),
        _I("v_max", _F, 0.05, "m/s of the pose reference"),
        _I("force_limit", _F, 40.0, "N, FAILURE above"),
        _I("stop_force", _F, 0.0, "N along the motion that ends it (meet, eq. 5.11); 0 = off"),
        _I("timeout", _F, 3.0, "s allowed after the reference arrives"),
        _I(
            "frame",
            _S,
            "world",
            "axes of wrench/force_axes: 'world' (about the TCP) or the frame "
            "of a grasped object (about its origin, eq. 5.10), fixed to the TCP at the start",
        ),
    )

    def run(self):
        w = self.world
        T = goal_pose(w, self.get("target"), self.get("offset"))
        T_tcp = w.tcp_offset(self.get("tcp"))
        frame = self.get("frame")
        T_obj = None  # object frame in the TCP frame: a tight grasp (thesis §5.4)
        if frame != "world":
            T_obj = np.linalg.inv(w.tcp_pose(self.get("tcp"))) @ w.frames.world(frame)
        ik = w.kin.ik(T @ np.linalg.inv(T_tcp), w.q)
        if not ik.ok:
            raise SkillError(ik.reason)
        fa = np.asarray(self.get("force_axes"), float) > 0.5
        gains = ComplianceGains(kp_x=np.where(fa, 0.0, 5.0), kd_x=np.zeros(6),
                                kp_f=np.where(fa, 0.002, 0.0), kd_f=np.zeros(6))  # fmt: skip
        path = cartesian_path(
            w.tcp_pose(self.get("tcp"), True), T, self.get("v_max"), 0.5, 0.2, 1.0
        )
        yield from self.motion(Compliant(w, path, T_tcp, gains, self.get("wrench"),
                                         self.get("force_limit"), self.get("stop_force"),
                                         self.get("timeout"), T_obj))  # fmt: skip


@register
class ReplayMove(Skill):
    NAME = "ReplayMove"
    DESCRIPTION = "track a recorded SE(3) trajectory re-anchored at new start/end (§5.5)"
    PORTS = (
        _I("trajectory", _S, None, "recorded path name (frame store)"),
        _I("reference", _S, "world", "frame the recording is replayed relative to"),
        _I("start", _S, "current", "'current' (TCP now) or 'recorded'"),
        _I("end", _S, "recorded", "'recorded' or a frame the path must end at"),
        _I("tcp", _S, "auto", "TCP the recording is of"),
    )

    def run(self):
        w = self.world
        path, _ = w.frames.trajectory(self.get("trajectory"))
        T_ref = w.frames.world(self.get("reference"))
        path = path._replace(poses=np.einsum("ij,njk->nik", T_ref, path.poses))
        start, end = self.get("start"), self.get("end")
        T0 = w.tcp_pose(self.get("tcp"), True) if start == "current" else None
        T1 = None if end == "recorded" else w.frames.world(end)
        path = reanchor(path, T0, T1)
        T_tcp = w.tcp_offset(self.get("tcp"))
        ik = w.kin.ik(path.poses[-1] @ np.linalg.inv(T_tcp), w.q_cmd)
        if not ik.ok:
            raise SkillError(f"replayed path ends out of reach: {ik.reason}")
        qs, (dp, _) = w.cartesian_to_joint(path.poses, T_tcp, w.q_cmd, iters=6)
        if dp > _LINE_TOL:
            raise SkillError(f"replayed path leaves the workspace (residual {dp * 1e3:.1f} mm)")
        yield from self.motion(Track(retime(path.times, qs, w.qd_limit), qs, w.time).checked(w))


@register
class ToolChanger(Skill):
    NAME = "ToolChanger"
    DESCRIPTION = "quick-change solenoid: 'lock' the tool at the coupling or 'open' (Table 5.1)"
    PORTS = (_ROBOT, _I("state", _S, None, "'lock' or 'open'"),
             _I("tool", _S, "auto", "tool name, or 'auto' (nearest / in hand)"))  # fmt: skip

    def run(self):
        w = self.world
        state, tool = self.get("state"), self.get("tool")
        if state not in ("lock", "open"):
            raise SkillError(f"state {state!r}; expected 'lock' or 'open'")
        if state == "open":
            tool = w.tool() if tool == "auto" else tool
            if tool is not None:
                mech.set_tool_lock(w.scene, w.data, tool, False)
            yield from self.wait(0.05)
            return
        if tool == "auto":
            site = w.data.site_xpos[w.scene.coupling_site]
            tool = min(
                K.TOOLS, key=lambda t: np.linalg.norm(w.data.xpos[w.model.body(t).id] - site)
            )
        r = mech.set_tool_lock(w.scene, w.data, tool, True)
        if not r.ok:
            raise SkillError(r.reason)
        yield from self.wait(0.1)
        b = w.model.body(tool).id
        gap = np.linalg.norm(w.data.xpos[b] - w.data.site_xpos[w.scene.coupling_site])
        if gap > 1e-3:
            raise SkillError(f"{tool} locked but not pulled onto the plate ({gap * 1e3:.1f} mm)")


@register
class AddFrame(Skill):
    NAME = "AddFrame"
    DESCRIPTION = "add (or update) a frame in the frame store (Table 5.1)"
    PORTS = (
        _I("frame", _S, None, "frame name"),
        _I("parent", _S, "world", "parent frame"),
        _I("source", _S, "pose", "'pose' (pose port, in parent), 'tcp' (TCP now) or 'marker'"),
        _I("marker", _S, "", "source='marker': object whose fiducial is detected"),
        _I("pose", bt.Array(7), np.r_[0, 0, 0, 1, 0, 0, 0], "x;y;z;qw;qx;qy;qz in parent"),
        _I("tcp", _S, "auto", "TCP for source='tcp'"),
    )

    def run(self):
        w = self.world
        src, parent = self.get("source"), self.get("parent")
        if src == "pose":
            T = pose_to_T(self.get("pose"))
        elif src == "tcp":
            T = np.linalg.inv(w.frames.world(parent)) @ w.tcp_pose(self.get("tcp"))
        elif src == "marker":  # thesis §5.3.1: the rack located by a fiducial, pushed online
            from bttamp.manipulation._skills_vision import detect, marker_id_of

            mid = marker_id_of(self.get("marker"), -1)
            cam, det = detect(w, mid)
            if det is None:
                raise SkillError(f"marker {mid} of {self.get('marker')!r} not in view")
            T_world = cam.pose(w.data) @ det.T_cam_marker
            T = np.linalg.inv(w.frames.world(parent)) @ T_world
        else:
            raise SkillError(f"source {src!r}; expected 'pose', 'tcp' or 'marker'")
        w.frames.add_frame(self.get("frame"), T, parent, stamp=w.time)
        return
        yield


@register
class RemoveFrame(Skill):
    NAME = "RemoveFrame"
    DESCRIPTION = "remove a frame from the frame store (Table 5.1)"
    PORTS = (_I("frame", _S, None, "frame name"),)

    def run(self):
        self.world.frames.remove_frame(self.get("frame"))
        return
        yield


@register
class ZeroForceTorque(Skill):
    NAME = "ZeroForceTorque"
    DESCRIPTION = "tare the wrist F/T sensor with the arm at rest (Table 5.1)"
    PORTS = (_ROBOT, _I("duration", _F, 0.02, "s of readings averaged"),
             _I("max_speed", _F, 0.02, "rad/s joint speed above which the tare is refused"))  # fmt: skip

    def run(self):
        w = self.world
        samples, t_quiet = [], w.time + 1.0  # settle first: at most 1 s for |qdot| < 2 mrad/s
        t_end = None
        while True:
            speed = float(np.max(np.abs(w.qd)))
            if speed > self.get("max_speed"):
                raise SkillError(f"arm moving ({speed:.3f} rad/s): not taring")
            if t_end is None and (speed < 2e-3 or w.time >= t_quiet):
                t_end = w.time + self.get("duration")
            if t_end is not None:
                samples.append(mech.ft_raw(w.scene, w.data))
                if w.time >= t_end - 1e-9:
                    break
            yield
        w.ft_bias = np.mean(samples, axis=0)


@register
class GripperCommand(Skill):
    NAME = "GripperCommand"
    DESCRIPTION = "open or close the 2F-85; 'close' fails when it closes on nothing"
    PORTS = (
        _I("gripper", _S, "gripper", "gripper tool"),
        _I("command", _S, None, "'open'/'close'"),
    )

    def run(self):
        yield from gripper(self, self.get("command"))


_FINGER = "g_right_driver_joint"
_CLOSED = 0.78  # rad: fully closed within a few hundredths of the 0.8 rad limit


# The 2F-85's position servo: (ctrl, m between the pads' centres), measured in the arm scene
# (C MuJoCo, fingers settled 1 s per value); the pads are 8 mm thick.
_PAD_SEPARATION = ((0, 0.0931), (60, 0.0748), (100, 0.0615), (140, 0.0475), (160, 0.0403),
                   (180, 0.0330), (200, 0.0256), (255, 0.0082))  # fmt: skip
_PAD_THICKNESS = 0.008


def gripper_ctrl(gap: float) -> float:
    """The 2F-85 command that opens its pads' inner faces ``gap`` m apart (``_PAD_SEPARATION``;
    clipped to the full opening, 85 mm)."""
    c, sep = np.array(_PAD_SEPARATION).T
    return float(np.interp(gap + _PAD_THICKNESS, sep[::-1], c[::-1]))


def gripper(skill, command, gap: float | None = None):
    """Generator: open or close the 2F-85 and wait until the fingers settle. ``gap``: m between
    the pads for "open" (None: fully open, 85 mm): a partial opening releases an object
    without the opening fingers reaching its neighbours."""
    w = skill.world
    if w.tool() != K.GRIPPER:
        raise SkillError(f"gripper command needs the gripper in hand (in hand: {w.tool()})")
    if command not in ("open", "close"):
        raise SkillError(f"gripper command {command!r}; expected 'open' or 'close'")
    ctrl = 255.0 if command == "close" else (0.0 if gap is None else gripper_ctrl(gap))
    w.data.ctrl[w.model.actuator(K.GRIPPER_ACTUATOR).id] = ctrl
    j = w.model.joint(_FINGER)
    qadr, dadr = w.model.jnt_qposadr[j.id], w.model.jnt_dofadr[j.id]
    t0 = w.time
    while w.time - t0 < 0.15 or abs(w.data.qvel[dadr]) > 0.05:
        if w.time - t0 > 2.0:
            raise SkillError("gripper did not settle in 2 s")
        yield
    if command == "close" and w.data.qpos[qadr] > _CLOSED:
        raise SkillError("gripper closed on nothing")


@register
class PickAndPlace(Skill):
    NAME = "PickAndPlace"
    DESCRIPTION = "grasp at a frame, carry, release at another (Table 5.2 Pick/Place)"
    PORTS = (
        _I("object", _S, None, "grasp frame (TCP pose at the grasp); a body of that name may move"),
        _I("place", _S, None, "TCP pose frame at release"),
        _I("approach", _F, 0.08, "m, approach and retreat height along world z"),
        _I("v_max", _F, 0.25, "m/s"),
    )

    def run(self):
        w = self.world
        obj, v = self.get("object"), self.get("v_max")
        allow = (obj,) if obj in _bodies(w) else ()
        up = np.eye(4)
        up[2, 3] = self.get("approach")
        T_pick, T_place = w.frames.world(obj), w.frames.world(self.get("place"))
        yield from gripper(self, "open")
        for T, grip in (
            (up @ T_pick, None),
            (T_pick, "close"),
            (up @ T_pick, None),
            (up @ T_place, None),
            (T_place, "open"),
            (up @ T_place, None),
        ):
            yield from self.motion(line_motion(w, T, "auto", v, 1.0, allow))
            if grip is not None:
                try:
                    yield from gripper(self, grip)
                except SkillError as e:
                    raise SkillError(f"at {obj!r}: {e}") from None


def _bodies(w):
    return {w.model.body(i).name for i in range(w.model.nbody)}
