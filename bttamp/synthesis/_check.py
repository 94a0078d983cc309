"""Independent checkers for strategies and counter-strategies.

They share no code with the fixpoint: each builds the product of the strategy with every
environment move, explores the reachable part, and checks the definition of winning:

* safety: every reachable system node has a move, and it is a legal edge (arena checker), or
  satisfies `rho_s` evaluated by a scalar interpreter of the formulas (spec checker);
* liveness: a play is an infinite path of the finite product, and the set it visits infinitely
  often is strongly connected. A violating play exists iff, for some system goal j, the product
  without J^s_j nodes has a non-trivial SCC meeting every J^e_i.

For counter-strategies the roles swap: the environment's moves must be legal, no reachable
environment node may be stuck, no cycle may avoid some J^e_i, and no non-trivial SCC may meet
every J^s_j.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from bttamp.synthesis._expr import Const, Expr, Op, Table, Var
from bttamp.synthesis._solve import CounterStrategy, Strategy, counter_step


class CheckError(AssertionError):
    """A strategy that does not win; the message says where."""


def _bad_cycles(n_nodes, src, dst, keep, must_meet) -> np.ndarray | None:
    """Nodes of a non-trivial SCC of the graph restricted to `keep` meeting every set."""
    m = keep[src] & keep[dst]
    g = sp.coo_matrix((np.ones(int(m.sum())), (src[m], dst[m])), shape=(n_nodes, n_nodes))
    _, lab = connected_components(g.tocsr(), directed=True, connection="strong")
    size = np.bincount(lab, minlength=n_nodes)
    loop = np.zeros(n_nodes, bool)
    loop[src[m & (src == dst)]] = True
    nontrivial = (size[lab] > 1) | loop
    for comp in np.unique(lab[keep & nontrivial]):
        nodes = (lab == comp) & keep
        if all((s & nodes).any() for s in must_meet):
            return np.flatnonzero(nodes)
    return None


def _dedup(idx, size):
    """Sorted distinct entries of an index array (a mask, not np.unique's hashing)."""
    m = np.zeros(size, bool)
    m[idx] = True
    return np.flatnonzero(m)


def _goals(goals, n):
    g = np.asarray(goals, bool).reshape(-1, n)
    return g if g.shape[0] else np.ones((1, n), bool)


def _liveness(n_nodes, src, dst, node_v, je, js, who: str):
    for j in range(js.shape[0]):
        bad = _bad_cycles(n_nodes, src, dst, ~js[j][node_v], [e[node_v] for e in je])
        if bad is not None:
            raise CheckError(
                f"{who}: a play visits every env goal but avoids system goal {j} forever, "
                f"through arena nodes {sorted(set(node_v[bad].tolist()))[:8]}"
            )


def check_strategy(arena, env_goals, sys_goals, strategy: Strategy) -> dict:
    """Check a system strategy on an arena from its initial nodes.

    Args:
      arena: an AbstractArena (only `csr`, `is_sys`, `init`, `n` are used).
      env_goals, sys_goals: (I, n), (G, n) bool (may be empty).
      strategy: the Strategy to check.

    Returns:
      {"product_nodes": ..., "product_edges": ...}.

    Raises:
      CheckError: naming the node and the rule broken.
    """
    indptr, indices = arena.csr()
    n, g_n = arena.n, strategy.move.shape[0]
    je, js = _goals(env_goals, n), _goals(sys_goals, n)
    edge_set = np.sort(np.repeat(np.arange(n), np.diff(indptr)) * n + indices)
    start = _dedup(np.asarray(arena.init) * g_n + strategy.next_goal[0, arena.init], n * g_n)
    seen = np.zeros(n * g_n, bool)
    seen[start] = True
    frontier, src, dst = start, [], []
    while frontier.size:
        v, g = np.divmod(frontier, g_n)
        sysm = arena.is_sys[v]
        u = strategy.move[g[sysm], v[sysm]]
        if (u < 0).any():
            bad = v[sysm][u < 0][0]
            raise CheckError(f"system node {bad} reached but the strategy has no move there")
        want = v[sysm] * n + u
        pos = np.minimum(np.searchsorted(edge_set, want), edge_set.size - 1)
        legal = edge_set[pos] == want
        if not legal.all():
            raise CheckError(f"move {v[sysm][~legal][0]} -> {u[~legal][0]} is not an edge")
        ev, eg = v[~sysm], g[~sysm]
        deg = indptr[ev + 1] - indptr[ev]
        eu = (
            indices[np.concatenate([np.arange(indptr[a], indptr[a + 1]) for a in ev])]
            if (ev.size)
            else np.zeros(0, np.int64)
        )
        s_from = np.concatenate([frontier[sysm], np.repeat(frontier[~sysm], deg)])
        nu = np.concatenate([u, eu])
        ng = np.concatenate([g[sysm], np.repeat(eg, deg)])
        s_to = nu * g_n + strategy.next_goal[ng, nu]
        src.append(s_from)
        dst.append(s_to)
        new = _dedup(s_to[~seen[s_to]], n * g_n)
        seen[new] = True
        frontier = new
    src, dst = np.concatenate(src), np.concatenate(dst)
    node_v = np.arange(n * g_n) // g_n
    reach = seen
    # liveness on the reachable product; nodes outside `reach` have no edges
    je_r = [e & reach[np.arange(n * g_n)] for e in je[:, node_v]]
    for j in range(js.shape[0]):
        keep = reach & ~js[j][node_v]
        bad = _bad_cycles(n * g_n, src, dst, keep, je_r)
        if bad is not None:
            raise CheckError(
                f"strategy: a play visits every env goal but avoids system goal {j} forever, "
                f"through arena nodes {sorted(set(node_v[bad].tolist()))[:8]}"
            )
    return {"product_nodes": int(reach.sum()), "product_edges": int(src.size)}


def check_counterstrategy(arena, env_goals, sys_goals, counter: CounterStrategy) -> dict:
    """Check that `counter` wins for the environment from the arena's first initial node.

    Raises:
      CheckError: if some system behaviour escapes it.
    """
    indptr, indices = arena.csr()
    n = arena.n
    je, js = _goals(env_goals, n), _goals(sys_goals, n)
    root = (int(arena.init[0]), None)
    ids: dict = {}
    order, src, dst = [], [], []
    stack = [root]

    def node_id(key):
        if key not in ids:
            ids[key] = len(order)
            order.append(key)
            stack.append(key)
        return ids[key]

    stack.clear()
    node_id(root)
    while stack:
        v, mem = stack.pop()
        me = ids[(v, mem)]
        succ = indices[indptr[v] : indptr[v + 1]]
        u, mem2 = counter_step(counter, env_goals, v, succ, mem)
        if arena.is_sys[v]:
            targets = succ
        else:
            if u < 0:
                raise CheckError(f"environment node {v} reached with no move: env loses")
            if u not in succ:
                raise CheckError(f"counter-strategy move {v} -> {u} is not an edge")
            targets = [u]
        for t in targets:
            src.append(me)
            dst.append(node_id((int(t), mem2)))
    m = len(order)
    node_v = np.array([k[0] for k in order], dtype=np.int64)
    src_a, dst_a = np.array(src, np.int64), np.array(dst, np.int64)
    for i in range(je.shape[0]):
        bad = _bad_cycles(m, src_a, dst_a, ~je[i][node_v], [np.ones(m, bool)])
        if bad is not None:
            raise CheckError(f"counter-strategy: a play avoids env goal {i} forever")
    bad = _bad_cycles(m, src_a, dst_a, np.ones(m, bool), [s[node_v] for s in js])
    if bad is not None:
        raise CheckError("counter-strategy: a play visits every system goal infinitely often")
    return {"product_nodes": m, "product_edges": len(src)}


# -- spec level: a scalar interpreter, independent of the dense compiler --------------------


def eval_scalar(e: Expr, val: dict, lows: dict):
    """Evaluate a formula on one assignment; val maps (name, primed) -> int."""
    if isinstance(e, Const):
        return bool(e.value) if e.boolean else e.value
    if isinstance(e, Var):
        return val[(e.name, e.primed)]
    if isinstance(e, Table):
        return bool(e.table[tuple(val[(v.name, v.primed)] - lows[v.name] for v in e.vars)])
    assert isinstance(e, Op)
    a = [eval_scalar(x, val, lows) for x in e.args]
    o = e.op
    table = {
        "not": lambda: not a[0],
        "and": lambda: bool(a[0]) and bool(a[1]),
        "or": lambda: bool(a[0]) or bool(a[1]),
        "implies": lambda: (not a[0]) or bool(a[1]),
        "iff": lambda: bool(a[0]) == bool(a[1]),
        "xor": lambda: bool(a[0]) != bool(a[1]),
        "eq": lambda: int(a[0]) == int(a[1]),
        "ne": lambda: int(a[0]) != int(a[1]),
        "lt": lambda: int(a[0]) < int(a[1]),
        "le": lambda: int(a[0]) <= int(a[1]),
        "gt": lambda: int(a[0]) > int(a[1]),
        "ge": lambda: int(a[0]) >= int(a[1]),
        "add": lambda: int(a[0]) + int(a[1]),
        "sub": lambda: int(a[0]) - int(a[1]),
    }
    return table[o]()


def _holds(spec, section, val, lows) -> bool:
    return all(eval_scalar(f, val, lows) for f in getattr(spec, section))


def _x_index(compiled, xv: dict) -> int:
    lo = {v.name: v.lo for v in compiled.spec.sys_vars}
    return compiled.encode({**xv, **lo}) // compiled.n_y


def check_spec_strategy(compiled, strategy: Strategy) -> dict:
    """Check a strategy of a compiled spec against the spec's formulas (scalar semantics).

    Uses from `compiled` only the index bookkeeping (decode, sys_node, init nodes); every
    truth value is recomputed here from the formulas.

    Raises:
      CheckError: naming the assignment and the section violated.
    """
    spec = compiled.spec
    lows = {v.name: v.lo for v in spec.env_vars + spec.sys_vars}
    env_doms = [range(v.lo, v.hi + 1) for v in spec.env_vars]
    cur = lambda d: {(k, False): v for k, v in d.items()}
    nxt = lambda d: {(k, True): v for k, v in d.items()}

    states: dict = {}
    edges = []
    stack = []

    def visit(s, g):
        key = (s, int(strategy.next_goal[g, s]))
        if key not in states:
            states[key] = len(states)
            stack.append(key)
        return states[key]

    n_init = 0
    for xs in itertools.product(*env_doms):
        xv = {v.name: x for v, x in zip(spec.env_vars, xs, strict=True)}
        if not _holds(spec, "env_init", cur(xv), lows):
            continue
        n_init += 1
        m0 = compiled.init_sys[_x_index(compiled, xv)]
        if m0 < 0:
            raise CheckError(f"env_init allows {xv} but the compiled game has no init node for it")
        s0 = int(strategy.move[0, m0])
        if s0 < 0 or not _holds(spec, "sys_init", cur(compiled.decode(s0)), lows):
            raise CheckError(f"initial choice for {xv} violates sys_init")
        visit(s0, 0)
    while stack:
        s, g = stack.pop()
        me = states[(s, g)]
        sv = compiled.decode(s)
        for xs in itertools.product(*env_doms):
            xv = {v.name: x for v, x in zip(spec.env_vars, xs, strict=True)}
            val = {**cur(sv), **nxt(xv)}
            if not _holds(spec, "env_trans", val, lows):
                continue
            m = compiled.sys_node[s, _x_index(compiled, xv)]
            s2 = int(strategy.move[g, m]) if m >= 0 else -1
            if s2 < 0:
                raise CheckError(f"state {sv}, input {xv}: no move (rho_e holds)")
            v2 = compiled.decode(s2)
            if any(v2[v.name] != xv[v.name] for v in spec.env_vars):
                raise CheckError(f"state {sv}: move changes the inputs chosen by the environment")
            if not _holds(spec, "sys_trans", {**val, **nxt(v2)}, lows):
                raise CheckError(f"state {sv}, input {xv}: move to {v2} violates sys_trans")
            edges.append((me, visit(s2, g)))
    keys = list(states)
    n_p = len(keys)
    if n_p == 0:  # no initial input allowed by env_init: vacuously winning
        return {"product_nodes": 0, "product_edges": 0, "initial_inputs": n_init}
    node_val = [compiled.decode(s) for s, _ in keys]
    lv = lambda sec: np.array(
        [[bool(eval_scalar(f, cur(d), lows)) for d in node_val] for f in getattr(spec, sec)],
        dtype=bool,
    ).reshape(-1, n_p)
    je, js = _goals(lv("env_liveness"), n_p), _goals(lv("sys_liveness"), n_p)
    e = np.array(edges, np.int64).reshape(-1, 2)
    _liveness(n_p, e[:, 0], e[:, 1], np.arange(n_p), je, js, "spec strategy")
    return {"product_nodes": n_p, "product_edges": len(edges), "initial_inputs": n_init}
