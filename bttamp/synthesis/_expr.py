"""Formulas over finite-domain variables: an AST, Python operators, and dense numpy evaluation.

A formula is a tree of `Expr` nodes over integer variables with bounded ranges (booleans are
integers in {0, 1}). Primed variables (`x.next`, slugs `x'`) name the next-state value. Besides
the usual Boolean, comparison and `+`/`-` nodes there is `Table`: a predicate given by a dense
boolean array indexed by the values of some (possibly primed) variables. Tables are how large
random-looking relations (the TO-feasibility table of the keyframe game) enter a specification
without being expanded into a disjunction.

`grid_eval` evaluates a formula on a broadcast grid (one numpy axis per variable occurrence),
which is the explicit compiler's only view of the semantics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_BOOL_OPS = ("not", "and", "or", "implies", "iff", "xor")
_CMP_OPS = ("eq", "ne", "lt", "le", "gt", "ge")
_ARITH_OPS = ("add", "sub")


def _wrap(x) -> Expr:
    if isinstance(x, Expr):
        return x
    if isinstance(x, bool | np.bool_):
        return Const(int(bool(x)), boolean=True)
    if isinstance(x, int | np.integer):
        return Const(int(x))
    raise TypeError(f"cannot use {x!r} of type {type(x).__name__} in a formula")


class Expr:
    """Base class of formula nodes; Python operators build larger formulas."""

    def __and__(self, other):
        return Op("and", (self, _wrap(other)))

    def __rand__(self, other):
        return Op("and", (_wrap(other), self))

    def __or__(self, other):
        return Op("or", (self, _wrap(other)))

    def __ror__(self, other):
        return Op("or", (_wrap(other), self))

    def __xor__(self, other):
        return Op("xor", (self, _wrap(other)))

    def __invert__(self):
        return Op("not", (self,))

    def implies(self, other) -> Expr:
        """`self -> other`."""
        return Op("implies", (self, _wrap(other)))

    def iff(self, other) -> Expr:
        """`self <-> other`."""
        return Op("iff", (self, _wrap(other)))

    def __eq__(self, other):  # type: ignore[override]
        return Op("eq", (self, _wrap(other)))

    def __ne__(self, other):  # type: ignore[override]
        return Op("ne", (self, _wrap(other)))

    def __lt__(self, other):
        return Op("lt", (self, _wrap(other)))

    def __le__(self, other):
        return Op("le", (self, _wrap(other)))

    def __gt__(self, other):
        return Op("gt", (self, _wrap(other)))

    def __ge__(self, other):
        return Op("ge", (self, _wrap(other)))

    def __add__(self, other):
        return Op("add", (self, _wrap(other)))

    def __radd__(self, other):
        return Op("add", (_wrap(other), self))

    def __sub__(self, other):
        return Op("sub", (self, _wrap(other)))

    def __rsub__(self, other):
        return Op("sub", (_wrap(other), self))

    def __bool__(self):
        raise TypeError("a formula has no truth value in Python; use &, |, ~ instead of and/or/not")

    __hash__ = object.__hash__


@dataclass(frozen=True, eq=False)
class Const(Expr):
    """An integer or Boolean constant."""

    value: int
    boolean: bool = False


@dataclass(frozen=True, eq=False)
class Var(Expr):
    """A variable occurrence; `primed` reads its next-state value."""

    name: str
    primed: bool = False

    @property
    def next(self) -> Var:
        """The primed (next-state) occurrence of this variable."""
        if self.primed:
            raise ValueError(f"variable {self.name!r} is already primed")
        return Var(self.name, True)


@dataclass(frozen=True, eq=False)
class Op(Expr):
    """An operator node: Boolean (`not and or implies iff xor`), comparison or `add`/`sub`."""

    op: str
    args: tuple[Expr, ...]


@dataclass(frozen=True, eq=False)
class Table(Expr):
    """A predicate given by a dense boolean table.

    `table[v_0 - lo_0, ..., v_{n-1} - lo_{n-1}]` is the truth value when variable occurrence
    `vars[i]` has value `v_i` (`lo_i` is that variable's lower bound in the spec).

    Attributes:
      vars: the variable occurrences indexing the axes, primed or not.
      table: bool array, one axis per entry of `vars`, each as long as that variable's domain.
    """

    vars: tuple[Var, ...]
    table: np.ndarray = field(repr=False)


def conj(items) -> Expr:
    """The conjunction of `items` (TRUE when empty)."""
    items = [_wrap(i) for i in items]
    if not items:
        return Const(1, boolean=True)
    out = items[0]
    for it in items[1:]:
        out = out & it
    return out


def disj(items) -> Expr:
    """The disjunction of `items` (FALSE when empty)."""
    items = [_wrap(i) for i in items]
    if not items:
        return Const(0, boolean=True)
    out = items[0]
    for it in items[1:]:
        out = out | it
    return out


def occurrences(e: Expr) -> set[tuple[str, bool]]:
    """The set of (name, primed) variable occurrences in `e`."""
    if isinstance(e, Var):
        return {(e.name, e.primed)}
    if isinstance(e, Table):
        return {(v.name, v.primed) for v in e.vars}
    if isinstance(e, Op):
        out: set[tuple[str, bool]] = set()
        for a in e.args:
            out |= occurrences(a)
        return out
    return set()


def grid_eval(e: Expr, grids: dict[tuple[str, bool], np.ndarray], lows: dict[str, int]):
    """Evaluate `e` on broadcast grids.

    Args:
      e: the formula.
      grids: (name, primed) -> integer array of that occurrence's values, shaped to broadcast
        against the other occurrences (one axis each).
      lows: name -> lower bound of the variable's range (to index `Table`s).

    Returns:
      A numpy array (bool for predicates, int64 for terms) of the broadcast shape of the
      occurrences used in `e`.
    """
    if isinstance(e, Const):
        return np.bool_(e.value) if e.boolean else np.int64(e.value)
    if isinstance(e, Var):
        return grids[(e.name, e.primed)]
    if isinstance(e, Table):
        idx = tuple(grids[(v.name, v.primed)] - lows[v.name] for v in e.vars)
        return e.table[idx]
    assert isinstance(e, Op)
    a = [grid_eval(x, grids, lows) for x in e.args]
    op = e.op
    if op in _BOOL_OPS:
        a = [np.asarray(x).astype(bool) if np.asarray(x).dtype != bool else x for x in a]
        if op == "not":
            return ~a[0]
        if op == "and":
            return a[0] & a[1]
        if op == "or":
            return a[0] | a[1]
        if op == "implies":
            return ~a[0] | a[1]
        if op == "iff":
            return a[0] == a[1]
        return a[0] != a[1]
    if op in _ARITH_OPS:
        return a[0] + a[1] if op == "add" else a[0] - a[1]
    a = [np.asarray(x).astype(np.int64) for x in a]
    return {
        "eq": np.equal,
        "ne": np.not_equal,
        "lt": np.less,
        "le": np.less_equal,
        "gt": np.greater,
        "ge": np.greater_equal,
    }[op](a[0], a[1])
