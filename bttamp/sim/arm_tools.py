"""Flange, wrist F/T sensor and camera, quick-change tools and the tool rack (MjSpec edits).

Thesis §5.6.1: a UR10e with an internal F/T sensor, a Robotiq 2F-85 and a custom nut driver
with a magnetic socket on QC-11 pneumatic tool changers, a RealSense D435 on the wrist. Here:

- ``tool0`` (child of ``wrist_3_link`` at menagerie's ``attachment_site``) carries the F/T site,
  the master plate and the camera. Tool frames sit at their coupling face with z along the tool;
  locked, a tool's frame coincides with the ``tool_coupling`` site (a weld equality per tool,
  switched by ``arm_mechanisms.set_tool_lock``).
- The 2F-85 comes from menagerie through ``load_spec``; its mesh colliders are switched off and
  replaced by boxes (MJX has no fast mesh collisions; DESIGN.md pitfalls).
- The nut driver's socket rides a spring-loaded slide and a hinge driven by a velocity motor.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bttamp.sim import arm_constants as K
from bttamp.sim.assets import load_spec

__all__ = ["add_flange", "add_gripper_tool", "add_driver_tool", "add_tool_rack", "dock_pose"]

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CYL = mujoco.mjtGeom.mjGEOM_CYLINDER
_DOWN = (0.0, 1.0, 0.0, 0.0)  # tool z pointing down (pi about x)
RAIL_TOP = 0.40  # m, height of the rack's rails above the table
SLOTS = {K.GRIPPER: (-0.11, 0.0), K.DRIVER: (0.11, 0.0)}  # slot centres in the rack frame


def add_flange(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Adds ``tool0`` (F/T site + sensors, master plate, wrist camera) to the UR10e."""
    site = spec.site("attachment_site")
    flange = spec.body("wrist_3_link").add_body(name=K.FLANGE_BODY, pos=site.pos, quat=site.quat)
    flange.add_site(name=K.FT_SITE, size=[0.005, 0, 0], group=4)
    t = K.MASTER_THICKNESS
    flange.add_geom(name="master_plate", type=_BOX, size=[0.032, 0.032, 0.5 * t],
                    pos=[0, 0, 0.5 * t], rgba=[0.6, 0.6, 0.62, 1], mass=0.3)  # fmt: skip
    flange.add_site(name=K.COUPLING_SITE, pos=[0, 0, t], size=[0.004, 0, 0], group=4)
    spec.add_sensor(name=K.FT_FORCE, type=mujoco.mjtSensor.mjSENS_FORCE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=K.FT_SITE)  # fmt: skip
    spec.add_sensor(name=K.FT_TORQUE, type=mujoco.mjtSensor.mjSENS_TORQUE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=K.FT_SITE)  # fmt: skip
    _add_camera(flange)
    return flange


def _add_camera(flange: mujoco.MjsBody) -> None:
    """D435 on the flange, 70 mm off-axis, looking along the tool axis (+z of tool0)."""
    body = flange.add_body(name="camera_mount", pos=[0, -0.07, 0.02])
    body.add_geom(type=_BOX, size=[0.045, 0.0125, 0.0125], rgba=[0.1, 0.1, 0.1, 1], mass=0.07,
                  contype=0, conaffinity=0, group=2)  # fmt: skip
    cam = body.add_camera(name=K.CAMERA, pos=[0, 0, 0.013], quat=list(_DOWN))
    w, h = K.D435_RESOLUTION
    pixel = 3e-6  # m, sensor pixel pitch (only the ratio focal/sensor matters)
    cam.resolution = [w, h]
    cam.sensor_size = [w * pixel, h * pixel]
    cam.focal_pixel = list(K.D435_FOCAL)
    cam.principal_pixel = [0.0, 0.0]  # offset from the image centre


def _gripper_spec() -> mujoco.MjSpec:
    g = load_spec("robotiq_2f85", "2f85")
    for geom in g.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH and geom.contype:
            geom.contype, geom.conaffinity = 0, 0  # primitive colliders only (MJX)
    return g


def add_gripper_tool(spec: mujoco.MjSpec, pos, quat=_DOWN) -> mujoco.MjsBody:
    """Adds the 2F-85 on its tool plate as a free body ``gripper`` (frame: coupling face)."""
    tool = spec.worldbody.add_body(name=K.GRIPPER, pos=list(pos), quat=list(quat))
    tool.add_freejoint(name=K.GRIPPER + "_free")
    _tool_plate(tool)
    frame = tool.add_frame(pos=[0, 0, K.TOOL_PLATE])
    frame.attach_body(_gripper_spec().body("base_mount"), K.GRIPPER_PREFIX, "")
    # primitive stand-ins for the meshes: housing, and the two finger links
    tool.add_geom(name="gripper_housing", type=_BOX, size=[0.034, 0.026, 0.035],
                  pos=[0, 0, K.TOOL_PLATE + 0.04], density=0, rgba=[0.2, 0.2, 0.2, 0.0],
                  group=3)  # fmt: skip
    return tool


