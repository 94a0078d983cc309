"""The UR10e assembly scene: composition, connectors, tools, F/T, nuts, camera (C MuJoCo)."""

import math
import os

import mujoco
import numpy as np
import pytest

from bttamp.sim import arm_connectors as ac
from bttamp.sim import arm_constants as K
from bttamp.sim import arm_mechanisms as mech
from bttamp.sim.arm import ArmSceneConfig, make_arm_scene

pytestmark = pytest.mark.filterwarnings("ignore:Attach conflict")


@pytest.fixture(scope="module")
def scene():
    return make_arm_scene()


def test_scene_uses_primitive_colliders_and_excludes_shoulder_floor(scene):
    m = scene.model
    mesh = [i for i in range(m.ngeom) if m.geom_type[i] == mujoco.mjtGeom.mjGEOM_MESH
            and (m.geom_contype[i] or m.geom_conaffinity[i])]  # fmt: skip
    assert mesh == []
    world, shoulder = m.body("world").id, m.body("shoulder_link").id
    pairs = {(s >> 16, s & 0xFFFF) for s in m.exclude_signature}
    assert (world, shoulder) in pairs or (shoulder, world) in pairs
    d = scene.home_data()
    for i in range(d.ncon):  # home is collision-free apart from things resting on things
        assert d.contact[i].dist > -1e-3, (m.geom(d.contact[i].geom1).name, d.contact[i].dist)
    for name in ("gripper", "driver", "module", "nut0", "plug_bnc", "tool_rack", "stud_b1"):
        scene.id("body", name)
    with pytest.raises(KeyError, match="no body named 'nope'"):
        scene.id("body", "nope")


@pytest.mark.parametrize("category", ac.CATEGORIES)
def test_ten_variants_each_with_clearance_at_least_0p1mm(category):
    variants = ac.connector_variants(category)
    assert len({g.name for g in variants}) == 10
    for g in variants:
        s = mujoco.MjSpec()
        ac.add_port(s.worldbody, g, "port", (0, 0, 0))
        tw = ac.TWIST_ANGLE if g.lock == "twist" else 0.0
        ac.add_plug(s.worldbody, g, "plug", (0, 0, ac.insert_offset(g)),
                    (math.cos(tw / 2), 0, 0, math.sin(tw / 2)))  # fmt: skip
        m = s.compile()
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        port = [
            i for i in range(m.ngeom) if m.geom(i).name.startswith("port") and m.geom_contype[i]
        ]
        plug = [
            i for i in range(m.ngeom) if m.geom(i).name.startswith("plug") and m.geom_contype[i]
        ]
        prims = {int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CAPSULE)}
        assert {int(m.geom_type[i]) for i in port + plug} <= prims
        gap = min(mujoco.mj_geomDistance(m, d, a, b, 0.01, np.zeros(6)) for a in port for b in plug)
        assert gap >= ac.MIN_CLEARANCE - 1e-9, (g.name, gap)


def test_clearance_below_0p1mm_is_rejected():
    g = ac.connector_variants("dsub")[0]
    with pytest.raises(ValueError, match="clearance"):
        ac.ConnectorGeometry(g.category, "x", g.rows, g.depth, 5e-5, g.chamfer, g.pins, g.lock)


def _pull(g, twist, force=2.0, seconds=0.5):
    """Rise (m) of a plug at nominal insertion under an upward pull."""
    s = mujoco.MjSpec()
    s.option.timestep = 0.002
    s.option.cone, s.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, 10
    ac.add_port(s.worldbody, g, "port", (0, 0, 0))
    ac.add_plug(s.worldbody, g, "plug", (0, 0, ac.insert_offset(g)),
                (math.cos(twist / 2), 0, 0, math.sin(twist / 2)))  # fmt: skip
    m = s.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    b = m.body("plug").id
    z0 = d.xpos[b][2]
    for i in range(int(seconds / m.opt.timestep)):
        d.xfrc_applied[b, 2] = force * min(1.0, i / 50)
        mujoco.mj_step(m, d)
    return d.xpos[b][2] - z0


def test_bnc_bayonet_holds_when_twisted_and_releases_when_not():
    g = ac.connector_variants("bnc")[6]
    assert _pull(g, ac.TWIST_ANGLE) < 1e-3  # lugs behind the sleeve: blocked by contact
    assert _pull(g, 0.0) > 5e-3  # lugs in the axial slot: comes out
    assert _pull(ac.connector_variants("hdmi")[0], 0.0) > 5e-3  # no lock


