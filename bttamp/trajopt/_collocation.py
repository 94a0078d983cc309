"""Direct collocation schemes as data (STYLE.md habit 8), run by one engine.

A :class:`CollocationTable` describes one scheme on a reference interval [0, 1] with ``s``
stage points ``tau`` (``tau[0] = 0``, ``tau[-1] = 1``, so neighbouring intervals share a
knot). Each interval of length ``h`` contributes the defect rows

    D = A @ X - h * B @ F = 0,        X, F: (s, n) stage states and state derivatives,

and ``weights`` is the matching quadrature of an integral cost, ``int_0^h L dt ~= h w . L``.

Hermite-Simpson in separated form (Betts, *Practical Methods for Optimal Control*, 2010,
§4.6.3; Kelly, SIAM Review 59(4), 2017, §4) has stages (0, 1/2, 1) and the rows

    x_1 - x_0 - h/6 (f_0 + 4 f_m + f_1) = 0                 (Simpson quadrature)
    x_m - (x_0 + x_1)/2 - h/8 (f_0 - f_1) = 0               (Hermite midpoint)

It is fourth order at the knots; the trapezoidal table (second order) is the second method
of the convergence test. The thesis (§3.3.6) enforces eq. 3.5's dynamics with Hermite-Simpson.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["CollocationTable", "HERMITE_SIMPSON", "TRAPEZOIDAL", "mesh_size", "interval_slices"]
__all__ += ["collocation_defects", "quadrature_weights", "mesh_times", "hermite_interpolate"]


class CollocationTable(NamedTuple):
    """One collocation scheme on [0, 1] (see the module docstring)."""

    name: str
    tau: np.ndarray  # (s,) stage times in [0, 1], tau[0] = 0, tau[-1] = 1
    A: np.ndarray  # (r, s) state coefficients of the r defect rows
    B: np.ndarray  # (r, s) derivative coefficients (multiplied by h)
    weights: np.ndarray  # (s,) quadrature weights on [0, 1] (sum to 1)
    order: int  # global order of accuracy at the knots


HERMITE_SIMPSON = CollocationTable(
    name="hermite_simpson",
    tau=np.array([0.0, 0.5, 1.0]),
    A=np.array([[-1.0, 0.0, 1.0], [-0.5, 1.0, -0.5]]),
    B=np.array([[1 / 6, 4 / 6, 1 / 6], [1 / 8, 0.0, -1 / 8]]),
    weights=np.array([1 / 6, 4 / 6, 1 / 6]),
    order=4,
)

TRAPEZOIDAL = CollocationTable(
    name="trapezoidal",
    tau=np.array([0.0, 1.0]),
    A=np.array([[-1.0, 1.0]]),
    B=np.array([[0.5, 0.5]]),
    weights=np.array([0.5, 0.5]),
    order=2,
)


def mesh_size(table: CollocationTable, n_intervals: int) -> int:
    """Number of stage points of a mesh of ``n_intervals`` intervals (shared knots)."""
    if n_intervals < 1:
        raise ValueError(f"n_intervals must be >= 1, got {n_intervals}")
    return n_intervals * (len(table.tau) - 1) + 1


def interval_slices(table: CollocationTable, n_intervals: int) -> list[slice]:
    """Stage-point index ranges of each interval in the mesh."""
    s = len(table.tau) - 1
    return [slice(k * s, k * s + s + 1) for k in range(n_intervals)]


def mesh_times(table: CollocationTable, n_intervals: int, duration: float) -> np.ndarray:
    """(mesh_size,) stage times, s, of a uniform mesh over [0, duration]."""
    h = duration / n_intervals
    t = [k * h + h * table.tau[:-1] for k in range(n_intervals)]
    return np.concatenate(t + [np.array([duration])])


def collocation_defects(table: CollocationTable, X, F, h):
    """Defects of a whole mesh, ``(n_intervals * r, n)``.

    Args:
      table: the scheme.
      X: (mesh_size, n) stage states (numpy array or casadi matrix).
      F: (mesh_size, n) state derivatives f(x, u, t) at the stages.
      h: interval length, s (number or casadi scalar).

    Returns:
      The stacked rows ``A @ X_k - h B @ F_k`` of every interval k (casadi if X or F is).
    """
    n_int = (X.shape[0] - 1) // (len(table.tau) - 1)
    if mesh_size(table, n_int) != X.shape[0] or F.shape != X.shape:
        raise ValueError(
            f"collocation_defects ({table.name}): X {X.shape} and F {F.shape} do not form "
            f"a mesh of {len(table.tau)}-stage intervals"
        )
    rows = []
    for sl in interval_slices(table, n_int):
        rows.append(table.A @ X[sl, :] - h * (table.B @ F[sl, :]))
    if isinstance(rows[0], np.ndarray):
        return np.vstack(rows)
    import casadi as ca

    return ca.vertcat(*rows)


def quadrature_weights(table: CollocationTable, n_intervals: int, h: float = 1.0) -> np.ndarray:
    """(mesh_size,) weights so that ``sum(w * L) ~= int L dt`` over the mesh."""
    w = np.zeros(mesh_size(table, n_intervals))
    for sl in interval_slices(table, n_intervals):
        w[sl] += h * table.weights
    return w


def hermite_interpolate(x0, f0, x1, f1, h: float, s):
    """Cubic Hermite interpolant at ``s`` in [0, 1] of an interval with end values/slopes.

    The Hermite-Simpson state trajectory is this cubic (its midpoint row is its value at 1/2);
    used for dense re-checks of path constraints between knots.
    """
    s = np.asarray(s, float)[..., None]
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * x0 + h10 * h * f0 + h01 * x1 + h11 * h * f1
