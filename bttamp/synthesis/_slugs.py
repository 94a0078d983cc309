"""Read and write the *structured slugs* text format.

    [INPUT]            one variable per line: `name` (Boolean) or `name:lo...hi` (integer)
    [OUTPUT]
    [ENV_INIT] [SYS_INIT] [ENV_TRANS] [SYS_TRANS]     one conjunct per line
    [ENV_LIVENESS] [SYS_LIVENESS]                     one goal per line

Formulas: `!`, `&`, `|`, `^`, `->`, `<->`, `=`, `!=`, `<`, `<=`, `>`, `>=`, `+`, `-`,
parentheses, `TRUE`/`FALSE`, integers, and primed variables `x'`. Precedence from loosest:
`<->`, `->` (right associative), `|`, `^`, `&`, `!`, comparisons, `+ -`. `#` starts a comment.
Errors are `SlugsSyntaxError` naming `file:line`. `Table` atoms are written out as one line per
assignment of their unprimed variables: `(x = 1 & y = 0) -> (disjunction of the primed rows)`.
"""

from __future__ import annotations

import itertools
import re

import numpy as np

from bttamp.synthesis._expr import Const, Expr, Op, Table, Var, conj, disj
from bttamp.synthesis._spec import Spec, Variable

_SECTIONS = {
    "ENV_INIT": "env_init",
    "SYS_INIT": "sys_init",
    "ENV_TRANS": "env_trans",
    "SYS_TRANS": "sys_trans",
    "ENV_LIVENESS": "env_liveness",
    "SYS_LIVENESS": "sys_liveness",
}
_TOKEN = re.compile(r"\s*(<->|->|!=|<=|>=|[()!&|^=<>+\-]|[A-Za-z_][A-Za-z0-9_.@]*'?|\d+)")
_CMP = {"=": "eq", "!=": "ne", "<": "lt", "<=": "le", ">": "gt", ">=": "ge"}


class SlugsSyntaxError(ValueError):
    """A structured-slugs syntax or declaration error; the message starts with file:line."""


class _Parser:
    def __init__(self, text: str, where: str, variables: dict[str, Variable]):
        self.where, self.vars = where, variables
        self.toks, pos = [], 0
        text = text.rstrip()
        while pos < len(text):
            m = _TOKEN.match(text, pos)
            if not m:
                self.fail(f"unexpected character {text[pos:].strip()[:1]!r}")
            self.toks.append(m.group(1))
            pos = m.end()
        self.i = 0

    def fail(self, msg):
        raise SlugsSyntaxError(f"{self.where}: {msg}")

    def peek(self):
        return self.toks[self.i] if self.i < len(self.toks) else None

    def take(self, want=None):
        t = self.peek()
        if t is None or (want is not None and t != want):
            self.fail(f"expected {want or 'an expression'}, found {t or 'end of line'}")
        self.i += 1
        return t

    def parse(self) -> Expr:
        e = self.iff()
        if self.peek() is not None:
            self.fail(f"unexpected {self.peek()!r}")
        return e

    def iff(self):
        e = self.implies()
        while self.peek() == "<->":
            self.take()
            e = Op("iff", (e, self.implies()))
        return e

    def implies(self):
        e = self.or_()
        if self.peek() == "->":
            self.take()
            return Op("implies", (e, self.implies()))
        return e

    def _left(self, tok, op, sub):
        e = sub()
        while self.peek() == tok:
            self.take()
            e = Op(op, (e, sub()))
        return e

    def or_(self):
        return self._left("|", "or", self.xor)

    def xor(self):
        return self._left("^", "xor", self.and_)

    def and_(self):
        return self._left("&", "and", self.not_)

    def not_(self):
        if self.peek() == "!":
            self.take()
            return Op("not", (self.not_(),))
        return self.cmp()

    def cmp(self):
        e = self.arith()
        if self.peek() in _CMP:
            op = _CMP[self.take()]
            e = Op(op, (e, self.arith()))
        return e

    def arith(self):
        e = self.atom()
        while self.peek() in ("+", "-"):
            op = "add" if self.take() == "+" else "sub"
            e = Op(op, (e, self.atom()))
        return e

    def atom(self):
        t = self.take()
        if t == "(":
            e = self.iff()
            self.take(")")
            return e
        if t in ("TRUE", "FALSE"):
            return Const(int(t == "TRUE"), boolean=True)
        if t.isdigit():
            return Const(int(t))
        if t[0].isalpha() or t[0] == "_":
            name, primed = t.rstrip("'"), t.endswith("'")
            if name not in self.vars:
                self.fail(f"undeclared variable {name!r}")
            return Var(name, primed)
        self.fail(f"unexpected {t!r}")


