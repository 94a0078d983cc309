"""A bridge to the `omega` GR(1) solver (BDDs via `dd.cudd`): a second implementation.

Used as a test oracle and as the symbolic baseline in the benchmarks. `omega` is optional
(`pip install omega==0.4.0 dd==0.6.0`); importing this module without it raises ImportError.

Formulas are translated node by node: connectives become BDD operations, comparisons and
arithmetic become omega expressions (`x' = y + 1`), and `Table` nodes become BDDs built bottom
up from their truth table (one `ite` per distinct sub-function). The game
uses omega's Mealy, `EnvInit => (SysInit /\\ Win)` reading with `\\A \\E` initial
quantification, which is the slugs semantics `compile_spec` implements.
"""

from __future__ import annotations

import time

import numpy as np
from omega.games import gr1
from omega.symbolic import temporal as trl

from bttamp.synthesis._expr import Const, Expr, Op, Table, Var
from bttamp.synthesis._spec import Spec

_TLA = {"eq": "=", "ne": "#", "lt": "<", "le": "<=", "gt": ">", "ge": ">=", "add": "+", "sub": "-"}


def _term(e: Expr) -> str:
    if isinstance(e, Const):
        return str(int(e.value))
    if isinstance(e, Var):
        return e.name + ("'" if e.primed else "")
    if isinstance(e, Op) and e.op in ("add", "sub"):
        return f"({_term(e.args[0])} {_TLA[e.op]} {_term(e.args[1])})"
    raise TypeError(f"not an integer term: {e!r}")


def _table_bdd(t: Table, aut, lows) -> object:
    b = aut.bdd
    bits = []  # (level, name, axis, bit)
    for axis, v in enumerate(t.vars):
        info = aut.vars[v.name + ("'" if v.primed else "")]
        for k, name in enumerate(info["bitnames"]):
            bits.append((b.level_of_var(name), name, axis, k))
    bits.sort()
    # truth table over bits in level order (top first); out-of-domain values are False
    widths = [sum(1 for x in bits if x[2] == a) for a in range(len(t.vars))]
    tab = np.zeros([1 << w for w in widths], dtype=bool)
    sl = tuple(
        slice(lows[v.name], lows[v.name] + s) for v, s in zip(t.vars, t.table.shape, strict=True)
    )
    tab[sl] = t.table
    # value index of a bit assignment, in level order
    n = len(bits)
    codes = np.arange(1 << n, dtype=np.int64)
    flat = np.zeros((len(t.vars), 1 << n), dtype=np.int64)
    for pos, (_, _, axis, k) in enumerate(bits):
        bit = (codes >> (n - 1 - pos)) & 1
        flat[axis] |= bit << k
    idx = np.ravel_multi_index(tuple(flat), tab.shape)
    leaves = tab.reshape(-1)[idx]
    nodes = [b.false, b.true]
    ids = leaves.astype(np.int64)
    for pos in range(n - 1, -1, -1):
        pairs = ids.reshape(-1, 2)
        uniq, inv = np.unique(pairs, axis=0, return_inverse=True)
        name = bits[pos][1]
        new_ids = np.empty(len(uniq), dtype=np.int64)
        for r, (lo, hi) in enumerate(uniq):
            if lo == hi:
                new_ids[r] = lo
            else:
                nodes.append(b.ite(b.var(name), nodes[hi], nodes[lo]))
                new_ids[r] = len(nodes) - 1
        ids = new_ids[inv.reshape(-1)]
    return nodes[int(ids[0])]


def to_bdd(e: Expr, aut, lows):
    """The BDD of formula `e` in omega automaton `aut`."""
    if isinstance(e, Const):
        return aut.true if e.value else aut.false
    if isinstance(e, Var):
        return aut.add_expr(f"{_term(e)} # 0")
    if isinstance(e, Table):
        return _table_bdd(e, aut, lows)
    assert isinstance(e, Op)
    if e.op in _TLA and e.op not in ("add", "sub"):
        return aut.add_expr(f"{_term(e.args[0])} {_TLA[e.op]} {_term(e.args[1])}")
    a = [to_bdd(x, aut, lows) for x in e.args]
    if e.op == "not":
        return ~a[0]
    if e.op == "and":
        return a[0] & a[1]
    if e.op == "or":
        return a[0] | a[1]
    if e.op == "implies":
        return ~a[0] | a[1]
    if e.op == "iff":
        return ~(a[0] ^ a[1])
    if e.op == "xor":
        return a[0] ^ a[1]
    raise TypeError(f"cannot translate {e!r}")


def to_omega(spec: Spec):
    """Translate `spec` into an omega `temporal.Automaton` ready for `gr1`."""
    spec.validate()
    aut = trl.Automaton()
    aut.declare_variables(**{v.name: (v.lo, v.hi) for v in spec.env_vars + spec.sys_vars})
    aut.varlist = {"env": [v.name for v in spec.env_vars], "sys": [v.name for v in spec.sys_vars]}
    lows = {v.name: v.lo for v in spec.env_vars + spec.sys_vars}
    conj = lambda sec: _and([to_bdd(f, aut, lows) for f in getattr(spec, sec)], aut)
    ev, sv = aut.varlist["env"], aut.varlist["sys"]
    type_all = aut.to_bdd(aut.type_action_for(ev + sv)) if ev + sv else aut.true
    inv = aut.exist([v + "'" for v in ev + sv], type_all) if ev + sv else aut.true
    aut.init["env"] = conj("env_init") & (aut.exist(sv, inv) if sv else inv)
    aut.init["sys"] = conj("sys_init") & inv
    aut.action["env"] = conj("env_trans") & aut.exist([v + "'" for v in sv], type_all)
    aut.action["sys"] = conj("sys_trans") & type_all
    live_e = [to_bdd(f, aut, lows) for f in spec.env_liveness] or [aut.true]
    live_s = [to_bdd(f, aut, lows) for f in spec.sys_liveness] or [aut.true]
    aut.win["<>[]"] = [~g for g in live_e]
    aut.win["[]<>"] = live_s
    aut.qinit = r"\A \E"
    aut.moore = False
    aut.plus_one = False
    aut.build()
    aut.type_invariant = inv
    return aut


def _and(items, aut):
    out = aut.true
    for it in items:
        out &= it
    return out


def omega_solve(spec: Spec, winning_set: bool = True) -> dict:
    """Solve `spec` with omega.

    Returns:
      {"realizable": bool, "win": set of tuples of values (env then sys vars, declaration
      order) in the winning set (if winning_set), "t_build": s, "t_solve": s}.
    """
    t0 = time.perf_counter()
    aut = to_omega(spec)
    t1 = time.perf_counter()
    z, _, _ = gr1.solve_streett_game(aut)
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        ok = bool(gr1.is_realizable(z, aut))
    t2 = time.perf_counter()
    out = {"realizable": ok, "t_build": t1 - t0, "t_solve": t2 - t1}
    if winning_set:
        names = [v.name for v in spec.env_vars + spec.sys_vars]
        care = set(names)
        out["win"] = {
            tuple(d[k] for k in names)
            for d in aut.pick_iter(z & aut.type_invariant, care_vars=care)
        }
    return out
