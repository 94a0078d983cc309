"""A small builder for casadi NLPs: named variable blocks and named constraint groups.

Keeping names lets a failed solve say *which* constraint group is violated (STYLE.md habit 11)
and lets callers unpack a solution by block name.

``NLPBuilder.lagrangian_hessian`` assembles IPOPT's Lagrangian Hessian from the expanded graph
of most groups plus per-stage blocks (one small Function per stage point, e.g. the Hessian of
one knot's dynamics rows), and ``compiled`` turns such a small Function into C compiled by the
system compiler, cached on disk: the whole NLP is too large to compile (hundreds of MB of C),
one stage point's block is not.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pathlib
import shutil
import subprocess
import warnings
from typing import NamedTuple

import casadi as ca
import numpy as np

__all__ = ["NLPBuilder", "StageBlock", "compiled", "CACHE_DIR"]

# compiled casadi Functions, keyed by a hash of their C code and the compiler flags
CACHE_DIR = pathlib.Path(os.environ.get("BTTAMP_CACHE", "~/.cache/bttamp")).expanduser() / "casadi"


class StageBlock(NamedTuple):
    """The Lagrangian-Hessian contribution of one constraint group, stage point by stage point.

    The group's rows are ``r`` per stage point, stage-major (the ``vec`` of an (r, P) map
    output); ``fn(z, lam) -> (nz, nz)`` upper triangle of the Hessian of ``lam . g_k(z)`` in
    the stage variables ``z`` (nz,), whose positions in the NLP vector are ``z_index[:, k]``
    (``fn(z, lam, data[:, k])`` when the stage points differ by constants).
    """

    group: str  # constraint group name (NLPBuilder.constrain)
    # (z (nz,), lam (r,)[, data (m,)]) -> (nz, nz) triu Hessian block (lagrangian_hessian), or
    # (z[, data]) -> (r, nz) Jacobian block (constraint_jacobian)
    fn: ca.Function
    z_index: np.ndarray  # (nz, P) int, NLP-vector positions of each stage point's z
    data: np.ndarray | None = None  # (m, P) constants of each stage point (fn's third input)


def compiled(fn: ca.Function, flags: tuple[str, ...] = ("-O1",), cache=None) -> ca.Function:
    """``fn`` as C compiled by the system compiler (``$CC`` or gcc), loaded as a casadi external.

    The shared library is cached under ``cache`` (default ``CACHE_DIR``: ``$BTTAMP_CACHE`` or
    ``~/.cache/bttamp``, ``casadi/``) by a hash of the generated code and the flags, and built
    under a file lock (parallel workers compile it once). Without a working compiler this warns
    and returns ``fn`` itself (the same values, evaluated by casadi's virtual machine).
    """
    cc = shutil.which(os.environ.get("CC", "gcc"))
    if cc is None:
        warnings.warn(f"compiled({fn.name()}): no C compiler found (CC / gcc); casadi's virtual "
                      "machine evaluates it instead (slower, same values)", stacklevel=2)  # fmt: skip
        return fn
    folder = pathlib.Path(cache or CACHE_DIR)
    folder.mkdir(parents=True, exist_ok=True)
    name = fn.name()
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    cg.add(fn)
    code = cg.dump()
    key = hashlib.sha256((code + "|" + " ".join(flags)).encode()).hexdigest()[:16]
    lib = folder / f"{name}_{key}.so"
    if not lib.exists():
        with _locked(folder / f"{name}_{key}.lock"):
            if not lib.exists():  # another process may have built it meanwhile
                src, tmp = folder / f"{name}_{key}.c", folder / f"{name}_{key}.{os.getpid()}.so"
                src.write_text(code)
                run = subprocess.run([cc, "-shared", "-fPIC", *flags, str(src), "-o", str(tmp)],
                                     capture_output=True, text=True)  # fmt: skip
                src.unlink(missing_ok=True)
                if run.returncode != 0:
                    tmp.unlink(missing_ok=True)
                    warnings.warn(f"compiled({name}): {cc} failed ({run.stderr[-300:]}); casadi's "
                                  "virtual machine evaluates it instead", stacklevel=2)  # fmt: skip
                    return fn
                os.replace(tmp, lib)
    return ca.external(name, str(lib))


@contextlib.contextmanager
def _locked(path: pathlib.Path):
    import fcntl

    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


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

    def lagrangian_hessian(
        self,
        built: dict,
        skip: tuple[str, ...] = (),
        constraints: bool = True,
        blocks: tuple[StageBlock, ...] = (),
    ) -> ca.Function:
        """IPOPT's ``hess_lag``: the upper triangle of the Hessian of a partial Lagrangian.

        ``sigma f(x, p) + sum_k lam_k g_k(x, p)`` over the constraint groups whose names do not
        start with one of ``skip`` (all groups with ``skip=()``: the exact Hessian; none with
        ``constraints=False``: the cost's alone). Leaving a group's curvature out changes
        IPOPT's Newton steps, not the problem: the constraint rows and their Jacobian stay
        exact, so a converged point satisfies the same constraints (a quasi-Newton Hessian,
        e.g. the Gauss-Newton one of least squares).

        ``blocks`` replace their groups' part of the graph by per-stage Hessian blocks (each
        evaluated by a call of its ``fn``, e.g. a ``compiled`` one) added at their positions:
        with the blocks' groups' exact curvature this is still the exact Hessian.

        Args:
          built: the dict of :meth:`build` (its ``nlp`` graph, MX).

        Returns:
          ``nlp_hess_l(x, p, lam_f, lam_g) -> hess_gamma_x_x``, (nx, nx) upper triangular,
          expanded to SX (the form casadi's nlpsol takes as its ``hess_lag`` option).
        """
        d = built["nlp"]
        x, p = d["x"], d.get("p", ca.MX.sym("p", 0))
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", d["g"].shape[0])
        offset = self._group_offsets(blocks, "lagrangian_hessian")
        blocked = {b.group for b in blocks}
        lag = lam_f * d["f"]
        for name, e, _, _ in self._g:
            i, n = offset[name]
            if constraints and name not in blocked and not name.startswith(tuple(skip)):
                lag += ca.dot(lam_g[i : i + n], e)
        fun = ca.Function("lagrangian", [x, p, lam_f, lam_g], [lag]).expand()
        nx = x.shape[0]
        xs, ps = ca.SX.sym("x", nx), ca.SX.sym("p", p.shape[0])
        lfs, lgs = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", lam_g.shape[0])
        hess = ca.triu(ca.hessian(fun(xs, ps, lfs, lgs), xs)[0])
        for b in blocks if constraints else ():
            i0, n = offset[b.group]
            P = b.z_index.shape[1]
            r = n // P
            if r * P != n or b.fn.size1_in(1) != r or b.fn.size1_in(0) != b.z_index.shape[0]:
                raise ValueError(f"lagrangian_hessian: block {b.group!r} ({b.fn.name()}: z "
                                 f"{b.fn.size_in(0)}, lam {b.fn.size_in(1)}) does not fit its "
                                 f"{n} rows over {P} stage points")  # fmt: skip
            for k, zi, rows, cols in _stages(b):
                lam_k = lgs[i0 + k * r : i0 + (k + 1) * r]
                hk = b.fn(xs[zi.tolist()], lam_k, *_stage_data(b, k))
                gi, gj = zi[rows], zi[cols]
                hess += ca.SX.triplet(np.minimum(gi, gj).tolist(), np.maximum(gi, gj).tolist(),
                                      hk.nz[:], nx, nx)  # fmt: skip
        return ca.Function("nlp_hess_l", [xs, ps, lfs, lgs], [hess],
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])  # fmt: skip

    def constraint_jacobian(self, built: dict, blocks: tuple[StageBlock, ...]) -> ca.Function:
        """IPOPT's ``jac_g``: ``(x, p) -> (g, dg/dx)`` with ``blocks``' groups by stage point.

        Here a block's ``fn(z[, data]) -> (r, nz)`` is the Jacobian of one stage point's r rows
        in its stage variables; the other groups are differentiated in the expanded graph.
        """
        d = built["nlp"]
        x, p = d["x"], d.get("p", ca.MX.sym("p", 0))
        offset = self._group_offsets(blocks, "constraint_jacobian")
        blocked = {b.group for b in blocks}
        parts = [ca.MX.zeros(e.shape[0]) if name in blocked else e for name, e, _, _ in self._g]
        fun = ca.Function("g_rest", [x, p], [d["g"], ca.vertcat(*parts)]).expand()
        nx, ng = x.shape[0], d["g"].shape[0]
        xs, ps = ca.SX.sym("x", nx), ca.SX.sym("p", p.shape[0])
        g, rest = fun(xs, ps)
        jac = ca.jacobian(rest, xs)
        for b in blocks:
            i0, n = offset[b.group]
            P = b.z_index.shape[1]
            r = n // P
            if r * P != n or b.fn.size1_out(0) != r or b.fn.size2_out(0) != b.z_index.shape[0]:
                raise ValueError(f"constraint_jacobian: block {b.group!r} ({b.fn.name()}: "
                                 f"{b.fn.size_out(0)}) does not fit its {n} rows over {P} "
                                 f"stage points")  # fmt: skip
            for k, zi, rows, cols in _stages(b):
                jk = b.fn(xs[zi.tolist()], *_stage_data(b, k))
                jac += ca.SX.triplet((i0 + k * r + rows).tolist(), zi[cols].tolist(), jk.nz[:],
                                     ng, nx)  # fmt: skip
        return ca.Function("nlp_jac_g", [xs, ps], [g, jac], ["x", "p"], ["g", "jac_g_x"])

    def _group_offsets(self, blocks: tuple[StageBlock, ...], caller: str) -> dict:
        """``{group: (first row, rows)}`` of every constraint group; ``blocks`` must name
        known groups (a ValueError from ``caller`` lists the unknown ones)."""
        offset, i = {}, 0
        for name, e, _, _ in self._g:
            offset[name] = (i, e.shape[0])
            i += e.shape[0]
        missing = sorted({b.group for b in blocks} - set(offset))
        if missing:
            raise ValueError(f"{caller}: blocks name unknown constraint groups {missing}")
        return offset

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


def _stages(b: StageBlock):
    """Per stage point k of ``b``: ``(k, its stage variables' x indices, the block output's
    (rows, cols) nonzero pattern)``."""
    rows, cols = (np.asarray(t) for t in b.fn.sparsity_out(0).get_triplet())
    for k in range(b.z_index.shape[1]):
        yield k, b.z_index[:, k], rows, cols


def _stage_data(b: StageBlock, k: int) -> list:
    """The block's per-stage constant argument at stage point k ([] without data)."""
    return [] if b.data is None else [ca.DM(b.data[:, k])]
