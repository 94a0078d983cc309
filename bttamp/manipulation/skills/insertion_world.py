"""The insertion bench: one connector port and a plug held by a stiff 6-axis servo (C MuJoCo).

The UR10e of thesis §5.6.3 is a stiff position-controlled robot (``servoj``/``speedj``) with a
wrist F/T sensor, and the plug sits tight in the grasp ("the grasp was assumed to be tight").
For the Table 5.4 trials only that matters, so the bench replaces the arm by a *hand*: a body
on three slides and three hinges (x, y, z, then roll, pitch, yaw about the plug tip) driven by
position servos of arm-like stiffness, with the plug rigidly fixed to it and a force/torque
sensor between hand and plug. The compliance controller (eq. 5.6-5.9) closes around it exactly
as around the arm: its twist command is integrated into the servo reference (``speedj``).

Frames. The *estimated hole frame* is the world frame: the robot believes the port frame
(``arm_connectors``: mouth centre, z out of the face) is the identity. The true port is placed
at ``port_pose`` (the perception error). The TCP is the plug frame (tip face centre, z back
towards the handle). Poses are (6,) vectors: position m and rotation vector rad (small angles;
the hinges are intrinsic x-y-z Euler angles, equal to the rotation vector to first order).

| element | what it is |
| --- | --- |
| ``hand`` | joints ``hx hy hz hrx hry hrz``, position actuators of the same names |
| ``plug`` | the connector plug (``arm_connectors.add_plug`` without its free joint) |
| ``ft_force``/``ft_torque`` | F/T sensor at the plug tip site (wrench from hand onto plug) |
| ``port`` | the port (``arm_connectors.add_port``), on a panel ``PORT_FOOT`` below its face |
| ``hand_camera`` | with ``BenchConfig.marker``: a wrist camera on the hand (``CAMERA_MOUNT``), looking along -z |
| ``port_marker`` | with ``BenchConfig.marker``: an ArUco marker on the panel beside the port (``marker_pose``) |

The camera and marker serve the PBVS Meet (``insertion_pbvs``): the marker's pose in the port
frame is part of the connector model (known), so its PnP pose in the camera gives the hole.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np

from bttamp.sim import arm_connectors as ac

__all__ = [
    "CAMERA_FOVY",
    "CAMERA_MOUNT",
    "MARKER_DICT",
    "MARKER_ID",
    "MARKER_SIZE",
    "BenchConfig",
    "InsertionBench",
    "make_bench",
    "marker_pose",
    "mouth_height",
    "rotvec_to_quat",
]

JOINTS = ("hx", "hy", "hz", "hrx", "hry", "hrz")
MARKER_SIZE = 0.012  # m, black-square side of the port's ArUco marker
MARKER_ID = 7
MARKER_DICT = "DICT_4X4_50"
MARKER_GAP = 0.004  # m between the port's outer wall and the marker's quiet zone
CAMERA_MOUNT = (0.0, -0.03, 0.09)  # m, hand camera in the TCP (tip) frame at the start pose
CAMERA_FOVY = 42.6  # deg, D435 colour stream (2 atan(240 / 615))


@dataclasses.dataclass(frozen=True)
class BenchConfig:
    """Servo and simulation settings of the bench.

    Attributes:
      timestep: s (2 ms, as the arm scene).
      kp_lin: N/m servo stiffness per linear axis (a UR10e wrist is ~1e4-1e5 N/m).
      kp_rot: N m/rad servo stiffness per rotational axis.
      mass: kg reflected mass per linear axis (armature of the slides).
      inertia: kg m^2 reflected inertia per rotational axis.
      friction: sliding friction coefficient of every geom.
      marker: add the hand camera and the port's marker (PBVS Meet); off: the bench is
        unchanged.
      max_contacts: > 0: the model's numeric ``max_contact_points``: of all the contacts MJX
        computes every step (a fixed number: every candidate geom pair's, e.g. 180 for D-Sub),
        only this many, the deepest, become constraint rows (``mjx.collision``'s ``top_k``);
        C MuJoCo ignores it (its physics is unchanged); set on the MJX benches only
        (``insertion_jax_plant.MjxSolver``). -1: all.
    """

    timestep: float = 0.002
    kp_lin: float = 2.0e4
    kp_rot: float = 40.0
    mass: float = 2.0
    inertia: float = 2.0e-3
    friction: float = 0.3
    marker: bool = False
    max_contacts: int = -1


def rotvec_to_quat(r) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z) of a rotation vector (3,) rad."""
    r = np.asarray(r, float)
    a = float(np.linalg.norm(r))
    if a < 1e-12:
        return np.array([1.0, 0, 0, 0])
    return np.r_[math.cos(0.5 * a), math.sin(0.5 * a) * r / a]


def mouth_height(g: ac.ConnectorGeometry) -> float:
    """z of the mouth in the port frame, m: where the plug tip enters (BNC: the post top)."""
    return g.rows[0][1] if g.category == "bnc" else 0.0


def _start_height(g: ac.ConnectorGeometry) -> float:
    """z of the plug tip at the start, m: 5 mm above the mouth."""
    return mouth_height(g) + 0.005


@functools.cache
def _marker_cells() -> int:
    from bttamp.sim import arm_markers

    return arm_markers.marker_image(MARKER_DICT, MARKER_ID)[1]


def marker_pose(g: ac.ConnectorGeometry) -> np.ndarray:
    """(3,) position, m, of the port marker's frame (centre of its printed face, axes those of
    the port frame) in the port frame: on the panel (``PORT_FOOT`` below the face), beside the
    port's -y wall (BNC: its base) with a ``MARKER_GAP`` gap."""
    cells = _marker_cells()
    half = 0.5 * MARKER_SIZE * (cells + 2) / cells  # quiet zone included
    hy = 0.5 * g.width + 0.006 if g.category == "bnc" else ac._port_half_extent(g)[1]
    return np.array([0.0, -(hy + MARKER_GAP + half), -ac.PORT_FOOT + 1e-5])


def make_bench(g: ac.ConnectorGeometry, port_pose=(0.0,) * 6, cfg: BenchConfig | None = None,
               visual: bool = True):  # fmt: skip
    """Builds and compiles the bench for connector ``g``.

    Args:
      g: the connector variant.
      port_pose: (6,) true port frame in the estimated hole frame (position m, rotvec rad).
      cfg: ``BenchConfig``.
      visual: keep the visual geoms (contype = conaffinity = 0: the pins, whose number differs
        between the variants of a category, and the hand's marker sphere). False: they are
        removed and every body keeps the inertia it had with them (explicit inertials from the
        full model), so the physics is unchanged and all variants of a category share one
        model structure (the same colliding geoms, bodies, joints, sites: one MJX compile per
        category; ``insertion_jax_plant.MjxBatch``).

    Returns:
      ``InsertionBench`` with the plug 5 mm above the port, at rest.
    """
    cfg = BenchConfig() if cfg is None else cfg
    if not visual and cfg.marker:
        raise ValueError("make_bench: visual=False drops the geoms the marker camera renders")
    friction = cfg.friction
    port_pose = np.asarray(port_pose, float)
    spec = mujoco.MjSpec()
    spec.modelname = f"insertion_{g.name if visual else g.category}"  # one name per category
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10
    wb = spec.worldbody
    panel = wb.add_body(
        name="panel", pos=list(port_pose[:3]), quat=list(rotvec_to_quat(port_pose[3:]))
    )
    ac.add_port(panel, g, "port", (0, 0, 0))
    panel.add_geom(name="panel", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.005],
                   pos=[0, 0, -ac.PORT_FOOT - 0.005], rgba=[0.75, 0.76, 0.78, 1])  # fmt: skip
    hand = wb.add_body(name="hand", gravcomp=1.0)  # joints = TCP pose (hinges at the tip)
    hand.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.002, 0, 0], contype=0, conaffinity=0,
                  mass=0.05, group=2)  # fmt: skip
    axes = np.eye(3)
    for j, name in enumerate(JOINTS):
        lin = j < 3
        jt = mujoco.mjtJoint.mjJNT_SLIDE if lin else mujoco.mjtJoint.mjJNT_HINGE
        hand.add_joint(name=name, type=jt, axis=list(axes[j % 3]),
                       armature=cfg.mass if lin else cfg.inertia)  # fmt: skip
        kp = cfg.kp_lin if lin else cfg.kp_rot
        kv = 2.0 * math.sqrt(kp * (cfg.mass if lin else cfg.inertia))  # critically damped
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gainprm=[kp] + [0] * 9, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          biasprm=[0, -kp, -kv] + [0] * 7)  # fmt: skip
    if cfg.marker:
        from bttamp.sim import arm_markers

        arm_markers.add_marker(spec, panel, "port_marker", MARKER_DICT, MARKER_ID, MARKER_SIZE,
                               marker_pose(g))  # fmt: skip
        wb.add_light(pos=[0, 0, 0.5], dir=[0, 0, -1])
        # the hand frame is the TCP frame; MuJoCo cameras look along their -z with y up, so
        # the identity orientation looks down the hole axis
        hand.add_camera(name="hand_camera", pos=list(CAMERA_MOUNT), fovy=CAMERA_FOVY)
    plug = ac.add_plug(hand, g, "plug", (0, 0, 0))
    spec.delete(spec.joint("plug_free"))
    plug.gravcomp = 1.0
    for b in plug.bodies:
        b.gravcomp = 1.0
    spec.add_sensor(name="ft_force", type=mujoco.mjtSensor.mjSENS_FORCE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname="plug_tip")  # fmt: skip
    spec.add_sensor(name="ft_torque", type=mujoco.mjtSensor.mjSENS_TORQUE,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname="plug_tip")  # fmt: skip
    for geom in spec.geoms:  # plastic/metal parts: sliding friction 0.3 (MuJoCo's default 1)
        geom.friction = [friction, 0.005, 0.0001]
    if cfg.max_contacts > 0:  # read by MJX only
        spec.add_numeric(name="max_contact_points", data=[float(cfg.max_contacts)])
    model = spec.compile()
    if not visual:
        _strip_visual(spec, model)
        model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[model.jnt_qposadr[model.joint("hz").id]] = _start_height(g)
    if g.lock == "tab":
        data.qpos[model.jnt_qposadr[model.joint("plug_latch").id]] = ac.LATCH_REST
    mujoco.mj_forward(model, data)
    return InsertionBench(g, model, data, port_pose)


