"""Collocation tables: convergence order against closed-form ODE solutions (diffrax-style)."""

import numpy as np
import pytest
from scipy.optimize import root

from bttamp.trajopt import (
    HERMITE_SIMPSON,
    TRAPEZOIDAL,
    collocation_defects,
    hermite_interpolate,
    mesh_size,
    mesh_times,
    quadrature_weights,
)

OMEGA = 2.0


def _oscillator(x, t):  # x'' = -omega^2 x  ->  x = cos(omega t), x' = -omega sin(omega t)
    return np.stack([x[:, 1], -(OMEGA**2) * x[:, 0]], axis=1)


def _oscillator_exact(t):
    return np.array([np.cos(OMEGA * t), -OMEGA * np.sin(OMEGA * t)])


def _cubic_decay(x, t):  # x' = -x^3 + sin(t) * 0  ->  x = x0 / sqrt(1 + 2 x0^2 t)
    return -(x**3)


def _cubic_exact(t):
    return np.array([1.5 / np.sqrt(1 + 2 * 1.5**2 * t)])


CASES = [(_oscillator, _oscillator_exact, 2.0), (_cubic_decay, _cubic_exact, 1.0)]


def _solve(table, f, x0, n_int, T):
    """Solves the collocation equations of x' = f(x, t), x(0) = x0 on a uniform mesh."""
    npts, n = mesh_size(table, n_int), len(x0)
    t = mesh_times(table, n_int, T)
    guess = np.tile(x0, (npts - 1, 1))

    def residual(z):
        X = np.vstack([x0, z.reshape(npts - 1, n)])
        return collocation_defects(table, X, f(X, t), T / n_int).ravel()

    sol = root(residual, guess.ravel(), method="hybr", tol=1e-13)
    assert np.abs(residual(sol.x)).max() < 1e-11, sol.message
    return np.vstack([x0, sol.x.reshape(npts - 1, n)])


@pytest.mark.parametrize("table", [HERMITE_SIMPSON, TRAPEZOIDAL], ids=lambda t: t.name)
@pytest.mark.parametrize("case", CASES, ids=["oscillator", "cubic_decay"])
def test_convergence_order(table, case):
    f, exact, T = case
    ns = np.array([4, 8, 16, 32])
    errs = [np.abs(_solve(table, f, exact(0.0), n, T)[-1] - exact(T)).max() for n in ns]
    slope = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert abs(slope - table.order) < 0.25, (table.name, slope, errs)


def test_simpson_quadrature_is_exact_for_cubics():
    w = quadrature_weights(HERMITE_SIMPSON, 3, h=0.5)  # [0, 1.5]
    t = mesh_times(HERMITE_SIMPSON, 3, 1.5)
    p = 2 * t**3 - t**2 + 4
    assert np.isclose(w @ p, 2 * 1.5**4 / 4 - 1.5**3 / 3 + 4 * 1.5)


def test_midpoint_row_is_the_hermite_cubic():
    """Hand check: for x(t) = t^3 on [0, h] the midpoint row holds and the cubic interpolates."""
    h = 0.3
    x0, x1, f0, f1 = np.array([0.0]), np.array([h**3]), np.array([0.0]), np.array([3 * h**2])
    xm = hermite_interpolate(x0, f0, x1, f1, h, 0.5)
    assert np.allclose(xm, (h / 2) ** 3)
    X = np.vstack([x0, xm, x1])
    F = np.vstack([f0, 3 * (h / 2) ** 2 * np.ones(1), f1])
    assert np.allclose(collocation_defects(HERMITE_SIMPSON, X, F, h), 0.0, atol=1e-15)


def test_bad_mesh_shape_names_the_scheme():
    with pytest.raises(ValueError, match="hermite_simpson"):
        collocation_defects(HERMITE_SIMPSON, np.zeros((4, 2)), np.zeros((4, 2)), 0.1)
