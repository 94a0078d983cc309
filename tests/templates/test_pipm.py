"""PIPM closed forms (eq. 3.2) against scipy solve_ivp of the same ODE at tight tolerance."""

import jax
import numpy as np
from scipy.integrate import solve_ivp

import bttamp.templates as T

OMEGA = float(np.sqrt(9.81 / 0.9))  # Cassie-like apex height 0.9 m

TOL = dict(method="DOP853", rtol=1e-12, atol=1e-13)
flow_3d = jax.jit(T.pipm_flow_3d)


def _rhs(p_foot, omega, slope):
    def f(_, s):
        d = s[:2] - p_foot[:2]
        acc = np.array([omega**2 * d[0], omega**2 * d[1], slope * omega**2 * d[0]])  # eq. 3.2
        return np.concatenate([s[3:], acc])

    return f


def test_flow_3d_matches_integration(rng):
    n = 6
    foot = rng.uniform(-0.3, 0.3, (n, 3))
    slope, h = rng.uniform(-0.3, 0.3, n), rng.uniform(0.7, 1.1, n)
    omega = np.sqrt(9.81 / h)
    dx = rng.uniform(-0.2, 0.2, n)
    p0 = foot + np.stack([dx, rng.uniform(-0.15, 0.15, n), slope * dx + h], -1)  # on h_s
    v0 = rng.uniform(-0.8, 0.8, (n, 3))
    v0[:, 2] = slope * v0[:, 0]  # on the surface
    t = rng.uniform(0.05, 0.6, n)
    p, v = flow_3d(p0, v0, foot, omega, slope, t)
    for i in range(n):
        s0 = np.concatenate([p0[i], v0[i]])
        ref = solve_ivp(_rhs(foot[i], omega[i], slope[i]), (0, t[i]), s0, **TOL).y[:, -1]
        np.testing.assert_allclose(np.concatenate([p[i], v[i]]), ref, rtol=1e-6, atol=1e-9)
        # the CoM stays on the piecewise-linear surface h_s = a (x - p) + h_apex
        z_s = foot[i, 2] + slope[i] * (ref[0] - foot[i, 0]) + h[i]
        np.testing.assert_allclose(ref[2], z_s, atol=1e-9)


def _first_event(delta0, v0, t_end, event):
    event.terminal = True
    f = lambda _, s: [s[1], OMEGA**2 * s[0]]
    sol = solve_ivp(f, (0, t_end), [delta0, v0], events=event, **TOL)
    if sol.t_events[0].size == 0:
        return None
    return sol.t_events[0][0], sol.y_events[0][0]


def test_apexes_match_integration(rng):
    n = 8
    v0 = rng.uniform(0.2, 1.0, n)
    d0 = -rng.uniform(0.0, 0.9, n) * v0 / OMEGA  # behind the foot with E > 0
    dl = rng.uniform(0.05, 0.15, n)
    vl = -rng.uniform(0.0, 0.9, n) * OMEGA * dl  # toward the foot, turning before it (E < 0)
    sa = jax.jit(T.sagittal_apex)(d0, v0, OMEGA)
    la = jax.jit(T.lateral_apex)(dl, vl, OMEGA)
    assert np.all(sa.valid) and np.all(la.valid)
    for i in range(n):
        t, y = _first_event(d0[i], v0[i], 5.0, lambda _, s: s[0])
        np.testing.assert_allclose([sa.t[i], sa.v[i]], [t, y[1]], rtol=1e-6)
        t, y = _first_event(dl[i], vl[i], 5.0, lambda _, s: s[1])
        np.testing.assert_allclose([la.t[i], la.delta[i]], [t, y[0]], rtol=1e-6)
    assert not bool(T.sagittal_apex(0.1, 0.2, OMEGA).valid)  # moving away: the apex is past
    assert not bool(T.lateral_apex(-0.05, 0.5, OMEGA).valid)  # E > 0: never stops


def test_time_to_position_and_between_states(rng):
    n = 10
    d0, v0 = rng.uniform(-0.1, 0.1, n), rng.uniform(-0.8, 0.8, n)
    target = d0 + np.sign(v0) * rng.uniform(0.01, 0.2, n)
    d0[:3], v0[:3], target[:3] = 0.1, -0.1, [0.0, -0.05, 0.09]  # turns back at 0.0954 m
    t, v1, ok = jax.jit(T.time_to_position)(d0, v0, target, OMEGA)
    tb, okb = jax.jit(T.time_between_states)(d0, v0, target, v1, OMEGA)
    reached = 0
    for i in range(n):
        ev = _first_event(d0[i], v0[i], 10.0, lambda _, s, x=target[i]: s[0] - x)
        if ev is None:
            assert not ok[i] and np.isinf(t[i])
            continue
        reached += 1
        assert ok[i] and okb[i]
        np.testing.assert_allclose([t[i], v1[i], tb[i]], [ev[0], ev[1][1], ev[0]], rtol=1e-6)
    assert 0 < reached < n  # both branches were exercised
