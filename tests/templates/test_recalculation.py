"""Eq. 3.4 position-guard recalculation, checked by integrating through the contact switch."""

import jax
import numpy as np
from scipy.integrate import solve_ivp

import bttamp.templates as T

OMEGA = float(np.sqrt(9.81 / 0.9))  # Cassie-like apex height 0.9 m

TOL = dict(method="DOP853", rtol=1e-12, atol=1e-13)
recalc = jax.jit(T.recalculate_apex)


def _reach(delta0, v0, foot, x_event, t_end=10.0):
    """Integrate eq. 3.2 about `foot` until the CoM reaches x_event; None if never."""
    ev = lambda _, s: s[0] - x_event
    ev.terminal = True
    f = lambda _, s: [s[1], OMEGA**2 * (s[0] - foot)]
    sol = solve_ivp(f, (0, t_end), [delta0, v0], events=ev, **TOL)
    return (sol.t_events[0][0], sol.y_events[0][0]) if sol.t_events[0].size else None


def test_next_apex_lies_on_the_new_manifold(rng):
    n, step, guard = 8, 0.3, 0.15
    d = rng.uniform(-0.08, 0.08, n)
    v = rng.uniform(0.35, 0.9, n)  # pushed sagittal velocity
    r = recalc(d, v, guard, step, OMEGA)
    assert np.all(r.code == T.RECOVERABLE)
    for i in range(n):
        t_s, s_s = _reach(d[i], v[i], 0.0, guard)  # current foot at 0 until the guard
        t_a, s_a = _reach(s_s[0], s_s[1], step, step)  # next foot until the CoM is over it
        np.testing.assert_allclose([r.t_switch[i], r.v_switch[i]], [t_s, s_s[1]], rtol=1e-6)
        np.testing.assert_allclose(r.v_apex[i], s_a[1], rtol=1e-6)
        # the integrated state after the switch lies on the manifold sigma' of eq. 3.4
        e = s_s[1] ** 2 - OMEGA**2 * (s_s[0] - step) ** 2
        np.testing.assert_allclose(r.v_apex[i] ** 2, e, rtol=1e-6)


def test_root_choice_and_unrecoverable_codes():
    # both roots of eq. 3.4: E and omega^2 delta^2; the '+' root is E only near the apex
    delta, v = np.array([-0.02, -0.2]), np.array([0.5, 0.8])
    sigma = np.asarray(T.manifold_product_form(delta, v, OMEGA))
    e = v**2 - (OMEGA * delta) ** 2
    eq34 = jax.jit(T.apex_speed_eq34)
    plus, _ = eq34(v, sigma, OMEGA, np.ones(2))
    minus, _ = eq34(v, sigma, OMEGA, -np.ones(2))
    roots = np.sort(np.stack([plus**2, minus**2]), axis=0)
    np.testing.assert_allclose(roots, np.sort(np.stack([e, (OMEGA * delta) ** 2]), axis=0))
    chosen, code = eq34(v, sigma, OMEGA, np.asarray(T.eq34_root(delta, v, OMEGA)))
    assert np.all(code == T.RECOVERABLE) and np.allclose(chosen**2, e)  # '+' then '-' root
    # a prescribed manifold out of reach: negative discriminant, flagged, finite, zero speed
    speed, code = eq34(np.array([0.3, 0.3]), np.array([1.0, 1.0]), OMEGA, np.ones(2))
    assert np.all(code == T.NEGATIVE_DISCRIMINANT) and np.all(np.asarray(speed) == 0.0)
    # pushed backward: turns back before the guard
    r = recalc(np.array([0.0, 0.1]), np.array([-0.2, 0.2]), 0.15, 0.3, OMEGA)
    assert int(r.code[0]) == T.SWITCH_NOT_REACHED and _reach(0.0, -0.2, 0.0, 0.15) is None
    # reaches the guard too slowly to pass over the next foot (E' < 0 about the next foot)
    assert int(r.code[1]) == T.APEX_NOT_REACHED
    ts, ss = _reach(0.1, 0.2, 0.0, 0.15)
    assert _reach(ss[0], ss[1], 0.3, 0.3) is None
    assert np.all(np.isfinite(np.asarray(r.v_apex))) and np.all(np.asarray(r.v_apex)[:2] == 0.0)
