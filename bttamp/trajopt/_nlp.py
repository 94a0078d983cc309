"""A small builder for casadi NLPs: named variable blocks and named constraint groups.

Keeping names lets a failed solve say *which* constraint group is violated (STYLE.md habit 11)
and lets callers unpack a solution by block name.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["NLPBuilder"]


class NLPBuilder:
    """Accumulates variables (with bounds and guesses) and constraint groups (with bounds)."""

    def __init__(self) -> None:
        self._vars: list[tuple[str, ca.MX, np.ndarray, np.ndarray]] = []
        self._g: list[tuple[str, ca.MX, np.ndarray, np.ndarray]] = []

    def variable(self, name: str, shape: tuple[int, int], lb=-np.inf, ub=np.inf) -> ca.MX:
        """A (rows, cols) block of decision variables with elementwise bounds."""
        x = ca.MX.sym(name, *shape)
        full = lambda b: np.broadcast_to(
            np.asarray(b, float).reshape(-1, 1) if np.ndim(b) == 1 else b, shape
        )
        self._vars.append((name, x, np.array(full(lb)), np.array(full(ub))))
        return x

    def constrain(self, name: str, expr, lb=0.0, ub=0.0) -> None:
        """Adds ``lb <= expr <= ub`` (elementwise, expr flattened column-major)."""
        e = ca.vec(expr)
        n = e.shape[0]
        self._g.append(
            (
                name,
                e,
                np.broadcast_to(np.asarray(lb, float).ravel(), (n,)).copy()
                if np.size(lb) in (1, n)
                else _bad(name, lb, n),
                np.broadcast_to(np.asarray(ub, float).ravel(), (n,)).copy()
                if np.size(ub) in (1, n)
                else _bad(name, ub, n),
            )
        )

    def build(self, cost, params: ca.MX | None = None) -> dict:
        """The casadi nlp dict and the bound arrays: ``{nlp, lbx, ubx, lbg, ubg}``."""
        x = ca.vertcat(*[ca.vec(v[1]) for v in self._vars])
        g = ca.vertcat(*[c[1] for c in self._g])
        nlp = {"x": x, "f": cost, "g": g}
        if params is not None:
            nlp["p"] = params
        cat = lambda items, k: np.concatenate([np.ravel(it[k], order="F") for it in items])
        return dict(
            nlp=nlp,
            lbx=cat(self._vars, 2),
            ubx=cat(self._vars, 3),
            lbg=cat(self._g, 2),
            ubg=cat(self._g, 3),
        )

    def pack(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Flattens named blocks (missing blocks are zero) into the x vector."""
        out = []
        for name, x, _, _ in self._vars:
            val = np.broadcast_to(values.get(name, 0.0), x.shape)
            out.append(np.ravel(val, order="F"))
        return np.concatenate(out)

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Splits the x vector into named (rows, cols) blocks."""
        out, i = {}, 0
        for name, sym, _, _ in self._vars:
            n = sym.numel()
            out[name] = np.reshape(np.asarray(x[i : i + n]).ravel(), sym.shape, order="F")
            i += n
        return out

    def violations(self, g: np.ndarray, x: np.ndarray) -> list[tuple[str, float]]:
        """Per group (and variable bounds), the largest bound violation, largest first."""
        out, i = [], 0
        g = np.asarray(g).ravel()
        for name, e, lb, ub in self._g:
            n = e.shape[0]
            gi = g[i : i + n]
            out.append((name, float(np.max(np.maximum(lb - gi, gi - ub), initial=0.0))))
            i += n
        blocks = self.unpack(x)
        for name, _, lb, ub in self._vars:
            xi = blocks[name]
            out.append((f"bounds:{name}", float(np.max(np.maximum(lb - xi, xi - ub), initial=0.0))))
        return sorted(out, key=lambda t: -t[1])


def _bad(name, b, n):
    raise ValueError(f"constraint {name!r}: bound of size {np.size(b)} for {n} rows")
