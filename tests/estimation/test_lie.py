"""SE_K(3) maps against scipy's matrix exponential, group identities, behaviour near 0 and pi."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import logm

from bttamp.estimation import (
    sek3_adjoint,
    sek3_compose,
    sek3_exp,
    sek3_inverse,
    sek3_log,
    sek3_matrix,
    so3_exp,
    so3_log,
)

from ._np_riekf import expm, twist

sek3_exp = jax.jit(sek3_exp)
sek3_log = jax.jit(sek3_log)
ANGLES = [0.0, 1e-7, 1e-4, 0.05, 0.29, 0.31, 1.0, 2.5, np.pi - 1e-3]


def _xi(rng, angle, k=2):
    u = rng.normal(size=3)
    phi = u / np.linalg.norm(u) * angle
    return np.concatenate([phi, rng.normal(size=3 * (k + 2))])


@pytest.mark.parametrize("angle", ANGLES)
def test_exp_matches_scipy_expm(angle):
    xi = _xi(np.random.default_rng(1), angle)
    R, C = sek3_exp(jnp.asarray(xi, jnp.float32))
    ref = expm(twist(xi))  # 7x7 algebra element of SE_2(3)+2 contacts
    np.testing.assert_allclose(np.asarray(sek3_matrix(R, C)), ref, atol=3e-6)


@pytest.mark.parametrize("angle", ANGLES)
def test_log_inverts_exp(angle):
    xi = _xi(np.random.default_rng(2), angle)
    R, C = sek3_exp(jnp.asarray(xi, jnp.float32))
    back = np.asarray(sek3_log(R, C))
    tol = 2e-3 if angle > 3 else 2e-5  # J_l^-1 grows as cot(t/2) -> 0 near pi
    np.testing.assert_allclose(back, xi, atol=tol)
    # exp(log(X)) = X holds to float precision everywhere, near pi included.
    np.testing.assert_allclose(
        np.asarray(sek3_matrix(*sek3_exp(jnp.asarray(back)))),
        np.asarray(sek3_matrix(R, C)),
        atol=3e-6,
    )


def test_log_matches_scipy_logm():
    xi = _xi(np.random.default_rng(3), 1.3)
    X = expm(twist(xi))
    got = np.asarray(sek3_log(jnp.asarray(X[:3, :3]), jnp.asarray(X[:3, 3:].T)))
    L = logm(X).real
    ref = np.concatenate([[L[2, 1], L[0, 2], L[1, 0]], L[:3, 3:].T.reshape(-1)])
    np.testing.assert_allclose(got, ref, atol=1e-5)


def test_adjoint_identity():
    """X exp(xi) X^-1 = exp(Ad_X xi) for random X and xi."""
    rng = np.random.default_rng(4)
    X = sek3_exp(jnp.asarray(_xi(rng, 2.0), jnp.float32))
    xi = jnp.asarray(_xi(rng, 0.7), jnp.float32)
    lhs = sek3_compose(*sek3_compose(*X, *sek3_exp(xi)), *sek3_inverse(*X))
    rhs = sek3_exp(sek3_adjoint(*X) @ xi)
    np.testing.assert_allclose(
        np.asarray(sek3_matrix(*lhs)), np.asarray(sek3_matrix(*rhs)), atol=2e-5
    )


def test_gradients_finite_at_zero():
    g1 = jax.jit(jax.grad(lambda p: jnp.sum(so3_exp(p) * jnp.arange(9.0).reshape(3, 3))))(
        jnp.zeros(3)
    )
    g2 = jax.jit(jax.jacfwd(lambda p: so3_log(so3_exp(p))))(jnp.zeros(3))
    g3 = jax.jit(jax.grad(lambda x: jnp.sum(sek3_matrix(*sek3_exp(x)))))(jnp.zeros(15))
    assert np.isfinite(np.asarray(g1)).all() and np.isfinite(np.asarray(g3)).all()
    np.testing.assert_allclose(np.asarray(g2), np.eye(3), atol=1e-6)  # d log(exp(p))/dp = I
    # d Exp(p)/dp at 0 is the generator: grad of <W, Exp(p)> = (W32-W23, W13-W31, W21-W12).
    np.testing.assert_allclose(np.asarray(g1), [7 - 5, 2 - 6, 3 - 1], atol=1e-6)
