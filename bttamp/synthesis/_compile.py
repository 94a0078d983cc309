"""Compile a `Spec` into an explicit `GraphArena` by dense evaluation of its formulas.

Node layout (N = |X| * |Y| assignments, X/Y the products of the env/sys variable domains in
declaration order, row-major):

    [0, N)              env nodes: states s = (x, y), index x * |Y| + y
    [N, N + M)          sys nodes: pairs (s, x') with rho_e(s, x'), in lexicographic order
    N + M               the INIT env node: its successors are the sys nodes below
    N + M + 1 + x ...   init sys nodes, one per x with theta_e(x); successors (x, y) with
                        theta_s(x, y)

so that "for all x with theta_e there is y with theta_s and (x, y) winning" is the single
condition "INIT is winning" (slugs semantics of initial states). Liveness sets are state
predicates on [0, N). The transition relations are evaluated as dense boolean arrays of
shape (N, |X|, |Y|), so this compiler is for specs with N^2 up to about 1e8 (the keyframe game
has its own reduced arena in `_keyframe.py`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bttamp.synthesis._arena import GraphArena
from bttamp.synthesis._expr import grid_eval
from bttamp.synthesis._spec import Spec, Variable

MAX_DENSE = 2 * 10**8


@dataclass
class CompiledSpec:
    """A spec compiled to an explicit arena, with the maps back to assignments.

    Attributes:
      spec: the source spec.
      arena: the GraphArena (layout in the module docstring).
      env_goals: (I, n) bool.  sys_goals: (G, n) bool.
      n_x, n_y: number of env / sys assignments; n_states = n_x * n_y.
      sys_node: (n_states, n_x) int64, sys node of (s, x'), -1 where rho_e(s, x') is false.
      init_node: index of the INIT node.
      init_sys: (n_x,) int64, init sys node of each input x, -1 where theta_e(x) is false.
    """

    spec: Spec
    arena: GraphArena
    env_goals: np.ndarray
    sys_goals: np.ndarray
    n_x: int
    n_y: int
    sys_node: np.ndarray
    init_node: int
    init_sys: np.ndarray

    @property
    def n_states(self) -> int:
        return self.n_x * self.n_y

    def decode(self, s: int) -> dict[str, int]:
        """Variable values of state s."""
        x, y = divmod(int(s), self.n_y)
        return {**_unflat(self.spec.env_vars, x), **_unflat(self.spec.sys_vars, y)}

    def encode(self, values: dict[str, int]) -> int:
        """State index of a full assignment."""
        return _flat(self.spec.env_vars, values) * self.n_y + _flat(self.spec.sys_vars, values)


def _unflat(vs: list[Variable], idx: int) -> dict[str, int]:
    out = {}
    for v in reversed(vs):
        idx, r = divmod(idx, v.size)
        out[v.name] = v.lo + r
    return dict(reversed(list(out.items())))


def _flat(vs: list[Variable], values: dict[str, int]) -> int:
    idx = 0
    for v in vs:
        idx = idx * v.size + values[v.name] - v.lo
    return idx


def _grids(spec: Spec):
    vs = spec.env_vars + spec.sys_vars
    axes = [(v, False) for v in vs] + [(v, True) for v in spec.env_vars + spec.sys_vars]
    shape = [v.size for v, _ in axes]
    grids = {}
    for a, (v, primed) in enumerate(axes):
        sh = [1] * len(axes)
        sh[a] = v.size
        grids[(v.name, primed)] = np.arange(v.lo, v.hi + 1, dtype=np.int64).reshape(sh)
    return grids, shape, {v.name: v.lo for v in vs}


def _section(spec, section, grids, lows, shape):
    out = np.ones(shape, dtype=bool)
    for f in getattr(spec, section):
        out &= np.broadcast_to(grid_eval(f, grids, lows), shape)
    return out


def compile_spec(spec: Spec) -> CompiledSpec:
    """Compile `spec` to an explicit arena.

    Raises:
      ValueError: if a formula reads a variable its section may not read (see
        `Spec.validate`), or if the dense relations would exceed MAX_DENSE entries.
    """
    spec.validate()
    n_x = int(np.prod([v.size for v in spec.env_vars], dtype=np.int64))
    n_y = int(np.prod([v.size for v in spec.sys_vars], dtype=np.int64))
    n = n_x * n_y
    if n * n > MAX_DENSE:
        raise ValueError(
            f"spec has {n} states; the dense explicit compiler handles N^2 <= {MAX_DENSE:.0e} "
            "(write a reduced arena as _keyframe.py does, or use a symbolic tool)"
        )
    grids, shape, lows = _grids(spec)
    ne, ns = len(spec.env_vars), len(spec.sys_vars)
    cur = shape[: ne + ns]
    # rho_e over (x, y, x'), rho_s over (x, y, x', y')
    env_shape = cur + shape[ne + ns : 2 * ne + ns] + [1] * ns
    rho_e = _section(spec, "env_trans", grids, lows, env_shape).reshape(n, n_x)
    rho_s = _section(spec, "sys_trans", grids, lows, shape).reshape(n, n_x, n_y)
    rho_s &= rho_e[:, :, None]
    state_shape = cur + [1] * (ne + ns)
    live = (
        lambda sec: np.stack(
            [
                np.broadcast_to(grid_eval(f, grids, lows), state_shape).reshape(n)
                for f in getattr(spec, sec)
            ]
        ).reshape(-1, n)
        if getattr(spec, sec)
        else np.zeros((0, n), bool)
    )
    theta_e = _section(spec, "env_init", grids, lows, state_shape).reshape(n_x, n_y)[:, 0]
    theta_s = _section(spec, "sys_init", grids, lows, state_shape).reshape(n_x, n_y)

    s_idx, xp = np.nonzero(rho_e)
    m = s_idx.size
    sys_node = np.full((n, n_x), -1, dtype=np.int64)
    sys_node[s_idx, xp] = n + np.arange(m)
    init_node = n + m
    init_x = np.flatnonzero(theta_e)
    n_nodes = init_node + 1 + init_x.size
    # successor lists, node by node block
    env_deg = np.bincount(s_idx, minlength=n)
    edges_sys = rho_s[s_idx, xp]  # (m, n_y)
    sys_deg = edges_sys.sum(1)
    init_sys_rows = theta_s[init_x]  # (k, n_y)
    deg = np.concatenate([env_deg, sys_deg, [init_x.size], init_sys_rows.sum(1)])
    _, ys = np.nonzero(edges_sys)
    succ_sys = np.repeat(xp, sys_deg) * n_y + ys
    ki, yi = np.nonzero(init_sys_rows)
    succ_init = init_x[ki] * n_y + yi
    indices = np.concatenate(
        [n + np.arange(m), succ_sys, init_node + 1 + np.arange(init_x.size), succ_init]
    )
    indptr = np.concatenate([[0], np.cumsum(deg)])
    is_sys = np.zeros(n_nodes, bool)
    is_sys[n:init_node] = True
    is_sys[init_node + 1 :] = True
    arena = GraphArena(indptr, indices, is_sys, [init_node])
    init_sys = np.full(n_x, -1, dtype=np.int64)
    init_sys[init_x] = init_node + 1 + np.arange(init_x.size)
    pad = lambda g: np.concatenate([g, np.zeros((g.shape[0], n_nodes - n), bool)], axis=1)
    return CompiledSpec(
        spec,
        arena,
        pad(live("env_liveness")),
        pad(live("sys_liveness")),
        n_x,
        n_y,
        sys_node,
        init_node,
        init_sys,
    )
