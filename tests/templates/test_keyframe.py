"""Keyframes (definitions 3.3.2-3.3.3) and T_SE checked against integration of eq. 3.2."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import bttamp.templates as T

OMEGA = float(np.sqrt(9.81 / 0.9))  # Cassie-like apex height 0.9 m

CFG = T.TransitionConfig()
GAIT = T.periodic_gait(OMEGA, 0.5, CFG.step_lengths[1], CFG.step_widths[1])
SAG = T.sagittal_partition(OMEGA, 0.5, 0.05, 0.15)
LAT = T.lateral_partition(OMEGA, float(GAIT.lateral_offset), 0.03, 0.1)
TOL = dict(method="DOP853", rtol=1e-12, atol=1e-13)


@functools.partial(jax.jit, static_argnums=4)
def _transitions(ks, acts, p_s, p_l, mode="width"):
    L, W = jnp.asarray(CFG.step_lengths), jnp.asarray(CFG.step_widths)
    f = lambda k, a, ps, pl: T.transition(SAG, LAT, L, W, k, a, ps, pl, lateral_mode=mode)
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


@functools.cache
def _table():
    return {k: np.asarray(v) for k, v in T.transition_table(SAG, LAT, CFG).items()}


def _pick(rng, n):
    """Steady keyframe + steady action first, then random (keyframe, action) pairs."""
    kss = T.steady_state_keyframe(SAG, LAT, T.RIGHT)
    a_ss = T.Action(kss.sagittal, kss.lateral, jnp.int32(1), jnp.int32(1))
    ki = [int(T.keyframe_index(kss, SAG.n_cells, LAT.n_cells)), *rng.integers(0, 288, n - 1)]
    ai = [int(T.action_index(a_ss, 12, 12, 3, 3)), *rng.integers(0, 1296, n - 1)]
    return kss, np.array(ki), np.array(ai)


def test_steady_walking_is_a_fixed_point_and_matches_integration(rng):
    tab = _table()
    assert tab["next"].shape == (288, 1296)
    assert 0.2 < tab["feasible"].mean() < 0.95  # both outcomes occur
    kss, ki, ai = _pick(rng, 40)
    # steady walking: the steady keyframe maps to itself with the other stance foot
    k_next = T.keyframe_from_index(tab["next"][ki[0], ai[0]], 12, 12)
    assert (int(k_next.sagittal), int(k_next.lateral)) == (kss.sagittal, kss.lateral)
    assert int(k_next.stance) == T.LEFT and tab["lateral_matches"][ki[0], ai[0]]
    np.testing.assert_allclose(tab["width_for_target"][ki[0], ai[0]], CFG.step_widths[1], 1e-7)
    # feasible table entries against direct integration of the two half steps
    (sd, sv), (ld, lv) = _centres()
    ks = T.keyframe_from_index(ki, 12, 12)
    acts = T.action_from_index(ai, 12, 12, 3, 3)
    refs, cells = [], []
    for i in np.flatnonzero(tab["feasible"][ki, ai])[:6]:
        e = {name: tab[name][ki[i], ai[i]] for name in tab}
        s = 1.0 if int(ks.stance[i]) == T.RIGHT else -1.0
        l, w = CFG.step_lengths[int(acts.length[i])], CFG.step_widths[int(acts.width[i])]
        one = lambda foot: lambda _, q: [q[1], OMEGA**2 * (q[0] - foot)]
        ev = lambda _, q, x=float(e["x_switch"]): q[0] - x
        ev.terminal = True
        sol = solve_ivp(
            one(0.0), (0, 5), [sd[ks.sagittal[i]], sv[ks.sagittal[i]]], events=ev, **TOL
        )
        np.testing.assert_allclose(sol.t_events[0][0], e["t1"], rtol=1e-6)
        ev2 = lambda _, q, x=l + float(sd[acts.sagittal[i]]): q[0] - x
        ev2.terminal = True
        sol2 = solve_ivp(one(l), (0, 5), sol.y_events[0][0], events=ev2, **TOL)
        np.testing.assert_allclose(sol2.t_events[0][0], e["t2"], rtol=1e-6)
        np.testing.assert_allclose(sol2.y_events[0][0][1], sv[acts.sagittal[i]], rtol=1e-6)
        y0 = [s * ld[ks.lateral[i]], s * lv[ks.lateral[i]]]
        y_s = solve_ivp(one(0.0), (0, float(e["t1"])), y0, **TOL).y[:, -1]
        y1 = solve_ivp(one(s * w), (0, float(e["t2"])), y_s, **TOL).y[:, -1]
        ref = [-s * (y1[0] - s * w), -s * y1[1]]  # next stance frame
        np.testing.assert_allclose([e["lateral_delta"], e["lateral_v"]], ref, atol=1e-7)
        assert int(T.keyframe_from_index(e["next"], 12, 12).sagittal) == int(acts.sagittal[i])
        refs.append(ref)
        cells.append(int(T.keyframe_from_index(e["next"], 12, 12).lateral))
    assert len(refs) >= 3
    np.testing.assert_array_equal(jax.jit(T.cell_of)(LAT, *np.array(refs).T), cells)


def test_eq33_mode_and_perturbations(rng):
    kss, ki, ai = _pick(rng, 8)
    ks = T.keyframe_from_index(jnp.asarray(ki), 12, 12)
    acts = T.action_from_index(jnp.asarray(ai), 12, 12, 3, 3)
    # rows 0-3 unperturbed, rows 4-7 the same pairs perturbed to cells (9, 2)
    ks2 = jax.tree.map(lambda x: jnp.concatenate([x[:4], x[:4]]), ks)
    acts2 = jax.tree.map(lambda x: jnp.concatenate([x[:4], x[:4]]), acts)
    p_s = jnp.asarray([-1] * 4 + [9] * 4, jnp.int32)
    p_l = jnp.asarray([-1] * 4 + [2] * 4, jnp.int32)
    te = _transitions(ks2, acts2, p_s, p_l, "eq33")
    _, (_, lv) = _centres()
    # eq. 3.3: the foot is placed so that the next apex has the target's lateral velocity
    feas = np.asarray(te.feasible)
    np.testing.assert_allclose(np.asarray(te.lateral_v)[feas], lv[acts2.lateral][feas], atol=1e-9)
    assert bool(te.width_matches[0]) and int(te.next.lateral[0]) == int(kss.lateral)
    # a perturbation is the same as starting from the perturbed cells
    kp = T.Keyframe(jnp.full(4, 9, jnp.int32), jnp.full(4, 2, jnp.int32), ks2.stance[4:])
    none = -jnp.ones(8, jnp.int32)
    t0 = _transitions(
        jax.tree.map(lambda a, b: jnp.concatenate([a, b]), kp, kp), acts2, none, none, "eq33"
    )
    for a, b in zip(jax.tree.leaves(te), jax.tree.leaves(t0), strict=True):
        np.testing.assert_array_equal(np.asarray(a)[4:], np.asarray(b)[4:])
    with np.testing.assert_raises(ValueError):
        T.TransitionConfig(lateral_mode="exact")
