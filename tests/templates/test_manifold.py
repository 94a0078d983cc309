"""Tangent/cotangent manifolds and the Riemannian distance (§3.3.5) against independent checks."""

import jax
import numpy as np
from scipy.integrate import quad, solve_ivp

import bttamp.templates as T

OMEGA = float(np.sqrt(9.81 / 0.9))  # Cassie-like apex height 0.9 m


def test_tangent_label_is_invariant_and_cotangent_is_orthogonal(rng):
    f = lambda _, s: [s[1], OMEGA**2 * s[0]]
    sol = solve_ivp(f, (0, 0.6), [-0.05, 0.45], method="DOP853", rtol=1e-12, atol=1e-13)
    sig = np.asarray(T.tangent_manifold(sol.y[0], sol.y[1], OMEGA))
    np.testing.assert_allclose(sig, sig[0], rtol=1e-9)
    # orthogonality in the scaled plane (b = omega delta, a = v): grad sigma . grad zeta = 0
    grads = jax.jit(
        jax.vmap(
            lambda d, v: (
                jax.grad(T.tangent_manifold, argnums=(0, 1))(d, v, OMEGA),
                jax.grad(T.cotangent_manifold, argnums=(0, 1))(d, v, OMEGA),
            )
        )
    )
    (sd, sv), (zd, zv) = grads(*rng.uniform(-0.3, 0.8, (2, 6)))
    np.testing.assert_allclose(sd * zd / OMEGA**2 + sv * zv, 0.0, atol=1e-12)


def test_distance_is_cotangent_arc_length(rng):
    v_n = 0.5
    d, v = rng.uniform(-0.1, 0.1, 6), rng.uniform(0.25, 0.9, 6)
    dist = jax.jit(T.riemannian_distance, static_argnums=5)
    got = dist(d, v, OMEGA, 0.0, v_n, T.SAGITTAL)
    for i in range(6):
        a, b = v[i], OMEGA * d[i]
        c = a * b
        # the cotangent curve a b = C, from the state to where it meets a^2 - b^2 = v_n^2
        a_end = np.sqrt(0.5 * (v_n**2 + np.sqrt(v_n**4 + 4 * c**2)))
        ref, _ = quad(lambda x, c=c: np.sqrt(1 + (c / x**2) ** 2), min(a, a_end), max(a, a_end))
        ref *= np.sign(a**2 - b**2 - v_n**2)
        np.testing.assert_allclose(got[i], ref, rtol=1e-6, atol=1e-12)
    on_foot = dist(np.zeros(2), np.array([v_n, 0.8]), OMEGA, 0.0, v_n, T.SAGITTAL)
    # on the foot line (C = 0) the distance is the difference of apex speeds
    np.testing.assert_allclose(on_foot, [0.0, 0.3], atol=1e-12)
    # lateral: the nominal lateral apex (offset, v = 0) is at distance 0; a wider apex is positive
    lat = dist(np.array([0.1, 0.12]), np.zeros(2), OMEGA, 0.1, 0.0, T.LATERAL)
    np.testing.assert_allclose(lat, [0.0, OMEGA * 0.02], atol=1e-12)
