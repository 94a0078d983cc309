"""Sagittal switch timing (t1, t2) and eq. 3.3 lateral placement, against integration."""

import jax
import numpy as np
from scipy.integrate import solve_ivp

import bttamp.templates as T

OMEGA = float(np.sqrt(9.81 / 0.9))  # Cassie-like apex height 0.9 m

TOL = dict(method="DOP853", rtol=1e-12, atol=1e-13)


def _until(state, foot, event, t_end=10.0):
    event.terminal = True
    f = lambda _, s: [s[1], OMEGA**2 * (s[0] - foot)]
    sol = solve_ivp(f, (0, t_end), state, events=event, **TOL)
    return sol.t_events[0][0], sol.y_events[0][0]


def _flow(state, foot, t):
    f = lambda _, s: [s[1], OMEGA**2 * (s[0] - foot)]
    return solve_ivp(f, (0, t), state, **TOL).y[:, -1]


def test_switch_timing_matches_integration(rng):
    n = 6
    d0, v0 = rng.uniform(-0.04, 0.04, n), rng.uniform(0.35, 0.65, n)
    d1, v1 = rng.uniform(-0.04, 0.04, n), rng.uniform(0.35, 0.65, n)
    step = rng.uniform(0.25, 0.45, n)
    sw = jax.jit(T.sagittal_switch)(d0, v0, d1, v1, step, OMEGA)
    assert np.all(sw.feasible)
    for i in range(n):
        t1, s = _until([d0[i], v0[i]], 0.0, lambda _, s, x=sw.x[i]: s[0] - x)
        t2, s2 = _until(s, step[i], lambda _, s, x=step[i] + d1[i]: s[0] - x)
        np.testing.assert_allclose([sw.t1[i], sw.t2[i]], [t1, t2], rtol=1e-6)
        np.testing.assert_allclose([sw.v[i], v1[i]], [s[1], s2[1]], rtol=1e-6)
    # closed-form time (xi/eta ratio) agrees with the quadrature on every sample
    t_cf, _, _ = jax.jit(T.time_to_position)(d0, v0, sw.x, OMEGA)
    np.testing.assert_allclose(sw.t1, t_cf, rtol=1e-9)
    # infeasible: the target apex speed needs more energy than one step can give
    v1[0], step[0] = 1.5, 0.2
    bad = jax.jit(T.sagittal_switch)(d0, v0, d1, v1, step, OMEGA)
    assert not bool(bad.feasible[0]) and float(bad.t1[0]) == 0.0 and np.all(bad.feasible[1:])


def test_eq33_lateral_placement_reaches_the_intended_apex(rng):
    n = 5
    y_s, v_s = rng.uniform(-0.15, 0.15, n), rng.uniform(-0.4, 0.4, n)
    t2, v_apex = rng.uniform(0.15, 0.35, n), rng.uniform(-0.1, 0.1, n)
    foot = T.lateral_foot_placement(y_s, v_s, OMEGA, t2, v_apex)
    foot33 = T.lateral_foot_placement_eq33(y_s, v_s, OMEGA, t2)
    for i in range(n):
        # velocity-matched form: the lateral velocity is v_apex t2 after the switch
        np.testing.assert_allclose(_flow([y_s[i], v_s[i]], foot[i], t2[i])[1], v_apex[i], atol=1e-9)
        # eq. 3.3 as printed: the CoM is over the foot t2 after the switch
        y33 = _flow([y_s[i], v_s[i]], foot33[i], t2[i])[0]
        np.testing.assert_allclose(y33, foot33[i], atol=1e-9)


def test_lateral_match_under_the_sagittal_timing():
    gait = T.periodic_gait(OMEGA, 0.5, 0.3, 0.25)
    sw = T.sagittal_switch(0.0, 0.5, 0.0, 0.5, 0.3, OMEGA)
    np.testing.assert_allclose(sw.t1 + sw.t2, gait.step_time, rtol=1e-9)
    # right stance: CoM at +offset of the right foot, lateral apex (v = 0)
    m = T.lateral_match(gait.lateral_offset, 0.0, sw.t1, sw.t2, OMEGA)
    ref = _flow(_flow([gait.lateral_offset, 0.0], 0.0, float(sw.t1)), float(m.foot), float(sw.t2))
    np.testing.assert_allclose([m.delta_next + m.foot, m.v_next], [ref[0], ref[1]], atol=1e-9)
    np.testing.assert_allclose(m.v_next, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.foot, 0.25, rtol=1e-9)  # the periodic gait's width
    np.testing.assert_allclose(m.delta_next, -gait.lateral_offset, rtol=1e-9)