def parse_slugs(text: str, filename: str = "<slugs>") -> Spec:
    """Parse structured-slugs text into a Spec.

    Raises:
      SlugsSyntaxError: with `filename:line` of the first error.
    """
    spec = Spec()
    section = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        where = f"{filename}:{lineno}"
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"\[([A-Z_]+)\]", line)
        if m:
            section = m.group(1)
            if section not in ("INPUT", "OUTPUT") and section not in _SECTIONS:
                raise SlugsSyntaxError(f"{where}: unknown section [{section}]")
            continue
        if section is None:
            raise SlugsSyntaxError(f"{where}: text before the first [SECTION] header")
        if section in ("INPUT", "OUTPUT"):
            m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_.@]*)(?:\s*:\s*(\d+)\s*\.\.\.\s*(\d+))?", line)
            if not m:
                raise SlugsSyntaxError(f"{where}: expected `name` or `name:lo...hi`, got {line!r}")
            name, lo, hi = m.group(1), m.group(2), m.group(3)
            v = Variable(name, 0, 1, True) if lo is None else Variable(name, int(lo), int(hi))
            try:
                spec._declare(spec.env_vars if section == "INPUT" else spec.sys_vars, v)
            except ValueError as e:
                raise SlugsSyntaxError(f"{where}: {e}") from None
            continue
        expr = _Parser(line, where, spec.variables).parse()
        spec.add(_SECTIONS[section], expr, origin=where)
    try:
        spec.validate()
    except ValueError as e:
        raise SlugsSyntaxError(str(e)) from None
    return spec


def read_slugs(path) -> Spec:
    """Parse a structured-slugs file."""
    with open(path) as fh:
        return parse_slugs(fh.read(), str(path))


_PREC = {
    "iff": 1,
    "implies": 2,
    "or": 3,
    "xor": 4,
    "and": 5,
    "not": 6,
    "eq": 7,
    "ne": 7,
    "lt": 7,
    "le": 7,
    "gt": 7,
    "ge": 7,
    "add": 8,
    "sub": 8,
}
_SYM = {
    "iff": "<->",
    "implies": "->",
    "or": "|",
    "xor": "^",
    "and": "&",
    "eq": "=",
    "ne": "!=",
    "lt": "<",
    "le": "<=",
    "gt": ">",
    "ge": ">=",
    "add": "+",
    "sub": "-",
}


def format_expr(e: Expr, variables: dict[str, Variable]) -> str:
    """Structured-slugs text of a formula (Tables expanded into a disjunction)."""
    if isinstance(e, Table):
        e = _table_to_expr(e, variables)
    if isinstance(e, Const):
        return ("TRUE" if e.value else "FALSE") if e.boolean else str(e.value)
    if isinstance(e, Var):
        return e.name + ("'" if e.primed else "")
    assert isinstance(e, Op)
    p = _PREC[e.op]
    sub = lambda x, right=False: _paren(x, p, variables, right, e.op)
    if e.op == "not":  # always parenthesised: tools differ on `!` against comparisons
        a = e.args[0]
        return "!" + (
            f"({format_expr(a, variables)})"
            if isinstance(a, Op | Table)
            else format_expr(a, variables)
        )
    return f"{sub(e.args[0])} {_SYM[e.op]} {sub(e.args[1], True)}"


def _paren(x, p, variables, right, op):
    s = format_expr(x, variables)
    if isinstance(x, Table):
        return f"({s})"
    xp = _PREC.get(x.op, 9) if isinstance(x, Op) else 9
    same_ok = (
        op in ("and", "or", "xor")
        or (op in ("add", "sub") and not right)
        or (op == "implies" and right)
    )
    if xp < p or (xp == p and not same_ok):
        return f"({s})"
    return s


def _eq(v: Var, value: int, variables) -> Expr:
    var = variables[v.name]
    if var.boolean:
        return v if value else Op("not", (v,))
    return Op("eq", (v, Const(int(value))))


def _table_to_expr(t: Table, variables) -> Expr:
    lows = [variables[v.name].lo for v in t.vars]
    rows = [
        conj([_eq(v, lo + int(i), variables) for v, lo, i in zip(t.vars, lows, idx, strict=True)])
        for idx in np.argwhere(t.table)
    ]
    return disj(rows)


def _table_lines(t: Table, variables) -> list[Expr]:
    """One `cond -> rows` formula per assignment of the Table's unprimed variables."""
    cur = [i for i, v in enumerate(t.vars) if not v.primed]
    if not cur or len(cur) == len(t.vars):
        return [_table_to_expr(t, variables)]
    nxt = [i for i in range(len(t.vars)) if i not in cur]
    tab = np.moveaxis(t.table, cur + nxt, list(range(len(t.vars))))
    out = []
    for idx in itertools.product(*[range(t.table.shape[i]) for i in cur]):
        cond = conj(
            [
                _eq(t.vars[i], variables[t.vars[i].name].lo + k, variables)
                for i, k in zip(cur, idx, strict=True)
            ]
        )
        sub = Table(tuple(t.vars[i] for i in nxt), tab[idx])
        out.append(Op("implies", (cond, _table_to_expr(sub, variables))))
    return out


def write_slugs(spec: Spec) -> str:
    """Structured-slugs text of `spec` (top-level Tables become one line per condition)."""
    spec.validate()
    variables = spec.variables
    decl = lambda v: v.name if v.boolean else f"{v.name}:{v.lo}...{v.hi}"
    lines = ["[INPUT]", *map(decl, spec.env_vars), "", "[OUTPUT]", *map(decl, spec.sys_vars)]
    for head, sec in _SECTIONS.items():
        lines += ["", f"[{head}]"]
        for f in getattr(spec, sec):
            parts = (
                _table_lines(f, variables)
                if isinstance(f, Table) and sec.endswith("trans")
                else [f]
            )
            lines += [format_expr(x, variables) for x in parts]
    return "\n".join(lines) + "\n"
