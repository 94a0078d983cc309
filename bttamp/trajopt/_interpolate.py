"""Online interpolation of gait-library primitives (thesis §3.4.1: "the estimated CoM velocity
was used to interpolate gaits from offline generated motion primitive library").

A primitive is evaluated at a phase ``phi`` in [0, 2] (domain ``floor(phi)``, fraction
``phi - floor(phi)`` of its duration) on its Hermite-Simpson state curve: the cubic Hermite
interpolant of the knot values and slopes (``hermite_interpolate``), the curve the collocation
defects define. Blending weighs the ``k`` nearest feasible primitives of the same stance in
boundary-parameter space (each of the 10 parameters divided by its spread over the library) by
inverse distance; a query equal to a primitive's parameters returns that primitive exactly.
Arrays only (no Python objects): the library can be loaded once as constants.
"""

from __future__ import annotations

import numpy as np

from bttamp.trajopt._collocation import hermite_interpolate
from bttamp.trajopt._ows import TABLES

__all__ = ["primitive_state", "interpolate_primitives"]


def primitive_state(lib, i: int, phase: float) -> tuple[np.ndarray, np.ndarray]:
    """(q (nq,), v (nv,)) of primitive ``i`` at ``phase`` in [0, 2] (module docstring)."""
    if not 0.0 <= phase <= 2.0:
        raise ValueError(f"phase: expected a value in [0, 2], got {phase}")
    j = min(int(phase), 1)
    frac = phase - j
    n = lib.n_intervals
    stride = len(TABLES[str(lib.table)].tau) - 1
    h = lib.durations[i, j] / n
    k = min(int(frac * n), n - 1)
    s = frac * n - k
    q, v = lib.q[i, j], lib.v[i, j]
    a0, a1 = k * stride, (k + 1) * stride
    qs = hermite_interpolate(q[:, a0], v[:, a0], q[:, a1], v[:, a1], h, s)
    # velocity: the Lagrange polynomial through the interval's stage points (quadratic for
    # Hermite-Simpson); the file keeps no accelerations for the matching cubic
    tau = TABLES[str(lib.table)].tau
    vs = np.zeros(v.shape[0])
    for m in range(len(tau)):
        basis = np.prod([(s - tau[r]) / (tau[m] - tau[r]) for r in range(len(tau)) if r != m])
        vs = vs + basis * v[:, a0 + m]
    return qs, vs


def interpolate_primitives(lib, params, stance: int, phase: float, k: int = 4):
    """Blend of the ``k`` nearest feasible primitives at ``phase``.

    Args:
      lib: a GaitLibrary.
      params: (10,) boundary parameters of the wanted transition (GaitLibrary.params layout).
      stance: 0 left, 1 right (initial stance).
      phase: in [0, 2].
      k: primitives blended.

    Returns:
      (q (nq,), v (nv,), ids (k',), weights (k',)) with weights summing to 1.
    """
    ok = np.flatnonzero(lib.feasible & (lib.stance == stance))
    if ok.size == 0:
        raise ValueError(f"interpolate_primitives: no feasible primitive with stance {stance}")
    P = lib.params[ok]
    scale = np.where(P.std(axis=0) > 1e-9, P.std(axis=0), 1.0)
    d = np.linalg.norm((P - np.asarray(params, float)) / scale, axis=1)
    order = np.argsort(d)[:k]
    ids, d = ok[order], d[order]
    if d[0] < 1e-12:
        ids, w = ids[:1], np.ones(1)
    else:
        w = 1.0 / d
        w /= w.sum()
    states = [primitive_state(lib, int(i), phase) for i in ids]
    q = sum(wi * s[0] for wi, s in zip(w, states, strict=True))
    v = sum(wi * s[1] for wi, s in zip(w, states, strict=True))
    return q, v, ids, w
