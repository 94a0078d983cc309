"""Visual Servo (PBVS and IBVS on an ArUco marker) and Add Frame from a fiducial (§5.3.1, §5.5).

The marker is detected by OpenCV in images rendered from the wrist camera every ``period`` s of
simulated time; between images the arm follows the last camera twist (joint velocities from
damped least squares on the coupling Jacobian, integrated into the servo reference).

Goal: the marker at ``T*`` in the OpenCV camera frame, ``standoff`` m ahead on the optical axis,
facing the camera (R* = diag(1, -1, -1), marker x along camera x).

- PBVS (Chaumette & Hutchinson 2006, §4): with ``c*_T_c`` from the PnP pose, the camera twist
  in its own frame is v = lambda t(c_T_c*), w = lambda theta u(c_R_c*): both errors decay
  exponentially and the camera moves on a straight line.
- IBVS: features s are the four corners in normalised coordinates, depths Z from the PnP pose;
  v_c = -lambda L^+ (s - s*) with the point interaction matrix
  L = [[-1/Z, 0, x/Z, x y, -(1 + x^2), y], [0, -1/Z, y/Z, 1 + y^2, -x y, -x]].
"""

from __future__ import annotations

import numpy as np

from bttamp import bt
from bttamp.manipulation._arm_control import dls
from bttamp.manipulation._fiducials import detect_markers
from bttamp.manipulation._skill_base import Skill, SkillError, register
from bttamp.manipulation._trajectory import so3_log
from bttamp.manipulation._world import Motion
from bttamp.sim import arm_constants as K

__all__ = ["CameraTwist", "VisualServo", "ibvs_twist", "pbvs_twist"]

_I = bt.Input
_R_STAR = np.diag([1.0, -1.0, -1.0])


