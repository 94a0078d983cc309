"""Keyframes (definitions 3.3.2-3.3.3) and T_SE checked against integration of eq. 3.2."""

import jax
import jax.numpy as jnp
import numpy as np
from conftest import OMEGA
from scipy.integrate import solve_ivp

import bttamp.templates as T

CFG = T.TransitionConfig()
GAIT = T.periodic_gait(OMEGA, 0.5, CFG.step_lengths[1], CFG.step_widths[1])
SAG = T.sagittal_partition(OMEGA, 0.5, 0.05, 0.15)
LAT = T.lateral_partition(OMEGA, float(GAIT.lateral_offset), 0.03, 0.1)
TOL = dict(method="DOP853", rtol=1e-12, atol=1e-13)


@jax.jit
def _transitions(ks, acts, p_s, p_l):
    L, W = jnp.asarray(CFG.step_lengths), jnp.asarray(CFG.step_widths)
    f = lambda k, a, ps, pl: T.transition(SAG, LAT, L, W, k, a, ps, pl)
    return jax.vmap(f)(ks, acts, p_s, p_l)


@jax.jit
def _indices():
    n = 2 * SAG.n_cells * LAT.n_cells
    ks = T.keyframe_from_index(jnp.arange(n), SAG.n_cells, LAT.n_cells)
    acts = T.action_from_index(jnp.arange(12 * 12 * 9), 12, 12, 3, 3)
    back = T.keyframe_index(ks, SAG.n_cells, LAT.n_cells), T.action_index(acts, 12, 12, 3, 3)
    return ks, back, T.is_steady_state(ks, SAG, LAT)


@jax.jit
def _centres():
    return T.cell_centre(SAG, jnp.arange(SAG.n_cells)), T.cell_centre(LAT, jnp.arange(LAT.n_cells))


