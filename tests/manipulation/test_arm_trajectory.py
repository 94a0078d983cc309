"""Trajectory generation: scalings against their closed forms and numerical derivatives/integrals,
limit-respecting durations, SE(3) lines and re-anchoring (Replay Move)."""

import math

import numpy as np
import pytest

from bttamp.manipulation import (
    cartesian_path,
    joint_trajectory,
    quintic,
    quintic_duration,
    reanchor,
    trapezoid,
    trapezoid_duration,
)
from bttamp.manipulation._trajectory import so3_exp, so3_log


def _rot(rng):
    return so3_exp(rng.normal(size=3))


def test_quintic_derivatives_match_finite_differences_and_closed_form_peaks():
    T = 1.7
    t = np.linspace(0, T, 20001)
    s, ds, dds = quintic(t, T)
    assert s[0] == 0 and abs(s[-1] - 1) < 1e-12 and ds[0] == ds[-1] == 0
    np.testing.assert_allclose(np.gradient(s, t), ds, atol=1e-6)
    np.testing.assert_allclose(np.gradient(ds, t)[1:-1], dds[1:-1], atol=1e-4)  # central
    assert abs(ds.max() - 15 / (8 * T)) < 1e-6
    assert abs(np.abs(dds).max() - 10 / (math.sqrt(3) * T**2)) < 1e-5


@pytest.mark.parametrize("v,a", [(0.5, 2.0), (3.0, 2.0)])  # cruise phase; triangle
def test_trapezoid_integrates_to_one_within_its_limits(v, a):
    T = trapezoid_duration(v, a)
    t = np.linspace(0, T, 40001)
    s, ds, dds = trapezoid(t, v, a)
    integral = np.concatenate([[0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(t))])
    np.testing.assert_allclose(integral, s, atol=1e-7)  # s is the integral of s'
    assert abs(s[-1] - 1) < 1e-12
    assert ds.max() <= min(v, math.sqrt(a)) + 1e-12 and np.abs(dds).max() <= a
    if v * v < a:  # cruises at v: T = 1/v + v/a
        assert abs(ds.max() - v) < 1e-12 and abs(T - (1 / v + v / a)) < 1e-12


@pytest.mark.parametrize("profile", ["trapezoid", "quintic"])
def test_joint_trajectory_is_synchronised_and_respects_per_joint_limits(profile):
    rng = np.random.default_rng(0)
    q0, q1 = rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)
    v_max, a_max = np.array([1.0, 1.0, 0.5, 2, 2, 2]), np.array([2.0, 2, 1, 4, 4, 4])
    tr = joint_trajectory(q0, q1, v_max, a_max, profile)
    t = np.linspace(0, tr.duration, 20001)
    q, qd, qdd = tr.sample(t)
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    np.testing.assert_allclose(q[-1], q1, atol=1e-9)
    # a straight line in joint space: q(t) - q0 is parallel to q1 - q0 at every t
    dq = q1 - q0
    resid = (q - q0) - np.outer((q - q0) @ dq / (dq @ dq), dq)
    assert np.abs(resid).max() < 1e-9
    ratio_v = np.abs(qd).max(axis=0) / v_max
    ratio_a = np.abs(qdd).max(axis=0) / a_max
    assert ratio_v.max() <= 1 + 1e-6 and ratio_a.max() <= 1 + 1e-3
    assert max(ratio_v.max(), ratio_a.max()) > 0.99  # the fastest such segment: a limit binds
    np.testing.assert_allclose(np.gradient(q, t, axis=0), qd, atol=2e-3)


def test_quintic_duration_is_the_shortest_within_limits():
    T = quintic_duration([0.3, 1.0], [0.2, 5.0], [10.0, 10.0])
    assert abs(T - 15 / 8 * 0.3 / 0.2) < 1e-12  # the first axis' speed binds


def test_so3_log_inverts_exp_including_near_pi():
    rng = np.random.default_rng(1)
    for w in [*rng.normal(size=(20, 3)), np.array([0, 0, math.pi - 1e-8]), np.zeros(3)]:
        w = w if np.linalg.norm(w) <= math.pi else w / np.linalg.norm(w) * 3.0
        np.testing.assert_allclose(so3_exp(so3_log(so3_exp(w))), so3_exp(w), atol=1e-7)


def _T(R, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def test_cartesian_path_is_a_straight_line_and_a_geodesic_within_limits():
    rng = np.random.default_rng(2)
    T0, T1 = _T(_rot(rng), [0.4, 0.1, 0.3]), _T(_rot(rng), [0.6, -0.2, 0.5])
    v, w = 0.25, 1.0
    path = cartesian_path(T0, T1, v, w, 1.0, 4.0, dt=0.002)
    P = path.poses
    np.testing.assert_allclose(P[0], T0, atol=1e-12)
    np.testing.assert_allclose(P[-1], T1, atol=1e-9)
    d = T1[:3, 3] - T0[:3, 3]
    off = (P[:, :3, 3] - T0[:3, 3]) - np.outer((P[:, :3, 3] - T0[:3, 3]) @ d / (d @ d), d)
    assert np.abs(off).max() < 1e-12
    axis = so3_log(T0[:3, :3].T @ T1[:3, :3])
    for Ti in P[1:-1]:  # every rotation is about the one axis (a geodesic)
        wi = so3_log(T0[:3, :3].T @ Ti[:3, :3])
        assert np.linalg.norm(np.cross(wi, axis)) < 1e-8
    speed = np.linalg.norm(np.diff(P[:, :3, 3], axis=0), axis=1) / np.diff(path.times)
    assert speed.max() <= v * 1.001


def test_reanchor_hits_the_new_start_and_end_and_a_rigid_shift_keeps_the_shape():
    rng = np.random.default_rng(3)
    rec = cartesian_path(_T(np.eye(3), [0, 0, 0.2]), _T(_rot(rng), [0.1, -0.1, 0.3]),
                         0.2, 1.0, 0.8, 4.0)  # fmt: skip
    S, E = _T(_rot(rng), [0.5, 0.2, 0.3]), _T(_rot(rng), [0.4, -0.3, 0.6])
    new = reanchor(rec, S, E)
    np.testing.assert_allclose(new.poses[0], S, atol=1e-9)
    np.testing.assert_allclose(new.poses[-1], E, atol=1e-9)
    np.testing.assert_allclose(new.times, rec.times)
    shifted = reanchor(rec, S)  # start only: the recording moved rigidly
    D = S @ np.linalg.inv(rec.poses[0])
    for Ti, Ni in zip(rec.poses, shifted.poses, strict=True):
        np.testing.assert_allclose(Ni, D @ Ti, atol=1e-9)
    # relative motion between consecutive samples is unchanged by a rigid shift (left action)
    a = np.linalg.inv(rec.poses[3]) @ rec.poses[4]
    b = np.linalg.inv(shifted.poses[3]) @ shifted.poses[4]
    np.testing.assert_allclose(a, b, atol=1e-9)
