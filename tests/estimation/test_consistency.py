"""Monte Carlo NEES of the RIEKF on the synthetic trajectory, run as one vmap over trials."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import chi2

from bttamp.estimation import FilterNoise, RiekfInputs, riekf_init, riekf_run

from . import _synthetic as syn
from .conftest import STEPS

NOISE = FilterNoise(gyro=2e-3, accel=2e-2, gyro_bias=1e-4, accel_bias=1e-3, contact=0.02)
KIN_STD = 0.005  # m
TRIALS, DT = 32, 2.5e-3  # 3 s, 6 steps of each foot


@pytest.fixture(scope="module")
def monte_carlo():
    s = syn.generate(np.random.default_rng(7), TRIALS, STEPS, DT, NOISE, KIN_STD)
    inputs = RiekfInputs(**{k: jnp.asarray(v, jnp.float32) for k, v in s.inputs.items()})
    inputs = inputs._replace(contact=jnp.asarray(s.inputs["contact"]))
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    init = jax.vmap(lambda R, v, p: riekf_init(R, v, p, jnp.zeros(6), f32(s.P0)))
    states = init(f32(s.R0), f32(s.v0), f32(s.p0))
    run = jax.jit(jax.vmap(riekf_run, in_axes=(None, 0, 0)))
    _, traj = run(NOISE, states, inputs)
    return s, inputs, states, jax.tree.map(np.asarray, traj)


def test_nees_within_chi2_bounds(monte_carlo):
    """Average NEES of [phi, v, p, b^omega, b^a] (15 dof) over 32 trials: inside the two-sided 99%
    chi-squared band at >= 80% of the checked times, and its time mean inside that band.

    The checked times are not independent: yaw, xy position and most of the gyro bias are
    unobservable, so their errors keep the draw of the prior for the whole run, and the sample
    NEES of those axes is off by the same amount at every time (about 0.25 per axis at 32 trials).
    Measured here: time mean 13.2 at seed 7 (32 trials); 13.7, 15.8, 14.8 at seeds 7-9 with 64.
    An overconfident filter (a missing noise term, a wrong sign in H) lands far above the band.
    """
    s, _, _, traj = monte_carlo
    k = np.arange(40, STEPS, 20)  # every 50 ms after the first 0.1 s
    phi, rho = syn.invariant_error(
        traj.R[:, k].astype(float),
        traj.C[:, k, :2].astype(float),
        s.R[:, k],
        np.stack([s.v[:, k], s.p[:, k]], 2),
    )
    e = np.concatenate([phi, rho.reshape(*rho.shape[:2], 6), traj.bias[:, k] - s.bias[:, k]], -1)
    core = np.r_[0:9, 15:21]
    P = traj.P[:, k][..., core[:, None], core[None, :]].astype(float)
    nees = np.einsum("tki,tki->tk", e, np.linalg.solve(P, e[..., None])[..., 0])
    anees = nees.mean(0)
    lo, hi = chi2.ppf([0.005, 0.995], 15 * TRIALS) / TRIALS
    inside = (anees > lo) & (anees < hi)
    assert inside.mean() >= 0.8, (anees.round(1), lo, hi)
    assert lo < anees.mean() < hi, (anees.mean(), lo, hi)
    # The filter did work: roll/pitch error far below the 0.05 rad prior.
    assert np.sqrt(np.mean(phi[:, -10:, :2] ** 2)) < 0.01


def test_vmap_equals_single_trials(monte_carlo, run_jit):
    _, inputs, states, traj = monte_carlo
    for i in (0, TRIALS - 1):
        one = lambda x, i=i: x[i]
        final, _ = run_jit(NOISE, jax.tree.map(one, states), jax.tree.map(one, inputs))
        np.testing.assert_allclose(np.asarray(final.C), traj.C[i, -1], rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(np.asarray(final.P), traj.P[i, -1], rtol=1e-3, atol=1e-9)
        np.testing.assert_array_equal(np.asarray(final.active), traj.active[i, -1])
