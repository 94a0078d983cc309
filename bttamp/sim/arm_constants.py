"""Names and nominal dimensions of the UR10e assembly scene (thesis §5.6.1).

All lengths in m, angles in rad. Element names are the contract between the scene builder
(``bttamp.sim.arm``), the mechanisms (``bttamp.sim.arm_mechanisms``) and the skills.
"""

from __future__ import annotations

import numpy as np

ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
ARM_ACTUATORS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
HOME_Q = np.array([-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])  # menagerie "home"

# Flange (UR "tool0"): the wrist F/T sensor (UR10e's is internal to the flange) and the
# quick-change master plate. Its z axis points out of the flange.
FLANGE_BODY = "tool0"
FT_SITE = "ft_site"
FT_FORCE = "ft_force"
FT_TORQUE = "ft_torque"
MASTER_THICKNESS = 0.015
COUPLING_SITE = "tool_coupling"  # master plate face, where a tool's frame sits when locked
TOOL_PLATE = 0.012  # tool-side plate thickness

# Tools. Each tool root is a free body whose frame is its coupling face, z along the tool.
GRIPPER = "gripper"
DRIVER = "driver"
TOOLS = (GRIPPER, DRIVER)
GRIPPER_PREFIX = "g_"  # prefix of the attached menagerie 2F-85 elements
GRIPPER_ACTUATOR = "g_fingers_actuator"
GRIPPER_TCP = "gripper_tcp"  # between the finger pads
DRIVER_TCP = "driver_tcp"  # socket face
SOCKET_BODY = "driver_socket"
SOCKET_SPIN = "driver_socket_spin"
SOCKET_SLIDE = "driver_socket_slide"
SOCKET_MOTOR = "driver_socket_motor"

# Wrist camera: Intel RealSense D435 colour stream, 640x480 nominal intrinsics (px).
CAMERA = "wrist_camera"
D435_RESOLUTION = (640, 480)
D435_FOCAL = (615.0, 615.0)
D435_PRINCIPAL = (320.0, 240.0)

# Threaded studs and nuts (M8 coarse).
THREAD_PITCH = 0.00125  # m per turn
THREAD_FREE = 0.005  # thread length above the seated nut, m
STUD_RADIUS = 0.004
NUT_ACROSS_FLATS = 0.013
NUT_HEIGHT = 0.0065
EAR_THICKNESS = 0.006

MODULE = "module"
INSTALL_SITES = ("install_a", "install_b")
RACK = "tool_rack"
STORAGE = "storage"
NUT_TRAY = "nut_tray"

# Fiducials: OpenCV ArUco 4x4_50 dictionary.
ARUCO_DICT = "DICT_4X4_50"
MARKER_IDS = {"tool_rack": 1, "module": 2, "storage": 3}
MARKER_SIZE = 0.05  # black-square side length, m


def stud_name(location: int, k: int) -> str:
    """Stud ``k`` of install location ``location`` (0 = A, 1 = B)."""
    return f"stud_{'ab'[location]}{k}"


_NUT_NAMES: dict[int, str] = {}


def nut_name(k: int) -> str:
    """Body name of nut ``k``: ``nut<k>``. Cached per int ``k`` (the mechanisms call it per
    nut and step: 716k calls in a 10 s assembly profile; 105 against 176 ns a call here);
    any other ``k`` is formatted as before."""
    if type(k) is int:
        name = _NUT_NAMES.get(k)
        if name is None:
            name = _NUT_NAMES[k] = f"nut{k}"
        return name
    return f"nut{k}"


def thread_eq(nut: int, stud: str) -> str:
    """Weld that holds ``nut`` on the thread follower of ``stud`` while the thread engages."""
    return f"thread_{nut_name(nut)}_{stud}"


def magnet_eq(nut: int) -> str:
    """Weld of the driver's magnetic socket to ``nut``."""
    return f"magnet_{nut_name(nut)}"


def drive_eq(stud: str) -> str:
    """Joint equality turning ``stud``'s threaded nut with the driver socket (socket engaged)."""
    return f"drive_{stud}"


def tool_eq(tool: str) -> str:
    """Quick-change lock (weld of the master plate to ``tool``)."""
    return f"lock_{tool}"