def test_rj45_tab_latch_holds_a_2N_pull_and_releases_when_pressed():
    """The latch is contact, not script: catch behind the lips holds; lever pressed, it slides
    out. A bare MjSpec (degrees) and a radian spec give the same joint (unit fix)."""
    g = ac.connector_variants("rj45")[3]
    for degree in (True, False):
        for pressed in (False, True):
            s = mujoco.MjSpec()
            s.compiler.degree = degree
            s.option.timestep = 0.002
            s.option.cone, s.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, 10
            ac.add_port(s.worldbody, g, "port", (0, 0, 0))
            ac.add_plug(s.worldbody, g, "plug", (0, 0, ac.insert_offset(g)))
            m = s.compile()
            j = m.joint("plug_latch")
            np.testing.assert_allclose(m.jnt_range[j.id, 1], ac.LATCH_REST)  # radians inside
            d = mujoco.MjData(m)
            d.qpos[m.jnt_qposadr[j.id]] = ac.LATCH_REST
            mujoco.mj_forward(m, d)
            b = m.body("plug").id
            z0 = d.xpos[b][2]
            for i in range(250):
                d.xfrc_applied[b, 2] = 2.0 * min(1.0, i / 50)
                if pressed:  # a finger on the press point holds the lever in
                    d.qfrc_applied[m.jnt_dofadr[j.id]] = -0.05
                mujoco.mj_step(m, d)
            rise = d.xpos[b][2] - z0
            assert (rise > 5e-3) if pressed else (rise < 1.5e-3), (degree, pressed, rise)


def test_tool_lock_holds_the_tool_and_unlock_drops_it():
    sc = make_arm_scene(ArmSceneConfig(tool_in_hand=K.DRIVER))
    m, d = sc.model, sc.home_data()
    tool = m.body(K.DRIVER).id
    for _ in range(250):
        mech.servo(sc, d, K.HOME_Q)
        mujoco.mj_step(m, d)
    assert np.linalg.norm(d.xpos[tool] - d.site_xpos[sc.coupling_site]) < 1e-3
    assert mech.tool_in_hand(sc, d) == K.DRIVER
    r = mech.set_tool_lock(sc, d, K.GRIPPER, True)  # gripper is in the rack, 0.7 m away
    assert not r.ok and "already locked" in r.reason
    assert mech.set_tool_lock(sc, d, K.DRIVER, False).ok
    z0 = d.xpos[tool][2]
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert d.xpos[tool][2] < z0 - 0.02  # falls: about g t^2 / 2 = 0.2 m
    r = mech.set_tool_lock(sc, d, K.DRIVER, True)
    assert not r.ok and "not seated" in r.reason


def test_ft_sensor_reads_the_tool_weight_and_tare_removes_it():
    """Difference of F/T force with and without the gripper = its subtree weight."""
    forces = {}
    for tool in (None, K.GRIPPER):
        sc = make_arm_scene(ArmSceneConfig(tool_in_hand=tool))
        m, d = sc.model, sc.home_data()
        for _ in range(300):
            mech.servo(sc, d, K.HOME_Q)
            mujoco.mj_step(m, d)
        R = d.site_xmat[sc.ft_site].reshape(3, 3)
        forces[tool] = R @ mech.ft_raw(sc, d)[:3]  # world frame
    weight = sc.model.body_subtreemass[sc.model.body(K.GRIPPER).id] * 9.81
    df = forces[K.GRIPPER] - forces[None]
    # the flange side holds the tool up: +weight along world z
    np.testing.assert_allclose(df, [0, 0, weight], atol=0.02 * weight)


def _drive_to(sc, d, kin, T_off, p, seconds=0.8, spin=0.0):
    from bttamp.manipulation._kinematics import se3

    m = sc.model
    r = kin.ik(se3(p, np.diag([1.0, -1.0, -1.0])) @ np.linalg.inv(T_off), d.qpos[sc.arm_qpos])
    assert r.ok, r.reason
    q0 = d.qpos[sc.arm_qpos].copy()
    n = int(seconds / m.opt.timestep)
    for i in range(n):
        s = min(1.0, (i + 1) / (0.7 * n))
        mech.servo(sc, d, q0 + (10 * s**3 - 15 * s**4 + 6 * s**5) * (r.q - q0))
        d.ctrl[m.actuator(K.SOCKET_MOTOR).id] = spin
        mujoco.mj_step(m, d)
        mech.update_threads(sc, d)


def _track(sc, d, kin, T_off, site, spin, steps, until):
    from bttamp.manipulation._kinematics import se3

    m = sc.model
    for k in range(steps):
        if k % 50 == 0:  # the socket's spring takes up the travel between updates
            p = d.site_xpos[m.site(site()).id] + [0, 0, -0.0015]
            q = kin.ik(se3(p, np.diag([1.0, -1.0, -1.0])) @ np.linalg.inv(T_off),
                       d.qpos[sc.arm_qpos]).q  # fmt: skip
        mech.servo(sc, d, q)
        d.ctrl[m.actuator(K.SOCKET_MOTOR).id] = spin
        mujoco.mj_step(m, d)
        mech.update_threads(sc, d)
        if until():
            return k
    return steps


