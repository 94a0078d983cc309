"""The UR10e assembly scene (thesis §5.6.1), composed with MjSpec from menagerie robots.

``build_arm_spec(cfg)`` returns an editable spec; ``make_arm_scene(cfg)`` compiles it and looks
up every id the mechanisms, controllers and skills use (``ArmScene``).

Scene contents (world frame: z up, x forward from the arm base, table top at z = 0):

| element | what it is |
| --- | --- |
| UR10e | menagerie arm, position servos (``servoj``/``speedj`` style, ``bttamp.sim.arm_mechanisms``) |
| ``tool0`` | flange with F/T site (``ft_force``/``ft_torque``), QC master plate, D435 camera |
| ``gripper``, ``driver`` | free tools on the rack; quick-change welds ``lock_gripper``/``lock_driver`` |
| ``tool_rack`` | two forks at 0.40 m, ArUco marker id 1 on its shelf |
| ``module`` | free, held by nuts ``nut0``/``nut1`` on studs ``stud_a*`` at ``install_a`` |
| ``stud_b*`` | the second install location ``install_b`` |
| ``storage`` | parking ports with the five plugs ``plug_<category>`` inserted (BNC locked) |
| ports | ``port_<category>`` on the module's top face; ArUco id 2 on the module |

Every collider is a primitive (MJX); the UR10e shoulder-floor pair is excluded.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import mujoco
import numpy as np

from bttamp.sim import arm_connectors as ac
from bttamp.sim import arm_constants as K
from bttamp.sim import arm_markers, arm_task, arm_tools
from bttamp.sim.assets import load_spec

__all__ = ["ArmScene", "ArmSceneConfig", "build_arm_spec", "make_arm_scene"]

RACK_POS = (0.25, 0.68, 0.0)


@dataclasses.dataclass(frozen=True)
class ArmSceneConfig:
    """What the scene contains.

    Attributes:
      variants: per category, the index (0..9) of the connector variant from
        ``arm_connectors.connector_variants``.
      tools: include the rack and the two tools.
      task: include the module, studs, nuts, storage and plugs.
      timestep: s.
      tool_in_hand: None, or a tool name that starts locked on the flange.
      blocks: free boxes ``(name, (hx, hy, hz) half-sizes m, (x, y) world position m, mass
        kg)`` resting on the table (pick-and-place objects).
    """

    variants: tuple[tuple[str, int], ...] = tuple((c, 0) for c in ac.CATEGORIES)
    tools: bool = True
    task: bool = True
    timestep: float = 0.002
    tool_in_hand: str | None = None
    blocks: tuple = ()

    def __post_init__(self):
        for cat, i in self.variants:
            if cat not in ac.CATEGORIES or not 0 <= i < 10:
                raise ValueError(f"ArmSceneConfig.variants: bad entry ({cat!r}, {i})")
        if self.tool_in_hand not in (None, *K.TOOLS):
            raise ValueError(f"ArmSceneConfig.tool_in_hand={self.tool_in_hand!r}; known {K.TOOLS}")
        if self.tool_in_hand and not self.tools:
            raise ValueError("ArmSceneConfig: tool_in_hand needs tools=True")

    def geometries(self) -> dict:
        """category -> ConnectorGeometry."""
        d = dict(self.variants)
        return {c: ac.connector_variants(c)[d.get(c, 0)] for c in ac.CATEGORIES}


def build_arm_spec(cfg: ArmSceneConfig | None = None) -> mujoco.MjSpec:
    """Composes the scene spec (not compiled). See the module docstring for its contents."""
    cfg = ArmSceneConfig() if cfg is None else cfg
    spec = load_spec("universal_robots_ur10e", "scene")
    spec.modelname = "ur10e_assembly"
    spec.option.timestep = cfg.timestep
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # as menagerie's 2F-85
    spec.option.impratio = 10
    spec.option.noslip_iterations = 0
    spec.visual.global_.offwidth, spec.visual.global_.offheight = K.D435_RESOLUTION
    spec.geom("floor").size = [1.5, 1.5, 0.01]
    spec.delete(spec.body("target"))
    spec.delete(spec.key("home"))  # re-added for the full scene by make_arm_scene
    spec.add_exclude(bodyname1="world", bodyname2="shoulder_link")  # DESIGN.md pitfall
    for name in ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
                 "wrist_2_link", "wrist_3_link"):  # fmt: skip
        spec.body(name).gravcomp = 1.0  # the UR controller's model-based gravity compensation
    arm_tools.add_flange(spec)
    if cfg.tools:
        _add_tools(spec, cfg)
    if cfg.task:
        _add_task(spec, cfg)
    for name, half, (x, y), mass in cfg.blocks:
        b = spec.worldbody.add_body(name=name, pos=[x, y, half[2]])
        b.add_freejoint(name=name + "_free")
        b.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), mass=mass,
                   rgba=[0.8, 0.3, 0.2, 1], friction=[1.0, 0.01, 0.001])  # fmt: skip
    return spec


def _add_tools(spec, cfg):
    rack = arm_tools.add_tool_rack(spec, RACK_POS)
    pos, quat = arm_tools.rack_marker_pose()
    arm_markers.add_marker(spec, rack, "marker_rack", K.ARUCO_DICT, K.MARKER_IDS["tool_rack"],
                           K.MARKER_SIZE, pos, quat)  # fmt: skip
    adders = {K.GRIPPER: arm_tools.add_gripper_tool, K.DRIVER: arm_tools.add_driver_tool}
    for tool, add in adders.items():
        p, q = arm_tools.dock_pose(tool)
        add(spec, np.asarray(RACK_POS) + p, q)
        eq = spec.add_equality(name=K.tool_eq(tool), type=mujoco.mjtEq.mjEQ_WELD,
                               objtype=mujoco.mjtObj.mjOBJ_BODY, name1=K.FLANGE_BODY,
                               name2=tool)  # fmt: skip
        # relpose: tool frame at the coupling face (data: anchor 3, relpos 3, relquat 4, scale)
        eq.data[:11] = [0, 0, 0, 0, 0, K.MASTER_THICKNESS, 1, 0, 0, 0, 1]
        eq.active = cfg.tool_in_hand == tool
        eq.solref = [0.004, 1.0]
        for link in (K.FLANGE_BODY, "wrist_3_link", "wrist_2_link"):
            # menagerie's wrist_3 collision cylinder reaches 17 mm past the flange face
            spec.add_exclude(bodyname1=link, bodyname2=tool)


def _add_task(spec, cfg):
    variants = cfg.geometries()
    studs = arm_task.add_studs(spec, 0, True) + arm_task.add_studs(spec, 1, False)
    arm_task.add_module(spec, 0, variants)
    for k in range(2):
        x0, y0 = arm_task.LOCATIONS[0]
        dx, dy = arm_task.STUD_OFFSETS[k]
        arm_task.add_nut(spec, k, arm_task.nut_seat_pose((x0 + dx, y0 + dy, 0)), enabled=False)
    for k in range(2):
        for stud in studs:
            eq = spec.add_equality(name=K.thread_eq(k, stud), type=mujoco.mjtEq.mjEQ_WELD,
                                   objtype=mujoco.mjtObj.mjOBJ_BODY, name1=stud + "_follower",
                                   name2=K.nut_name(k))  # fmt: skip
            eq.data[:11] = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1]
            eq.active = stud == studs[k]
            eq.solref = [0.005, 1.0]
            spec.add_exclude(bodyname1=stud, bodyname2=K.nut_name(k))
        if cfg.tools:
            eq = spec.add_equality(name=K.magnet_eq(k), type=mujoco.mjtEq.mjEQ_WELD,
                                   objtype=mujoco.mjtObj.mjOBJ_BODY, name1=K.SOCKET_BODY,
                                   name2=K.nut_name(k))  # fmt: skip
            eq.data[:11] = [0, 0, 0, 0, 0, 0.03 + K.NUT_HEIGHT, 0, 1, 0, 0, 1]
            eq.active = False
            spec.add_exclude(bodyname1=K.SOCKET_BODY, bodyname2=K.nut_name(k))
    for stud in studs:
        spec.add_exclude(bodyname1=stud, bodyname2=K.MODULE)  # holes have 1 mm clearance
        spec.add_exclude(bodyname1=stud, bodyname2=stud + "_follower")  # nut on its own thread
        if cfg.tools:
            spec.add_exclude(bodyname1=stud, bodyname2=K.SOCKET_BODY)  # the socket is hollow
            # socket engaged on the threaded nut: the two spins turn together
            eq = spec.add_equality(name=K.drive_eq(stud), type=mujoco.mjtEq.mjEQ_JOINT,
                                   name1=stud + "_spin", name2=K.SOCKET_SPIN)  # fmt: skip
            eq.data[:5] = [0.0, -1.0, 0, 0, 0]
            eq.active = False
    arm_task.add_storage(spec, variants)


class ArmScene(NamedTuple):
    """A compiled scene and the ids its users look up by name.

    Attributes:
      model: compiled ``mujoco.MjModel``.
      spec: the spec it came from.
      cfg: the config.
      arm_qpos: (6,) int qpos addresses of the arm joints.
      arm_dof: (6,) int dof addresses of the arm joints.
      arm_act: (6,) int actuator ids of the arm.
      flange: body id of ``tool0``.
      coupling_site, ft_site: site ids.
      ft_adr: (6,) int sensordata addresses (force 3, torque 3).
      camera: camera id of the wrist camera.
    """

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    cfg: ArmSceneConfig
    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_act: np.ndarray
    flange: int
    coupling_site: int
    ft_site: int
    ft_adr: np.ndarray
    camera: int

    def id(self, objtype: str, name: str) -> int:
        """Id of a named element; raises KeyError naming the element and the scene."""
        i = mujoco.mj_name2id(self.model, getattr(mujoco.mjtObj, f"mjOBJ_{objtype.upper()}"), name)
        if i < 0:
            raise KeyError(f"arm scene has no {objtype} named {name!r} (cfg={self.cfg})")
        return i

    def home_data(self) -> mujoco.MjData:
        """A fresh MjData at the ``home`` keyframe, forward-computed."""
        d = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, d, self.id("key", "home"))
        mujoco.mj_forward(self.model, d)
        return d


def make_arm_scene(cfg: ArmSceneConfig | None = None) -> ArmScene:
    """Builds, compiles and indexes the scene; adds the ``home`` keyframe.

    The home keyframe has the arm at menagerie's home pose; with ``cfg.tool_in_hand`` the tool
    starts at the coupling site (locked).
    """
    cfg = ArmSceneConfig() if cfg is None else cfg
    spec = build_arm_spec(cfg)
    model = spec.compile()
    data = mujoco.MjData(model)
    qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in K.ARM_JOINTS])
    data.qpos[qadr] = K.HOME_Q
    if cfg.task:
        data.qpos[model.jnt_qposadr[model.joint("plug_rj45_latch").id]] = ac.LATCH_REST
    if cfg.tool_in_hand:
        mujoco.mj_kinematics(model, data)
        _place_tool_at_flange(model, data, cfg.tool_in_hand)
    ctrl = np.zeros(model.nu)
    act = np.array([model.actuator(a).id for a in K.ARM_ACTUATORS])
    ctrl[act] = K.HOME_Q
    spec.add_key(name="home", qpos=data.qpos.copy(), ctrl=ctrl)
    model = spec.compile()
    return ArmScene(
        model=model,
        spec=spec,
        cfg=cfg,
        arm_qpos=qadr,
        arm_dof=np.array([model.jnt_dofadr[model.joint(j).id] for j in K.ARM_JOINTS]),
        arm_act=act,
        flange=model.body(K.FLANGE_BODY).id,
        coupling_site=model.site(K.COUPLING_SITE).id,
        ft_site=model.site(K.FT_SITE).id,
        ft_adr=np.r_[
            model.sensor_adr[model.sensor(K.FT_FORCE).id] + np.arange(3),
            model.sensor_adr[model.sensor(K.FT_TORQUE).id] + np.arange(3),
        ],
        camera=model.camera(K.CAMERA).id,
    )


def _place_tool_at_flange(model, data, tool):
    """Writes ``tool``'s free-joint qpos so its frame sits on the coupling site."""
    site = model.site(K.COUPLING_SITE).id
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    adr = model.jnt_qposadr[model.joint(tool + "_free").id]
    data.qpos[adr : adr + 3] = data.site_xpos[site]
    data.qpos[adr + 3 : adr + 7] = quat
