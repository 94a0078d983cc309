"""PBVS Meet (thesis §5.5, "a PBVS variant when the hole is visible").

References: the definition of the hole estimate (the marker pose composed with the known
offset: exact for an untilted port, off by at most |offset| x tilt otherwise), the PBVS law's
closed form (pure translation decays as exp(-lambda t)), scripted sensors for the transitions
(servo -> meet when converged, servo -> blind meet when the marker is not seen), the
measurement model's definition (unbiased, the configured spread, nothing outside the image),
and C MuJoCo physics plus a rendered image (with ``MUJOCO_GL=egl``) for the whole skill.
"""

import math
import os

import numpy as np
import pytest

from bttamp import bt
from bttamp.bt import RUNNING, SUCCESS
from bttamp.manipulation.skills import insertion_phases as P
from bttamp.manipulation.skills import insertion_tree as T
from bttamp.manipulation.skills.insertion_contact import connector_entry, params_from_entry
from bttamp.manipulation.skills.insertion_pbvs import (
    CameraSensor,
    NoisySensor,
    PbvsConfig,
    PbvsMeet,
    hole_from_marker,
)
from bttamp.manipulation.skills.insertion_world import (
    BenchConfig,
    make_bench,
    marker_pose,
    mouth_height,
)
from bttamp.sim import arm_connectors as ac