def test_indices_and_steady_state_keyframes():
    ks, (k_back, a_back), steady = _indices()
    np.testing.assert_array_equal(k_back, np.arange(2 * 144))
    np.testing.assert_array_equal(a_back, np.arange(12 * 12 * 9))
    # definition 3.3.3 by names: sagittal position 'z', lateral velocity 'zero'
    sag_pos = np.array(T.POSITION_NAMES)[np.asarray(ks.sagittal) // SAG.n_vel]
    lat_vel = np.array(T.VELOCITY_NAMES)[np.asarray(ks.lateral) % LAT.n_vel]
    expected = (sag_pos == "z") & (lat_vel == "zero")
    np.testing.assert_array_equal(steady, expected)
    assert expected.sum() == 4 * 3 * 2


def test_steady_walking_is_a_fixed_point_and_matches_integration(rng):
    kss = T.steady_state_keyframe(SAG, LAT, T.RIGHT)
    n = 6
    ks = T.Keyframe(
        jnp.asarray([kss.sagittal, *rng.integers(0, 12, n - 1)], jnp.int32),
        jnp.asarray([kss.lateral, *rng.integers(0, 12, n - 1)], jnp.int32),
        jnp.asarray([1, *rng.integers(0, 2, n - 1)], jnp.int32),
    )
    acts = T.Action(
        jnp.asarray([kss.sagittal, 5, 6, 7, 6, 2], jnp.int32),
        jnp.asarray([kss.lateral, *rng.integers(0, 12, n - 1)], jnp.int32),
        jnp.asarray([1, 1, 2, 2, 0, 1], jnp.int32),
        jnp.asarray([1, *rng.integers(0, 3, n - 1)], jnp.int32),
    )
    none = -jnp.ones(n, jnp.int32)
    tr = _transitions(ks, acts, none, none)
    # steady walking: the steady keyframe maps to itself with the other stance foot
    assert bool(tr.feasible[0]) and bool(tr.lateral_matches[0])
    assert (int(tr.next.sagittal[0]), int(tr.next.lateral[0])) == (kss.sagittal, kss.lateral)
    assert int(tr.next.stance[0]) == T.LEFT
    np.testing.assert_allclose(tr.width_for_target[0], CFG.step_widths[1], rtol=1e-7)
    # every feasible transition against direct integration of the two half steps
    (sd, sv), (ld, lv) = _centres()
    refs, cells = [], []
    for i in np.flatnonzero(np.asarray(tr.feasible)):
        s = 1.0 if int(ks.stance[i]) == T.RIGHT else -1.0
        l, w = CFG.step_lengths[int(acts.length[i])], CFG.step_widths[int(acts.width[i])]
        x0 = [sd[ks.sagittal[i]], sv[ks.sagittal[i]]]
        y0 = [s * ld[ks.lateral[i]], s * lv[ks.lateral[i]]]
        ev = lambda _, q, x=float(tr.x_switch[i]): q[0] - x
        ev.terminal = True
        one = lambda foot: lambda _, q: [q[1], OMEGA**2 * (q[0] - foot)]
        sol = solve_ivp(one(0.0), (0, 5), x0, events=ev, **TOL)
        np.testing.assert_allclose(sol.t_events[0][0], tr.t1[i], rtol=1e-6)
        ev2 = lambda _, q, x=l + float(sd[acts.sagittal[i]]): q[0] - x
        ev2.terminal = True
        sol2 = solve_ivp(one(l), (0, 5), sol.y_events[0][0], events=ev2, **TOL)
        np.testing.assert_allclose(sol2.t_events[0][0], tr.t2[i], rtol=1e-6)
        np.testing.assert_allclose(sol2.y_events[0][0][1], sv[acts.sagittal[i]], rtol=1e-6)
        y_s = solve_ivp(one(0.0), (0, float(tr.t1[i])), y0, **TOL).y[:, -1]
        y1 = solve_ivp(one(s * w), (0, float(tr.t2[i])), y_s, **TOL).y[:, -1]
        ref = [-s * (y1[0] - s * w), -s * y1[1]]  # next stance frame
        np.testing.assert_allclose([tr.lateral_delta[i], tr.lateral_v[i]], ref, atol=1e-7)
        assert int(tr.next.sagittal[i]) == int(acts.sagittal[i])
        refs.append(ref)
        cells.append(int(tr.next.lateral[i]))
    assert len(refs) >= 3
    np.testing.assert_array_equal(jax.jit(T.cell_of)(LAT, *np.array(refs).T), cells)
    # a perturbation is the same as starting from the perturbed cells
    p_s, p_l = jnp.full(n, 9, jnp.int32), jnp.full(n, 2, jnp.int32)
    tp = _transitions(ks, acts, p_s, p_l)
    kp = T.Keyframe(p_s, p_l, ks.stance)
    t0 = _transitions(kp, acts, none, none)
    for a, b in zip(jax.tree.leaves(tp), jax.tree.leaves(t0), strict=True):
        np.testing.assert_array_equal(a, b)


def test_transition_table_rows_match_single_transitions(rng):
    tab = T.transition_table(SAG, LAT, CFG)
    n_k, n_a = 2 * SAG.n_cells * LAT.n_cells, SAG.n_cells * LAT.n_cells * 9
    assert tab["next"].shape == (n_k, n_a)
    ki, ai = rng.integers(0, n_k, 6), rng.integers(0, n_a, 6)
    ks = T.keyframe_from_index(jnp.asarray(ki), SAG.n_cells, LAT.n_cells)
    acts = T.action_from_index(jnp.asarray(ai), SAG.n_cells, LAT.n_cells, 3, 3)
    none = -jnp.ones(6, jnp.int32)
    tr = _transitions(ks, acts, none, none)
    nxt = np.where(tr.feasible, T.keyframe_index(tr.next, SAG.n_cells, LAT.n_cells), -1)
    np.testing.assert_array_equal(np.asarray(tab["next"])[ki, ai], nxt)
    assert 0.2 < float(np.mean(tab["feasible"])) < 0.95  # both outcomes occur