def _strip_visual(spec, model) -> None:
    """Deletes the non-colliding geoms of ``spec`` and gives every body the explicit inertial
    (mass, centre, principal axes and moments) it has in the compiled full ``model``."""
    for b in spec.bodies:
        if b.name == "world":
            continue
        i = model.body(b.name).id
        b.explicitinertial = True
        b.mass = float(model.body_mass[i])
        b.ipos = list(model.body_ipos[i])
        b.iquat = list(model.body_iquat[i])
        b.inertia = list(model.body_inertia[i])
    for geom in [gm for gm in spec.geoms if gm.contype == 0 and gm.conaffinity == 0]:
        spec.delete(geom)


class InsertionBench:
    """One bench simulation: state read-out, servo reference, stepping.

    Attributes:
      g: connector; model, data: MuJoCo; port_pose: (6,) true port pose (hole frame).
      q_ref: (6,) servo reference (x, y, z m, roll, pitch, yaw rad).
      z_start: m, start height of the tip.
    """

    def __init__(self, g, model, data, port_pose):
        self.g, self.model, self.data, self.port_pose = g, model, data, port_pose
        m = model
        self.qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in JOINTS])
        self.dadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in JOINTS])
        self.act = np.array([m.actuator(j).id for j in JOINTS])
        self.z_start = float(data.qpos[self.qadr[2]])
        self.q0 = data.qpos[self.qadr].copy()
        self.q_ref = self.q0.copy()
        self.tip = m.site("plug_tip").id
        f, t = m.sensor("ft_force").id, m.sensor("ft_torque").id
        self.ft_adr = np.r_[m.sensor_adr[f] + np.arange(3), m.sensor_adr[t] + np.arange(3)]
        self.bias = np.zeros(6)
        self.press = m.site("plug_press").id if g.lock == "tab" else -1
        self.tab = m.body("plug_tab").id if g.lock == "tab" else -1
        self.plug = m.body("plug").id
        self._jacp, self._jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    def pose(self) -> np.ndarray:
        """(6,) TCP (plug tip) pose: position m, rotation vector rad, hole frame."""
        d = self.data
        R = d.site_xmat[self.tip].reshape(3, 3)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        v = np.zeros(3)
        mujoco.mju_quat2Vel(v, q, 1.0)
        return np.r_[d.site_xpos[self.tip], v]

    def velocity(self) -> np.ndarray:
        """(6,) TCP twist (linear m/s, angular rad/s), hole frame."""
        self._jac()
        qd = self.data.qvel[self.dadr]
        return np.r_[self._jacp[:, self.dadr] @ qd, self._jacr[:, self.dadr] @ qd]

    def _jac(self):
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.tip)

    def jacobian(self) -> np.ndarray:
        """(6, 6) TCP twist per hand joint velocity."""
        self._jac()
        return np.r_[self._jacp[:, self.dadr], self._jacr[:, self.dadr]]

    def tare(self) -> None:
        """Zero F/T: the current reading becomes the bias (thesis "Zero Force Torque")."""
        self.bias = self.data.sensordata[self.ft_adr].copy()

    def wrench(self) -> np.ndarray:
        """(6,) tared wrench the plug applies on the environment (force N, torque N m about the
        tip), hole frame. The sensor reads what the hand applies on the plug; at rest that is
        minus the contact wrench on the plug, i.e. the wrench the plug applies outward."""
        R = self.data.site_xmat[self.tip].reshape(3, 3)
        lam = self.data.sensordata[self.ft_adr] - self.bias
        return np.r_[R @ lam[:3], R @ lam[3:]]

    def command_velocity(self, v_tcp: np.ndarray) -> None:
        """``speedj``: integrates a TCP twist (6,) over one step into the servo reference."""
        qd = np.linalg.solve(self.jacobian() + 1e-9 * np.eye(6), v_tcp)
        self.q_ref = self.q_ref + qd * self.dt

    def press_tab(self, force: float) -> None:
        """The gripper finger on the RJ45 tab keypoint: ``force`` N pressing the lever towards
        the plug body at the ``plug_press`` site (an internal pair: finger and thumb)."""
        if self.tab < 0:
            return
        d = self.data
        d.xfrc_applied[:] = 0.0
        if force <= 0:
            return
        R = d.xmat[self.plug].reshape(3, 3)
        f = -force * R[:, 1]  # lever sits on the +y face: press along -y
        p = d.site_xpos[self.press]
        for body, sign in ((self.tab, 1.0), (self.plug, -1.0)):
            tau = np.cross(p - d.xipos[body], sign * f)
            d.xfrc_applied[body] = np.r_[sign * f, tau]

    def latch_angle(self) -> float:
        """RJ45 latch lever angle, rad (NaN for other connectors)."""
        if self.tab < 0:
            return float("nan")
        return float(self.data.qpos[self.model.jnt_qposadr[self.model.joint("plug_latch").id]])

    def step(self, n: int = 1) -> None:
        """``n`` physics steps holding the servo reference."""
        self.data.ctrl[self.act] = self.q_ref
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)

    def depth(self) -> float:
        """m, how far the tip is past the *estimated* mouth along -z."""
        return mouth_height(self.g) - float(self.data.site_xpos[self.tip][2])