pytestmark = pytest.mark.timeout(60)
GL = pytest.mark.skipif(os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"), reason="no GL")


def _T(x):
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(x[3:]).as_matrix()
    T[:3, 3] = x[:3]
    return T


def _marker_in_hole(g, port_pose):
    Tm = np.eye(4)
    Tm[:3, 3] = marker_pose(g)
    return _T(np.asarray(port_pose, float)) @ Tm


@pytest.mark.parametrize("cat", ["dsub", "bnc"])
def test_hole_estimate_inverts_the_marker_offset(cat):
    g = ac.connector_variants(cat)[2]
    port = np.r_[0.012, -0.007, 0.0, 0.0, 0.0, math.radians(0.8)]
    e = hole_from_marker(g, _marker_in_hole(g, port))
    np.testing.assert_allclose(e, np.r_[port[:2], mouth_height(g), port[5]], atol=1e-12)
    # a tilted port: the estimate ignores the tilt, off by at most |marker - mouth| x tilt
    tilt = math.radians(1.0)
    port_t = port + np.r_[0, 0, 0, tilt, -tilt, 0]
    e = hole_from_marker(g, _marker_in_hole(g, port_t))
    off = np.linalg.norm(marker_pose(g) - np.r_[0, 0, mouth_height(g)])  # marker -> mouth
    mouth = _T(port_t) @ np.r_[0, 0, mouth_height(g), 1.0]
    assert np.linalg.norm(e[:3] - mouth[:3]) <= off * math.sqrt(2) * tilt * 1.01
    assert abs(e[3] - port[5]) < math.radians(0.05)


class _Scripted:
    """A sensor that returns a fixed marker pose (or None); ``bench`` carries the geometry."""

    def __init__(self, g, T_hm):
        self.bench = type("B", (), {"g": g})()
        self.T, self.images = T_hm, 0

    def measure(self):
        self.images += 1
        return self.T


def _kinematic(meet, x, t, dt, steps, lam=None):
    """Integrates the commanded twist (v_ff; the servo holds x_d = x) for ``steps`` ticks."""
    lam = np.zeros(6) if lam is None else lam
    out = []
    for _ in range(steps):
        cmd, st = meet.step(P.Obs(t, x.copy(), lam, -x[2]))
        out.append((t, x.copy(), cmd, st))
        if st != RUNNING:
            break
        x = x + dt * (cmd.v_ff + cmd.kp_x * (cmd.x_d - x))
        t += dt
    return out


def test_pbvs_servo_decays_as_exp_minus_lambda_t_then_meets():
    g = ac.connector_variants("dsub")[0]
    p, mem = params_from_entry(connector_entry(g)), P.InsertionMemory()
    port = np.r_[0.004, -0.003, 0, 0, 0, 0]
    cfg = PbvsConfig(sensor="noisy", gain=3.0, period=0.01)
    meet = PbvsMeet(p, mem, _Scripted(g, _marker_in_hole(g, port)), cfg)
    x0 = np.r_[0, 0, mouth_height(g) + cfg.standoff, 0, 0, 0]
    meet.start(P.Obs(0.0, x0, np.zeros(6), -x0[2]))
    dt = 1e-3
    run = _kinematic(meet, x0, 0.0, dt, 400)
    t, x, _, _ = run[300]  # pure translation: e(t) = e0 exp(-lambda t) (Euler, dt = 1 ms)
    e0, e = np.linalg.norm(port[:2]), np.linalg.norm(x[:2] - port[:2])
    assert e / e0 == pytest.approx((1 - cfg.gain * dt) ** 300, rel=1e-6)
    assert e / e0 == pytest.approx(math.exp(-cfg.gain * t), rel=0.01)
    t, x = run[-1][0], run[-1][1]
    while meet.stage == "servo" and t < 3.0:
        cmd, st = meet.step(P.Obs(t, x.copy(), np.zeros(6), -x[2]))
        x, t = x + dt * cmd.v_ff, t + dt
    assert meet.stage == "meet" and any("PBVS converged" in ev for _, _, ev in mem.log)
    assert t == pytest.approx(math.log(e0 / cfg.tol_pos) / cfg.gain, abs=0.05)
    t, x, cmd, st = _kinematic(meet, x, t, dt, 10)[-1]
    assert np.linalg.norm(x[:2] - port[:2]) < cfg.tol_pos
    assert cmd.v_ff[2] < 0 and st == RUNNING  # the linear meet moves down the hole axis
    press = np.r_[0, 0, -p.meet_force, 0, 0, 0]
    _, st = meet.step(P.Obs(t + dt, x, press, 0.0))
    assert st == SUCCESS and mem.x_meet is not None  # eq. 5.11 trips as in the linear Meet


def test_pbvs_meet_falls_back_to_the_blind_meet_when_the_hole_is_not_visible():
    g = ac.connector_variants("iec")[0]
    p, mem = params_from_entry(connector_entry(g)), P.InsertionMemory()
    cfg = PbvsConfig(sensor="noisy", period=0.1, lost=3)
    meet = PbvsMeet(p, mem, _Scripted(g, None), cfg)
    x0 = np.r_[0, 0, 0.005, 0, 0, 0]
    meet.start(P.Obs(0.0, x0, np.zeros(6), -x0[2]))
    run = _kinematic(meet, x0, 0.0, 0.01, 40)
    assert meet.stage == "blind" and meet.sensor.images == cfg.lost
    assert "not visible" in mem.log[-1][2]
    assert np.allclose(run[cfg.lost * 10 - 11][1], x0)  # held still while no image came
    assert run[-1][2].v_ff[2] < 0  # the blind (linear) meet goes on


def test_noisy_sensor_is_unbiased_with_the_configured_spread_and_blind_outside_the_image():
    g = ac.connector_variants("dsub")[2]
    port = np.r_[0.006, 0.004, 0, 0, 0, math.radians(0.5)]
    b = make_bench(g, port)
    cfg = PbvsConfig(sensor="noisy", noise_pos=(2e-4, 2e-4, 5e-4), seed=3)
    s = NoisySensor(b, cfg)
    Ts = [s.measure() for _ in range(2000)]
    true = _marker_in_hole(g, port)
    d = np.array([T[:3, 3] - true[:3, 3] for T in Ts])
    # the camera looks down -z of the hole frame: its x, y, z are hole x, -y, -z
    np.testing.assert_allclose(d.mean(axis=0), 0, atol=4 * 5e-4 / math.sqrt(2000))
    np.testing.assert_allclose(d.std(axis=0), [2e-4, 2e-4, 5e-4], rtol=0.1)
    far = NoisySensor(make_bench(g, np.r_[0.2, 0, 0, 0, 0, 0]), cfg)
    assert far.measure() is None


def test_pbvs_meet_inserts_a_dsub_on_the_measurement_model():
    from bttamp.manipulation.skills.insertion_phases import SearchConfig
    from bttamp.manipulation.skills.insertion_trial import run_trial

    g = ac.connector_variants("dsub")[4]
    err = np.r_[0.011, -0.009, 0, 0.005, -0.004, math.radians(0.9)]
    r = run_trial(g, err, SearchConfig("edge"), pbvs=PbvsConfig(sensor="noisy"), timeout=30.0)
    assert r.inserted and r.removed, r.log
    ev = next(e for _, ph, e in r.log if "PBVS converged" in e)
    x, y = (float(v) * 1e-3 for v in ev.split(" x ")[1].split(" mm")[0].split(" y "))
    assert math.hypot(x - err[0], y - err[1]) < 0.5e-3  # the hole estimate
    assert r.time["Search"] - r.time["Meet"] < 1.5  # the edge search's check finds the hole


def test_insert_tree_takes_the_pbvs_meet_and_names_a_missing_sensor():
    node = T.insert_tree("edge", meet="PbvsMeet")
    built = bt.build(bt.parse_xml(bt.to_xml(node)), T.insertion_registry())
    assert [n.type for n in built.nodes][:2] == ["Sequence", "PbvsMeet"]
    with pytest.raises(ValueError, match="meet="):
        T.insert_tree(meet="Visual")
    g = ac.connector_variants("hdmi")[0]
    from bttamp.manipulation.skills.insertion_control import InsertionPlant

    plant = InsertionPlant(make_bench(g))
    tree = T.make_tree(node, plant, params_from_entry(connector_entry(g)), P.InsertionMemory())
    with pytest.raises(bt.TickError, match="sensor"):
        tree.tick(0.0)


@GL
def test_camera_sensor_estimates_the_hole_from_a_rendered_image():
    g = ac.connector_variants("iec")[6]
    port = np.r_[0.007, -0.005, 0, 0, 0, math.radians(-0.7)]
    b = make_bench(g, port, BenchConfig(marker=True))
    s = CameraSensor(b, PbvsConfig())
    T_hm = s.measure()
    s.close()
    assert T_hm is not None
    e = hole_from_marker(g, T_hm)
    assert np.linalg.norm(e[:2] - port[:2]) < 3e-4  # PnP of a 32 px marker at 0.115 m
    assert abs(e[3] - port[5]) < math.radians(0.3)
    assert abs(e[2] - mouth_height(g)) < 1e-3