def add_driver_tool(spec: mujoco.MjSpec, pos, quat=_DOWN) -> mujoco.MjsBody:
    """Adds the nut driver (housing, spring-loaded powered socket) as free body ``driver``."""
    tool = spec.worldbody.add_body(name=K.DRIVER, pos=list(pos), quat=list(quat))
    tool.add_freejoint(name=K.DRIVER + "_free")
    _tool_plate(tool)
    L = 0.10
    tool.add_geom(name="driver_housing", type=_BOX, size=[0.022, 0.022, 0.5 * L],
                  pos=[0, 0, K.TOOL_PLATE + 0.5 * L], mass=0.6, rgba=[0.9, 0.45, 0.1, 1])  # fmt: skip
    sock = tool.add_body(name=K.SOCKET_BODY, pos=[0, 0, K.TOOL_PLATE + L])
    sock.add_joint(name=K.SOCKET_SLIDE, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                   range=[-0.008, 0.002], stiffness=1500.0, damping=30.0, armature=0.01)  # fmt: skip
    sock.add_joint(name=K.SOCKET_SPIN, type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                   damping=0.002, armature=1e-3, limited=mujoco.mjtLimited.mjLIMITED_FALSE)  # fmt: skip
    # armature: motor and gearbox inertia reflected to the socket; ctrl > 0 turns the socket
    # clockwise seen from behind the tool, which fastens a right-hand thread
    sock.add_geom(name="socket", type=_BOX, size=[0.011, 0.011, 0.015], pos=[0, 0, 0.015],
                  mass=0.08, rgba=[0.7, 0.7, 0.75, 1])  # fmt: skip
    sock.add_geom(type=_CYL, size=[0.012, 0.015, 0], pos=[0, 0, 0.015], contype=0,
                  conaffinity=0, group=2, rgba=[0.7, 0.7, 0.75, 1], density=0)  # fmt: skip
    sock.add_site(name=K.DRIVER_TCP, pos=[0, 0, 0.03], size=[0.003, 0, 0], group=4)
    spec.add_actuator(
        name=K.SOCKET_MOTOR,
        target=K.SOCKET_SPIN,
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        gainprm=[0.05] + [0] * 9,
        biasprm=[0, 0, -0.05] + [0] * 7,
        ctrlrange=[-30, 30],
        ctrllimited=1,
        forcerange=[-0.12, 0.12],
        forcelimited=1,
    )  # fmt: skip  velocity servo
    return tool


def _tool_plate(tool: mujoco.MjsBody) -> None:
    h = 0.5 * K.TOOL_PLATE
    tool.add_geom(name=tool.name + "_plate", type=_BOX, size=[0.05, 0.05, h], pos=[0, 0, h],
                  mass=0.15, rgba=[0.55, 0.55, 0.6, 1])  # fmt: skip
    tool.add_site(name=tool.name + "_coupling", size=[0.004, 0, 0], group=4)


def add_tool_rack(spec: mujoco.MjSpec, pos, yaw: float = 0.0) -> mujoco.MjsBody:
    """Adds the static rack: per tool a fork of two rails open towards -y of the rack frame.

    Tools hang in the forks by their plates; ``dock_pose`` gives each tool's resting frame.
    """
    quat = (np.cos(0.5 * yaw), 0.0, 0.0, np.sin(0.5 * yaw))
    rack = spec.worldbody.add_body(name=K.RACK, pos=list(pos), quat=list(quat))
    col = (0.35, 0.37, 0.4, 1)
    top = RAIL_TOP
    for tool, (x, y) in SLOTS.items():
        for s in (-1, 1):
            rack.add_geom(type=_BOX, size=[0.012, 0.06, 0.006], pos=[x + s * 0.052, y, top - 0.006],
                          rgba=list(col))  # fmt: skip
        rack.add_site(name=f"{K.RACK}_{tool}_dock", pos=[x, y, top + K.TOOL_PLATE],
                      quat=list(_DOWN), size=[0.004, 0, 0], group=4)  # fmt: skip
    # back beam, posts and the marker shelf
    rack.add_geom(type=_BOX, size=[0.2, 0.015, 0.02], pos=[0, 0.075, top - 0.02], rgba=list(col))
    for x in (-0.19, 0.19):
        rack.add_geom(type=_BOX, size=[0.015, 0.015, 0.5 * top], pos=[x, 0.075, 0.5 * top],
                      rgba=list(col))  # fmt: skip
    rack.add_geom(type=_BOX, size=[0.04, 0.04, 0.004], pos=[0, 0.075, top + 0.004],
                  rgba=list(col))  # fmt: skip
    return rack


def rack_marker_pose():
    """Marker frame (pos, quat) in the rack frame: on the shelf on top of the back beam."""
    return (0.0, 0.075, RAIL_TOP + 0.0085), (1.0, 0.0, 0.0, 0.0)  # 0.5 mm proud of the shelf


def dock_pose(tool: str):
    """(pos (3,), quat (4,)) of ``tool``'s frame resting in its slot, in the rack frame."""
    x, y = SLOTS[tool]
    return np.array([x, y, RAIL_TOP + K.TOOL_PLATE]), np.array(_DOWN)
