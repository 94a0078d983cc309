"""Host kinematics (MuJoCo FK, mink IK) and fiducial pose recovery from rendered images."""

import math
import os

import mujoco
import numpy as np
import pytest

from bttamp.manipulation import ArmKinematics, detect_markers, pose_error, se3
from bttamp.sim import arm_constants as K
from bttamp.sim.arm import ArmSceneConfig, make_arm_scene

pytestmark = pytest.mark.filterwarnings("ignore:Attach conflict")


@pytest.fixture(scope="module")
def kin():
    return ArmKinematics()


def _random_q(rng, n):
    return K.HOME_Q + rng.uniform(-0.9, 0.9, size=(n, 6))


def test_fk_matches_the_full_scene_frames(kin):
    """FK of the arm-only model against MuJoCo's frames in the full scene (other bodies)."""
    sc = make_arm_scene(ArmSceneConfig(tool_in_hand=K.GRIPPER))
    d = mujoco.MjData(sc.model)
    for q in _random_q(np.random.default_rng(1), 10):
        d.qpos[sc.arm_qpos] = q
        mujoco.mj_kinematics(sc.model, d)
        T = kin.fk(q)
        s = sc.coupling_site
        T_ref = se3(d.site_xpos[s], d.site_xmat[s].reshape(3, 3))
        dp, da = pose_error(T, T_ref)
        assert dp < 1e-9 and da < 1e-7
    # Jacobian against finite differences of FK
    q = _random_q(np.random.default_rng(2), 1)[0]
    J = kin.jacobian(q)
    eps = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        Tp, Tm = kin.fk(q + dq), kin.fk(q - dq)
        np.testing.assert_allclose((Tp[:3, 3] - Tm[:3, 3]) / (2 * eps), J[:3, j], atol=1e-6)
        dR = Tp[:3, :3] @ Tm[:3, :3].T
        w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2
        np.testing.assert_allclose(w / (2 * eps), J[3:, j], atol=1e-5)


def test_ik_reaches_random_reachable_poses_within_1mm_and_half_degree(kin):
    rng = np.random.default_rng(0)
    for q in _random_q(rng, 25):
        T = kin.fk(q)
        r = kin.ik(T)
        assert r.ok, r.reason
        dp, da = pose_error(kin.fk(r.q), T)
        assert dp < 1e-3 and da < math.radians(0.5)
        assert kin.within_limits(r.q)


def test_ik_reports_unreachable_poses(kin):
    T = kin.fk(K.HOME_Q)
    T[:3, 3] = [1.8, 0.0, 0.4]  # beyond the UR10e's 1.3 m reach
    r = kin.ik(T)
    assert not r.ok and "unreachable" in r.reason and r.pos_err > 0.3


def _rack_views(kin, sc, d, T_marker, rng):
    """Camera poses looking down at the rack marker from 0.15-0.40 m (the camera is 70 mm off
    the flange axis, along world -y of a downward flange), level and tilted by up to 12 deg."""
    R_down = np.diag([1.0, -1.0, -1.0])
    for z in (0.15, 0.22, 0.30, 0.40):
        for tilt in (0.0, 12.0):
            ax = rng.normal(size=3)
            ax *= math.radians(rng.uniform(0.5, 1.0) * tilt) / np.linalg.norm(ax)
            off = [rng.uniform(-0.02, 0.02), -0.07 + rng.uniform(-0.02, 0.02), z]
            R = mujoco_rot(ax) @ R_down
            r = kin.ik(se3(T_marker[:3, 3] + off, R), K.HOME_Q)
            assert r.ok, r.reason
            d.qpos[sc.arm_qpos] = r.q
            mujoco.mj_forward(sc.model, d)
            yield z


def mujoco_rot(rotvec) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, rotvec / max(np.linalg.norm(rotvec), 1e-12),
                              float(np.linalg.norm(rotvec)))  # fmt: skip
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    return R.reshape(3, 3)


@pytest.mark.skipif(os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"), reason="no GL")
@pytest.mark.parametrize("width,height", [(640, 480), (320, 240)])
def test_fiducial_detection_recovers_the_rack_pose_within_2mm(kin, width, height):
    """The rack marker's pose from rendered images at 0.15-0.40 m, level and tilted: position
    within 1 mm (half the issue's 2 mm) with the edge-line corners; OpenCV's sub-pixel corners
    shrink the marker in the image (a systematic depth error, the measured source of the old
    2.19 mm at 0.3 m), the edge-line corners do not. Corners are checked against the marker's
    true corners projected with the camera matrix (an independent reference)."""
    from bttamp.sim.arm_render import WristCamera

    sc = make_arm_scene()
    m, d = sc.model, sc.home_data()
    site = m.site("marker_rack").id
    T_marker = se3(d.site_xpos[site].copy(), d.site_xmat[site].reshape(3, 3).copy())
    cam = WristCamera(m, K.CAMERA, width, height, fast=True)
    h = 0.5 * K.MARKER_SIZE
    corners = np.array([[-h, h, 0, 1], [h, h, 0, 1], [h, -h, 0, 1], [-h, -h, 0, 1.0]])
    worst, scale = {"edges": 0.0, "subpix": 0.0}, {"edges": [], "subpix": []}
    for z in _rack_views(kin, sc, d, T_marker, np.random.default_rng(3)):
        rgb = cam.capture(d, depth=False, seg=False).rgb
        T_cam = cam.pose(d)
        P = (np.linalg.inv(T_cam) @ T_marker @ corners.T)[:3]
        uv = (cam.K @ P)[:2] / P[2]  # (2, 4) true corners, px
        for refine in worst:
            found = [x for x in detect_markers(rgb, cam.K, K.MARKER_SIZE, K.ARUCO_DICT, refine)
                     if x.marker_id == K.MARKER_IDS["tool_rack"]]  # fmt: skip
            assert found, f"rack marker not detected at {z} m ({refine})"
            dp, da = pose_error(T_cam @ found[0].T_cam_marker, T_marker)
            c = found[0].corners
            scale[refine].append(np.linalg.norm(c[0] - c[2]) / np.linalg.norm(uv[:, 0] - uv[:, 2]))
            if refine == "edges":
                assert dp < 1e-3, (z, dp)
                if width == 640:
                    assert da < math.radians(1.5), (z, math.degrees(da))
            worst[refine] = max(worst[refine], dp)
    cam.close()
    assert np.mean(scale["subpix"]) < 0.999  # corners pulled inward
    assert abs(np.mean(scale["edges"]) - 1.0) < 0.5 * abs(np.mean(scale["subpix"]) - 1.0)
    assert worst["edges"] < 0.5 * worst["subpix"], worst