def goal_marker_pose(standoff: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[2, 3] = _R_STAR, standoff
    return T


def pbvs_twist(T_cm, T_cm_star, gain: float):
    """(camera twist (6,) v m/s w rad/s in the camera frame, errors (m, rad)) driving T_cm to
    T_cm_star; Chaumette & Hutchinson's PBVS with s = (c_t_o, theta u of c*_R_c):
    v = -lambda ((c*_t_o - c_t_o) + [c_t_o x] theta u), w = -lambda theta u. The marker's
    position error does not carry the (noisy) PnP attitude through the standoff lever."""
    t, t_star = T_cm[:3, 3], T_cm_star[:3, 3]
    tu = so3_log(T_cm_star[:3, :3] @ T_cm[:3, :3].T)
    v = -gain * ((t_star - t) + np.cross(t, tu))
    return np.concatenate([v, -gain * tu]), (float(np.linalg.norm(t - t_star)),
                                             float(np.linalg.norm(tu)))  # fmt: skip


def _corners(T_cm, size):
    h = 0.5 * size
    obj = np.array([[-h, h, 0, 1], [h, h, 0, 1], [h, -h, 0, 1], [-h, -h, 0, 1.0]])
    return (T_cm @ obj.T).T[:, :3]  # (4, 3) in the camera frame


def interaction_matrix(xy, Z) -> np.ndarray:
    """(2n, 6) interaction matrix of n normalised image points (n, 2) at depths (n,)."""
    rows = []
    for (x, y), z in zip(xy, Z, strict=True):
        rows.append([-1 / z, 0, x / z, x * y, -(1 + x * x), y])
        rows.append([0, -1 / z, y / z, 1 + y * y, -x * y, -x])
    return np.array(rows)


def ibvs_twist(corners_px, Kmat, T_cm, T_cm_star, size, gain):
    """(camera twist (6,), RMS feature error px) from detected corners (4, 2) px."""
    f = Kmat[0, 0]
    xy = (corners_px - Kmat[:2, 2]) / np.diag(Kmat)[:2]
    P_star = _corners(T_cm_star, size)
    s_star = P_star[:, :2] / P_star[:, 2:]
    Z = _corners(T_cm, size)[:, 2]
    L = interaction_matrix(xy, Z)
    e = (xy - s_star).ravel()
    return -gain * np.linalg.pinv(L) @ e, float(np.sqrt(np.mean(e**2)) * f)


class CameraTwist(Motion):
    """Holds a world-frame camera twist: each step the coupling's velocity follows from the
    rigid-body relation v_p = v_cam + w x (p - p_cam), then joint rates by DLS (clipped)."""

    def __init__(self):
        self.v = np.zeros(6)

    def step(self, world, dt):
        q = world.q_cmd
        p_cam = world.data.cam_xpos[world.scene.camera]
        p_c = world.kin.fk(q)[:3, 3]
        v, w = self.v[:3], self.v[3:]
        qd = dls(world.kin.jacobian(q), np.concatenate([v + np.cross(w, p_c - p_cam), w]), 1e-2)
        world.set_reference(q + np.clip(qd, -world.qd_limit, world.qd_limit) * dt, dt)


def camera(world, width=320, height=240):
    if world.camera is None:
        from bttamp.sim.arm_render import WristCamera

        world.camera = WristCamera(world.model, K.CAMERA, width, height, fast=True)
    return world.camera


def detect(world, marker_id):
    cam = camera(world)
    rgb = cam.capture(world.data, depth=False, seg=False).rgb
    for m in detect_markers(rgb, cam.K, K.MARKER_SIZE, K.ARUCO_DICT):
        if m.marker_id == marker_id:
            return cam, m
    return cam, None


def marker_id_of(target: str, marker_id: int) -> int:
    if target:
        if target not in K.MARKER_IDS:
            raise SkillError(f"no fiducial on {target!r}; markers: {K.MARKER_IDS}")
        return K.MARKER_IDS[target]
    if marker_id < 0:
        raise SkillError("VisualServo needs a target with a marker or a marker_id >= 0")
    return marker_id


@register
class VisualServo(Skill):
    NAME = "VisualServo"
    DESCRIPTION = "PBVS or IBVS to a standoff pose over an ArUco marker (§5.5, ViSP's role)"
    PORTS = (
        _I("target", bt.Str, "", "object with a fiducial (e.g. 'module', 'tool_rack'), or ''"),
        _I("marker_id", bt.Int, -1, "marker id when target is ''"),
        _I("mode", bt.Str, "pbvs", "'pbvs' or 'ibvs'"),
        _I("standoff", bt.Float, 0.2, "m, camera to marker along the optical axis"),
        _I("gain", bt.Float, 1.5, "1/s, exponential decay rate of the error"),
        _I("period", bt.Float, 0.05, "s of simulated time between images"),
        _I("tol", bt.Float, 1e-3, "PBVS: m; IBVS: px RMS corner error"),
        _I("tol_rot", bt.Float, 2.0, "PBVS: deg (PnP attitude of a 5 cm marker is noisy)"),
        _I("timeout", bt.Float, 6.0, "s"),
    )

    def run(self):
        w = self.world
        mode = self.get("mode")
        if mode not in ("pbvs", "ibvs"):
            raise SkillError(f"mode {mode!r}; expected 'pbvs' or 'ibvs'")
        mid = marker_id_of(self.get("target"), self.get("marker_id"))
        T_star = goal_marker_pose(self.get("standoff"))
        gain, tol = self.get("gain"), self.get("tol")
        motion = w.run(CameraTwist())
        t0, misses = w.time, 0
        while True:
            cam, det = detect(w, mid)
            if det is None:
                misses += 1
                motion.v = np.zeros(6)
                if misses >= 3:
                    raise SkillError(f"marker {mid} not in view ({misses} images)")
            else:
                misses = 0
                R = cam.pose(w.data)[:3, :3]
                if mode == "pbvs":
                    vc, err = pbvs_twist(det.T_cam_marker, T_star, gain)
                    done = err[0] < tol and err[1] < np.radians(self.get("tol_rot"))
                    self.error = err
                else:
                    vc, rms = ibvs_twist(det.corners, cam.K, det.T_cam_marker, T_star,
                                         K.MARKER_SIZE, gain)  # fmt: skip
                    done = rms < tol
                    self.error = rms
                if done:
                    w.stop()
                    return
                motion.v = np.concatenate([R @ vc[:3], R @ vc[3:]])
            if w.time - t0 > self.get("timeout"):
                raise SkillError(f"visual servo did not converge in {self.get('timeout')} s")
            yield from self.wait(self.get("period"))