def test_nut_driver_unfastens_and_refastens_a_nut():
    from bttamp.manipulation._kinematics import ArmKinematics

    sc = make_arm_scene(ArmSceneConfig(tool_in_hand=K.DRIVER))
    m, d, kin = sc.model, sc.home_data(), ArmKinematics()
    drv, tcp = m.body(K.DRIVER).id, m.site(K.DRIVER_TCP).id
    T_tool = np.eye(4)
    T_tool[:3, :3], T_tool[:3, 3] = d.xmat[drv].reshape(3, 3), d.xpos[drv]
    T_tcp = np.eye(4)
    T_tcp[:3, :3], T_tcp[:3, 3] = d.site_xmat[tcp].reshape(3, 3), d.site_xpos[tcp]
    T_off = np.linalg.inv(T_tool) @ T_tcp
    stud = "stud_a0"
    ax, spin = m.jnt_qposadr[m.joint(stud + "_ax").id], m.jnt_qposadr[m.joint(stud + "_spin").id]
    top = d.site_xpos[m.site(stud + "_nut_top").id].copy()
    _drive_to(sc, d, kin, T_off, top + [0, 0, 0.03])
    _drive_to(sc, d, kin, T_off, top + [0, 0, -0.001])
    assert mech.set_socket(sc, d, True).ok and mech.socket_engaged(sc, d) == stud
    # unfasten: counter-clockwise seen from above (socket ctrl < 0)
    s0, a0 = d.qpos[spin], d.qpos[ax]
    _track(sc, d, kin, T_off, lambda: stud + "_nut_top", -20.0, 200, lambda: False)
    # screw motion is physical: rise = pitch / (2 pi) * turn (constraint, not a script)
    turn, rise = d.qpos[spin] - s0, d.qpos[ax] - a0
    assert turn > 1.0
    np.testing.assert_allclose(rise, K.THREAD_PITCH / (2 * np.pi) * turn, rtol=0.02, atol=2e-5)
    _track(sc, d, kin, T_off, lambda: stud + "_nut_top", -20.0, 4000,
           lambda: mech.nut_on(sc, d, 0) is None)  # fmt: skip
    assert mech.nut_on(sc, d, 0) is None  # the loose nut came off the thread end
    _drive_to(sc, d, kin, T_off, top + [0, 0, 0.05])
    nut = m.body("nut0").id
    assert d.xpos[nut][2] > d.site_xpos[m.site(stud + "_thread_top").id][2] + 0.02  # carried
    # refasten: onto the thread top, clockwise
    _drive_to(sc, d, kin, T_off, d.site_xpos[m.site(stud + "_thread_top").id]
              + [0, 0, K.NUT_HEIGHT + 5e-4])  # fmt: skip
    _track(sc, d, kin, T_off, lambda: stud + "_nut_top" if mech.nut_on(sc, d, 0) else "nut0_top",
           20.0, 4500, lambda: False)  # fmt: skip
    assert mech.nut_on(sc, d, 0) == stud
    assert abs(d.qpos[ax]) < 1e-3  # seated on the module's ear (clamp load compresses contacts)
    # clamped: the module does not lift under 20 N with both nuts on
    mech.set_socket(sc, d, False)
    mod = m.body(K.MODULE).id
    z0 = d.xpos[mod][2]
    for _ in range(200):
        d.xfrc_applied[mod, 2] = 20.0
        mujoco.mj_step(m, d)
    assert d.xpos[mod][2] - z0 < 5e-4


@pytest.mark.skipif(os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"), reason="no GL")
def test_wrist_camera_projects_with_d435_intrinsics():
    from bttamp.sim.arm_render import WristCamera

    sc = make_arm_scene(ArmSceneConfig(tools=False, task=False))
    cam = WristCamera(sc.model, K.CAMERA, 320, 240)
    fy = 0.5 * 240 / np.tan(0.5 * np.deg2rad(sc.model.cam_fovy[sc.camera]))
    np.testing.assert_allclose(fy, K.D435_FOCAL[1] / 2, rtol=1e-6)  # 615 px at 640x480
    d = sc.home_data()
    T = cam.pose(d)
    p_cam = np.array([0.03, -0.02, 0.25])  # a point in front of the camera
    p_world = T[:3, :3] @ p_cam + T[:3, 3]
    s2 = sc.spec.copy()
    s2.worldbody.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.004, 0, 0],
                          pos=list(p_world), rgba=[1, 0, 0, 1], contype=0, conaffinity=0)  # fmt: skip
    m2 = s2.compile()
    d2 = mujoco.MjData(m2)
    d2.qpos[:] = d.qpos
    mujoco.mj_forward(m2, d2)
    cam2 = WristCamera(m2, K.CAMERA, 320, 240)
    f = cam2.capture(d2)
    probe = m2.geom("probe").id
    rows, cols = np.nonzero(f.segmentation == probe)
    uv = cam2.K @ (p_cam / p_cam[2])
    np.testing.assert_allclose([cols.mean(), rows.mean()], uv[:2], atol=0.5)
    near = f.depth[f.segmentation == probe].min()
    assert abs(near - (p_cam[2] - 0.004)) < 1e-3  # depth along the optical axis, m
    cam.close()
    cam2.close()
