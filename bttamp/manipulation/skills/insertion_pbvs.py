"""PBVS Meet: the Meet phase servoing on the visually estimated hole pose (thesis §5.5, "a PBVS
variant when the hole is visible"; Chaumette & Hutchinson 2006 §4).

The port carries an ArUco marker whose pose in the port frame is part of the connector model
(``insertion_world.marker_pose``). A sensor gives the marker's pose in the hole frame; the
hole estimate composes it with the known offset, using only the marker's position and its
in-plane angle (yaw): a 32 px marker's PnP tilt is off by 1-5 deg (measured below), and that
tilt through the 28 mm lever to the mouth would move the estimate by ~1-2 mm, while ignoring the
port's own tilt (<= 1 deg here) moves it by <= 0.35 mm. Estimates are averaged over images.

    port_xy = m_xy - R_z(psi_m) o_xy,   z_mouth = m_z - o_z + mouth_height,   psi = psi_m

The servo drives the TCP to the target frame F* (the hole estimate, ``standoff`` above the
mouth, yaw psi, roll and pitch 0) with the PBVS law of ``manipulation.pbvs_twist`` on the
target's pose in the TCP frame (its goal: the identity), at control rate between images
(the robot's own motion is known: the estimate is a pose in the hole frame, so no image is
needed to predict the error between images). Transitions:

| stage | command | next |
| --- | --- | --- |
| ``servo`` | PBVS twist to F* (an image every ``period`` s) | converged (error < ``tol_pos``, ``tol_rot``, >= ``min_images``): ``meet``; no marker in ``lost`` images in a row, or ``timeout``: ``blind`` |
| ``meet`` / ``blind`` | the linear Meet (``insertion_phases.Meet``, eq. 5.11) from where the servo left the TCP | its outcome |

Sensors: ``CameraSensor`` renders the bench's hand camera (``MUJOCO_GL=egl``) and runs the
fiducial detector (``manipulation.detect_markers``); ``NoisySensor`` is its measurement model
(the true marker pose with Gaussian noise in the camera frame, visible only inside the image),
for runs without rendering. Measured on the bench (CPU here, 320 x 240, marker 12 mm at
~0.115 m): rendering 0.06-0.2 CPU s per image, PnP position error 0.05-0.2 mm, tilt 1-5 deg.

Measured in the Table 5.4 experiment (session 3, ``meet=pbvs``, edge search, seed 0, CPU here,
2 shared cores at load ~20): the measurement model, 10 trials per category: 50/50 inserted and
removed, cumulative meet 1.6-2.4 s (the servo converges in ~1.1-1.4 s from errors up to 28 mm,
~12-14 images), search 2.2-2.7 s (the edge search's first probe finds the lead-in in the
hole; with the linear meet 2.6-5.7 s), 19 CPU s; the rendered camera, 5 per category: 25/25, search
2.1-2.9 s, 21 CPU s (0.8 s per trial). Results: ``results/insertion_table/s3_pbvs_noisy10``,
``s3_pbvs_camera5``.

Units: m, rad, s; poses (6,) position and rotation vector in the hole frame.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bttamp.bt import RUNNING
from bttamp.manipulation.skills.insertion_phases import Command, Meet, Phase
from bttamp.manipulation.skills.insertion_world import (
    CAMERA_MOUNT,
    MARKER_DICT,
    MARKER_ID,
    MARKER_SIZE,
    marker_pose,
    mouth_height,
    rotvec_to_quat,
)

__all__ = [
    "CameraSensor",
    "NoisySensor",
    "PbvsConfig",
    "PbvsMeet",
    "hole_from_marker",
    "make_sensor",
]

_Z = np.zeros(6)


@dataclasses.dataclass(frozen=True)
class PbvsConfig:
    """PBVS Meet settings.

    sensor: ``"camera"`` (rendered images, fiducial detector) or ``"noisy"`` (measurement
      model); width, height: px of the rendered image.
    period: s between images; gain: 1/s PBVS gain lambda; standoff: m above the estimated
      mouth where the servo ends (the linear Meet starts there).
    tol_pos: m, tol_rot: rad convergence of the servo; min_images: images averaged at least;
    lost: images in a row without the marker that mean the hole is not visible; timeout: s.
    noise_pos: (3,) m, noise_rot: (3,) rad standard deviations of the measurement model in the
      camera frame (x, y in the image plane, z along the optical axis; rotations about them:
      the last is the in-plane angle); seed: its random seed.
    """

    sensor: str = "camera"
    width: int = 320
    height: int = 240
    period: float = 0.1
    gain: float = 3.0
    standoff: float = 5e-3
    tol_pos: float = 2e-4
    tol_rot: float = math.radians(0.1)
    min_images: int = 3
    lost: int = 3
    timeout: float = 4.0
    noise_pos: tuple = (1e-4, 1e-4, 2e-4)
    noise_rot: tuple = (math.radians(3.0), math.radians(3.0), math.radians(0.1))
    seed: int = 0

    def __post_init__(self):
        if self.sensor not in ("camera", "noisy"):
            raise ValueError(f"PbvsConfig.sensor={self.sensor!r}; expected 'camera' or 'noisy'")
        for f in ("period", "gain", "standoff", "tol_pos", "tol_rot", "timeout"):
            v = getattr(self, f)
            if not math.isfinite(v) or v <= 0:
                raise ValueError(f"PbvsConfig.{f} = {v!r}, expected a finite number > 0")


def _rotvec(R) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, float).ravel())
    v = np.zeros(3)
    mujoco.mju_quat2Vel(v, q, 1.0)
    return v


def _mat(r) -> np.ndarray:
    import mujoco

    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, rotvec_to_quat(r))
    return R.reshape(3, 3)


def _pose(T) -> np.ndarray:
    return np.r_[T[:3, 3], _rotvec(T[:3, :3])]


def _T(x) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = _mat(x[3:]), x[:3]
    return T


def hole_from_marker(g, T_hm) -> np.ndarray:
    """(4,) hole estimate (x, y, z_mouth m, yaw rad) in the hole frame from the marker pose
    ``T_hm`` (4, 4) in the hole frame (module equation: position and in-plane angle only)."""
    o = marker_pose(g)
    psi = math.atan2(T_hm[1, 0], T_hm[0, 0])
    c, s = math.cos(psi), math.sin(psi)
    m = T_hm[:3, 3]
    xy = m[:2] - np.array([c * o[0] - s * o[1], s * o[0] + c * o[1]])
    return np.r_[xy, m[2] - o[2] + mouth_height(g), psi]


def _camera_pose(bench) -> np.ndarray:
    """(4, 4) OpenCV camera frame (x right, y down, z forward) in the hole frame."""
    d, m = bench.data, bench.model
    cid = m.camera("hand_camera").id
    T = np.eye(4)
    T[:3, :3] = d.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = d.cam_xpos[cid]
    return T


def _true_marker(bench) -> np.ndarray:
    """(4, 4) the marker frame in the hole frame from the true port pose."""
    T = _T(bench.port_pose)
    Tm = np.eye(4)
    Tm[:3, 3] = marker_pose(bench.g)
    return T @ Tm


class CameraSensor:
    """Marker pose from a rendered hand-camera image (``MUJOCO_GL=egl`` where there is no
    display) and the fiducial detector. ``measure()`` -> (4, 4) marker pose in the hole frame,
    or None when the marker is not detected. The bench needs ``BenchConfig(marker=True)``."""

    def __init__(self, bench, cfg: PbvsConfig):
        from bttamp.sim.arm_render import WristCamera

        if bench.model.ncam == 0:
            raise ValueError(
                "CameraSensor: the bench has no hand camera (BenchConfig(marker=True))"
            )
        self.bench, self.cfg = bench, cfg
        self.cam = WristCamera(bench.model, "hand_camera", cfg.width, cfg.height, fast=True)
        self.images = 0

    def measure(self):
        from bttamp.manipulation import detect_markers

        self.images += 1
        rgb = self.cam.capture(self.bench.data, depth=False, seg=False).rgb
        for det in detect_markers(rgb, self.cam.K, MARKER_SIZE, MARKER_DICT):
            if det.marker_id == MARKER_ID:
                return _camera_pose(self.bench) @ det.T_cam_marker
        return None

    def close(self):
        self.cam.close()


class NoisySensor:
    """Measurement model of ``CameraSensor``: the true marker pose in the camera frame with
    Gaussian noise (``noise_pos``, ``noise_rot`` in the camera frame); None when a corner of the
    marker projects outside the image (pinhole with the hand camera's fovy), or behind it."""

    def __init__(self, bench, cfg: PbvsConfig, fovy: float | None = None):
        from bttamp.manipulation.skills.insertion_world import CAMERA_FOVY

        self.bench, self.cfg = bench, cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.f = 0.5 * cfg.height / math.tan(0.5 * math.radians(fovy or CAMERA_FOVY))
        self.images = 0

    def _camera(self):
        if self.bench.model.ncam:
            return _camera_pose(self.bench)
        T = _T(self.bench.pose())  # no camera body: the mount on the TCP
        Tc = np.eye(4)
        Tc[:3, :3], Tc[:3, 3] = np.diag([1.0, -1.0, -1.0]), CAMERA_MOUNT
        return T @ Tc

    def measure(self):
        self.images += 1
        Tc = self._camera()
        T_cm = np.linalg.inv(Tc) @ _true_marker(self.bench)
        h = 0.5 * MARKER_SIZE
        corners = T_cm @ np.array([[-h, h, 0, 1], [h, h, 0, 1], [h, -h, 0, 1], [-h, -h, 0, 1.0]]).T
        if np.any(corners[2] <= 1e-3):
            return None
        u = self.f * corners[0] / corners[2]
        v = self.f * corners[1] / corners[2]
        if np.any(np.abs(u) > 0.5 * self.cfg.width) or np.any(np.abs(v) > 0.5 * self.cfg.height):
            return None
        c = self.cfg
        noise = np.eye(4)
        noise[:3, :3] = _mat(self.rng.normal(0.0, 1.0, 3) * np.asarray(c.noise_rot))
        noise[:3, 3] = self.rng.normal(0.0, 1.0, 3) * np.asarray(c.noise_pos)
        T_cm = T_cm.copy()
        T_cm[:3, 3] += noise[:3, 3]
        T_cm[:3, :3] = T_cm[:3, :3] @ noise[:3, :3]
        return Tc @ T_cm

    def close(self):
        pass


def make_sensor(bench, cfg: PbvsConfig):
    """The sensor ``cfg.sensor`` names on ``bench``."""
    return CameraSensor(bench, cfg) if cfg.sensor == "camera" else NoisySensor(bench, cfg)


class PbvsMeet(Phase):
    """The PBVS Meet (module table). Args: p, mem as every phase; sensor: ``CameraSensor`` or
    ``NoisySensor`` (``measure() -> (4, 4) | None``); cfg: ``PbvsConfig``; g: the connector
    geometry (the marker offset and mouth height of the connector model).

    ``memory.log`` receives the hole estimate; ``self.estimate`` holds it (4,) (x, y, z_mouth,
    yaw) and ``self.images`` the images used."""

    NAME = "Meet"

    def __init__(self, p, mem, sensor, cfg: PbvsConfig | None = None, g=None):
        super().__init__(p, mem)
        self.sensor, self.cfg = sensor, PbvsConfig() if cfg is None else cfg
        self.g = sensor.bench.g if g is None else g

    def start(self, obs):
        super().start(obs)
        self.stage, self.est, self.n, self.misses_in_row = "servo", [], 0, 0
        self.t_img, self.meet = -math.inf, None
        self.estimate = None

    def _image(self, obs):
        T = self.sensor.measure()
        self.t_img = obs.t
        if T is None:
            self.misses_in_row += 1
            return
        self.misses_in_row = 0
        self.est.append(hole_from_marker(self.g, T))
        e = np.array(self.est)
        yaw = math.atan2(np.sin(e[:, 3]).mean(), np.cos(e[:, 3]).mean())
        self.estimate = np.r_[e[:, :3].mean(axis=0), yaw]

    def target(self) -> np.ndarray:
        """(6,) F*: the TCP pose at ``standoff`` above the estimated mouth, estimated yaw."""
        e = self.estimate
        return np.r_[e[0], e[1], e[2] + self.cfg.standoff, 0.0, 0.0, e[3]]

    def _to_meet(self, obs, why):
        self.stage = "meet" if why == "converged" else "blind"
        what = "" if self.estimate is None else (
            f" at x {self.estimate[0] * 1e3:.2f} y {self.estimate[1] * 1e3:.2f} mm, yaw "
            f"{math.degrees(self.estimate[3]):.2f} deg ({len(self.est)} images)")  # fmt: skip
        self.mem.log.append((obs.t, self.NAME, f"PBVS {why}{what}"))
        self.meet = Meet(self.p, self.mem)
        self.meet.start(obs)
        return self.meet.step(obs)

    def step(self, obs):
        c, k = self.cfg, self.k
        if self.stage != "servo":
            cmd, st = self.meet.step(obs)
            self.reason = self.meet.reason
            return cmd, st
        if obs.t - self.t_img >= c.period - 1e-9:
            self._image(obs)
        if self.misses_in_row >= c.lost:
            return self._to_meet(obs, "hole not visible: blind meet")
        if obs.t - self.t0 > c.timeout:
            return self._to_meet(obs, "timeout: blind meet")
        if self.estimate is None:  # no image yet: hold
            return Command(obs.x.copy(), _Z, _Z, np.full(6, k.kp_pos), _Z), RUNNING
        from bttamp.manipulation._skills_vision import pbvs_twist  # the visual-servo helper's law

        T_tip = _T(obs.x)
        T_goal = np.linalg.inv(T_tip) @ _T(self.target())  # F* in the TCP frame; goal: I
        tw, (e_pos, e_rot) = pbvs_twist(T_goal, np.eye(4), c.gain)
        if e_pos < c.tol_pos and e_rot < c.tol_rot and len(self.est) >= c.min_images:
            return self._to_meet(obs, "converged")
        R = T_tip[:3, :3]  # the TCP's twist in its own frame -> the hole frame
        v = np.r_[R @ tw[:3], R @ tw[3:]]
        return Command(obs.x.copy(), v, _Z, np.zeros(6), _Z), RUNNING
