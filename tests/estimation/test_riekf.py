"""The JAX RIEKF against a float64 NumPy reference, the log-linear property and contact bookkeeping."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bttamp.estimation import (
    GRAVITY,
    FilterNoise,
    RiekfInputs,
    riekf_augment,
    riekf_init,
    riekf_marginalize,
    riekf_propagate,
    sek3_exp,
    skew,
)

from . import _synthetic as syn
from ._np_riekf import NumpyRiekf
from .conftest import STEPS

NOISE = FilterNoise(gyro=2e-3, accel=2e-2, gyro_bias=1e-4, accel_bias=1e-3, contact=0.02)
KIN_STD = 0.005  # m


def _fast_schedule(t):
    return syn.contact_schedule(t, period=0.2, overlap=0.04)


def _inputs(s, trial, dtype=jnp.float32):
    return RiekfInputs(**{k: jnp.asarray(v[trial], dtype) for k, v in s.inputs.items()})._replace(
        contact=jnp.asarray(s.inputs["contact"][trial])
    )


def _init(s, trial, dtype=jnp.float32):
    a = lambda x: jnp.asarray(x, dtype)
    return riekf_init(a(s.R0[trial]), a(s.v0[trial]), a(s.p0[trial]), a(np.zeros(6)), a(s.P0))


def _reference(s, trial, steps):
    ref = NumpyRiekf(s.R0[trial], s.v0[trial], s.p0[trial], np.zeros(6), s.P0, NOISE)
    inp = {k: v[trial] for k, v in s.inputs.items()}
    for k in range(steps):
        ref.step(
            *(inp[key][k] for key in RiekfInputs._fields[:3]),
            inp["contact"][k],
            inp["foot_pos"][k],
            inp["foot_rot"][k],
            inp["foot_cov"][k],
        )
        yield ref


@pytest.mark.parametrize("x64", [True, False])
def test_agrees_with_numpy_reference_step_by_step(run_jit, x64):
    """1.5 s at 1.25 ms with 29 contact switches (float64: 1e-9, float32: 2e-3 relative)."""
    steps = STEPS
    s = syn.generate(
        np.random.default_rng(0), 1, steps, 1.25e-3, NOISE, KIN_STD, schedule=_fast_schedule
    )
    assert np.abs(np.diff(s.inputs["contact"][0].astype(int), axis=0)).sum() == 29
    dtype = jnp.float64 if x64 else jnp.float32
    with jax.enable_x64(x64):
        _, traj = run_jit(NOISE, _init(s, 0, dtype), _inputs(s, 0, dtype))
        traj = jax.tree.map(np.asarray, traj)
    rtol = 1e-9 if x64 else 2e-3
    for k, ref in enumerate(_reference(s, 0, steps)):
        np.testing.assert_array_equal(traj.active[k], [sl in ref.slots for sl in range(2)])
        np.testing.assert_allclose(traj.R[k], ref.X[:3, :3], atol=rtol)
        np.testing.assert_allclose(traj.C[k, 0], ref.X[:3, 3], atol=rtol * 10)
        np.testing.assert_allclose(traj.C[k, 1], ref.X[:3, 4], atol=rtol * 10)
        d = ref.slot_d(2)
        on = traj.active[k]
        np.testing.assert_allclose(traj.C[k, 2:][on], d[on], atol=rtol * 10)
        np.testing.assert_allclose(traj.bias[k], ref.bias, atol=rtol * 10)
        Pr = ref.slot_P(2)
        scale = np.sqrt(np.outer(np.diag(Pr), np.diag(Pr)))
        np.testing.assert_array_less(np.abs(traj.P[k] - Pr) / scale, 10 * rtol, err_msg=f"step {k}")


def test_log_linear_error_dynamics(run_jit):
    """Noise-free, no bias error: log(X_bar X^-1) follows xi_t = expm(A t) xi_0 exactly, even for a
    large initial error (0.8 rad, 0.5 m/s, 0.3 m), with A the bias-free block of eq. 4.22."""
    steps, dt = STEPS + 1, 1e-3
    quiet = NOISE._replace(gyro=0.0, accel=0.0, gyro_bias=0.0, accel_bias=0.0, contact=0.0)
    s = syn.generate(np.random.default_rng(1), 1, steps, dt, quiet, 0.0)
    inp = _inputs(s, 0)._replace(contact=jnp.zeros((steps, 2), bool))
    xi0 = np.array([0.5, -0.4, 0.45, 0.3, -0.2, 0.35, 0.1, 0.2, -0.15])
    # Start truth and estimate at the truth after the first sample; run the remaining STEPS.
    R0, v0, p0 = (jnp.asarray(x[0, 0], jnp.float32) for x in (s.R, s.v, s.p))
    dR, dC = sek3_exp(jnp.asarray(np.r_[xi0, 0, 0, 0], jnp.float32))
    est0 = riekf_init(dR @ R0, dR @ v0 + dC[0], dR @ p0 + dC[1], jnp.zeros(6), jnp.eye(15) * 1e-4)
    tru0 = riekf_init(R0, v0, p0, jnp.zeros(6), jnp.eye(15) * 1e-4)
    rest = jax.tree.map(lambda x: x[1:], inp)
    _, est = run_jit(NOISE, est0, rest)
    _, tru = run_jit(NOISE, tru0, rest)
    phi, rho = syn.invariant_error(
        np.asarray(est.R, float),
        np.asarray(est.C[:, :2], float),
        np.asarray(tru.R, float),
        np.asarray(tru.C[:, :2], float),
    )
    t = np.arange(1, steps)[:, None] * dt
    gphi = np.asarray(skew(jnp.asarray(GRAVITY)), float) @ xi0[:3]
    np.testing.assert_allclose(phi, np.broadcast_to(xi0[:3], phi.shape), atol=5e-5)
    np.testing.assert_allclose(rho[:, 0], xi0[3:6] + t * gphi, atol=5e-4)
    np.testing.assert_allclose(rho[:, 1], xi0[6:9] + t * xi0[3:6] + t**2 / 2 * gphi, atol=1e-3)
    assert np.abs(rho[-1, 1] - xi0[6:9]).max() > 0.5  # the error did evolve (gravity coupling)


def _random_state(rng):
    A = rng.normal(size=(21, 21))
    P = A @ A.T / 21 + 1e-3 * np.eye(21)
    R = np.asarray(syn.Rotation.from_rotvec(rng.normal(size=3)).as_matrix())
    s = riekf_init(
        jnp.asarray(R, jnp.float32),
        jnp.zeros(3),
        jnp.zeros(3),
        jnp.zeros(6),
        jnp.asarray(P[np.r_[0:9, 15:21]][:, np.r_[0:9, 15:21]], jnp.float32),
    )
    return s


def test_contact_add_remove_keep_P_spd(run_jit):
    """Random contact flags at every sample (toggling as often as possible) for 1.2 s."""
    rng = np.random.default_rng(2)
    steps = STEPS
    s = syn.generate(rng, 1, steps, 1e-3, NOISE, KIN_STD, schedule=_fast_schedule)
    flags = rng.random((steps, 2)) < 0.5
    inp = _inputs(s, 0)._replace(contact=jnp.asarray(flags))
    _, traj = run_jit(NOISE, _init(s, 0), inp)
    P = np.asarray(traj.P, float)
    np.testing.assert_allclose(P, np.swapaxes(P, -1, -2), atol=0)
    assert np.linalg.eigvalsh(P).min() > 0
    np.testing.assert_array_equal(np.asarray(traj.active), flags)


def test_augment_then_marginalize_is_exact():
    """Adding a contact leaves the rest of P unchanged, its block is P_pp + R J Cov J^T R^T,
    and removing it returns the original P."""
    s = _random_state(np.random.default_rng(3))
    cov = jnp.asarray(np.diag([1e-4, 2e-4, 3e-4]), jnp.float32)
    inp = RiekfInputs(
        jnp.float32(1e-3),
        jnp.zeros(3),
        jnp.zeros(3),
        jnp.ones(2, bool),
        jnp.asarray([[0.0, 0.1, -0.8], [0.0, -0.1, -0.8]], jnp.float32),
        jnp.tile(jnp.eye(3), (2, 1, 1)),
        jnp.stack([cov, cov]),
    )
    s1 = riekf_augment(s, inp, jnp.array([False, True]))
    P0, P1 = np.asarray(s.P), np.asarray(s1.P)
    keep = np.r_[0:12, 15:21]
    np.testing.assert_allclose(P1[np.ix_(keep, keep)], P0[np.ix_(keep, keep)], atol=1e-7)
    R = np.asarray(s.R)
    np.testing.assert_allclose(
        P1[12:15, 12:15], P0[6:9, 6:9] + R @ np.asarray(cov) @ R.T, atol=1e-6
    )
    np.testing.assert_allclose(P1[12:15, :9], P0[6:9, :9], atol=1e-7)
    np.testing.assert_allclose(
        np.asarray(s1.C[3]), np.asarray(s.C[1] + s.R @ inp.foot_pos[1]), atol=1e-7
    )
    s2 = riekf_marginalize(s1, jnp.array([False, True]))
    np.testing.assert_allclose(np.asarray(s2.P), P0, atol=1e-7)
    assert not bool(s2.active[1])


def test_propagate_matches_closed_form_free_fall():
    """Zero rate, zero specific force: v += g dt, p += v dt + g dt^2 / 2, R unchanged."""
    s = riekf_init(jnp.eye(3), jnp.array([1.0, 0.0, 2.0]), jnp.zeros(3), jnp.zeros(6), jnp.eye(15))
    inp = RiekfInputs(
        jnp.float32(0.1),
        jnp.zeros(3),
        jnp.zeros(3),
        jnp.zeros(2, bool),
        jnp.zeros((2, 3)),
        jnp.tile(jnp.eye(3), (2, 1, 1)),
        jnp.zeros((2, 3, 3)),
    )
    s1 = riekf_propagate(NOISE, s, inp)
    np.testing.assert_allclose(np.asarray(s1.C[0]), [1.0, 0.0, 2.0 - 0.981], atol=1e-6)
    np.testing.assert_allclose(np.asarray(s1.C[1]), [0.1, 0.0, 0.2 - 0.04905], atol=1e-6)
    np.testing.assert_allclose(np.asarray(s1.R), np.eye(3), atol=0)
