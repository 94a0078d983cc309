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


@pytest.mark.skipif(os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"), reason="no GL")
def test_fiducial_detection_recovers_the_rack_pose_within_2mm(kin):
    from bttamp.sim.arm_render import WristCamera

    sc = make_arm_scene()
    m, d = sc.model, sc.home_data()
    site = m.site("marker_rack").id
    T_marker = se3(d.site_xpos[site].copy(), d.site_xmat[site].reshape(3, 3).copy())
    cam = WristCamera(m, K.CAMERA, 640, 480)
    # flange looking down, 0.22 m above; the camera sits 70 mm off the flange axis (world -y
    # of the flange when the flange's y points along world -y)
    R_down = np.diag([1.0, -1.0, -1.0])
    p = T_marker[:3, 3] + [0.0, -0.07, 0.22]
    r = kin.ik(se3(p, R_down), K.HOME_Q)
    assert r.ok, r.reason
    d.qpos[sc.arm_qpos] = r.q
    mujoco.mj_forward(m, d)
    frames = cam.capture(d, depth=False, seg=False)
    found = [x for x in detect_markers(frames.rgb, cam.K, K.MARKER_SIZE, K.ARUCO_DICT)
             if x.marker_id == K.MARKER_IDS["tool_rack"]]  # fmt: skip
    if not found:
        import cv2

        cv2.imwrite("/tmp/rack_view.png", frames.rgb[:, :, ::-1])
    assert found, "rack marker not detected (image in /tmp/rack_view.png)"
    T_est = cam.pose(d) @ found[0].T_cam_marker
    dp, da = pose_error(T_est, T_marker)
    assert dp < 2e-3, dp
    assert da < math.radians(2.0), math.degrees(da)
    cam.close()
