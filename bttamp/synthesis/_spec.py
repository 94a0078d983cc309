"""GR(1) specifications over finite-domain variables: the Python API.

A specification (Piterman, Pnueli & Sa'ar 2006; thesis §3.2.2) is

    (theta_e and G rho_e and AND_i GF J^e_i)  ->  (theta_s and G rho_s and AND_j GF J^s_j)

with the *structured slugs* reading of turns: in every step the environment picks the next
values x' of its variables seeing the current state (x, y), then the system picks y' seeing
(x, y, x'). `theta_e` may read environment variables only; `rho_e` may read x, y, x';
`rho_s` reads x, y, x', y'; liveness formulas are state predicates.

Example::

    spec = Spec()
    x = spec.env("x", 0, 3)          # integer input x in 0..3
    y = spec.sys("y", 0, 3)
    spec.sys_trans.append(y.next == x.next)
    spec.sys_liveness.append(y == 0)
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bttamp.synthesis._expr import Expr, Var, _wrap, occurrences


@dataclass(frozen=True)
class Variable:
    """A finite-domain variable: integer range lo..hi inclusive, or a Boolean (0..1)."""

    name: str
    lo: int
    hi: int
    boolean: bool = False

    @property
    def size(self) -> int:
        """Number of values."""
        return self.hi - self.lo + 1


SECTIONS = ("env_init", "sys_init", "env_trans", "sys_trans", "env_liveness", "sys_liveness")


@dataclass
class Spec:
    """A GR(1) specification; formula lists are conjunctions (liveness: one goal each).

    Attributes:
      env_vars, sys_vars: declared variables in declaration order.
      env_init ... sys_liveness: lists of formulas, see module docstring.
      origins: section -> list parallel to that section with a text naming where each formula
        came from (e.g. "spec.slugs:12"), used in error messages; may be shorter.
    """

    env_vars: list[Variable] = field(default_factory=list)
    sys_vars: list[Variable] = field(default_factory=list)
    env_init: list[Expr] = field(default_factory=list)
    sys_init: list[Expr] = field(default_factory=list)
    env_trans: list[Expr] = field(default_factory=list)
    sys_trans: list[Expr] = field(default_factory=list)
    env_liveness: list[Expr] = field(default_factory=list)
    sys_liveness: list[Expr] = field(default_factory=list)
    origins: dict[str, list[str]] = field(default_factory=dict)

    # -- declaration -------------------------------------------------------------------------
    def _declare(self, side: list[Variable], v: Variable) -> Var:
        if not v.name.isidentifier():
            raise ValueError(f"variable name {v.name!r} is not an identifier")
        if v.name in self.variables:
            raise ValueError(f"variable {v.name!r} declared twice")
        if v.hi < v.lo:
            raise ValueError(f"variable {v.name!r}: empty range {v.lo}...{v.hi}")
        side.append(v)
        return Var(v.name)

    def env(self, name: str, lo: int = 0, hi: int = 1) -> Var:
        """Declare an environment (input) integer variable with values lo..hi."""
        return self._declare(self.env_vars, Variable(name, lo, hi))

    def sys(self, name: str, lo: int = 0, hi: int = 1) -> Var:
        """Declare a system (output) integer variable with values lo..hi."""
        return self._declare(self.sys_vars, Variable(name, lo, hi))

    def env_bool(self, name: str) -> Var:
        """Declare a Boolean environment variable."""
        return self._declare(self.env_vars, Variable(name, 0, 1, boolean=True))

    def sys_bool(self, name: str) -> Var:
        """Declare a Boolean system variable."""
        return self._declare(self.sys_vars, Variable(name, 0, 1, boolean=True))

    def add(self, section: str, formula, origin: str | None = None) -> None:
        """Append `formula` to `section` (one of SECTIONS), remembering where it came from."""
        if section not in SECTIONS:
            raise ValueError(f"unknown section {section!r}; expected one of {SECTIONS}")
        lst = getattr(self, section)
        org = self.origins.setdefault(section, [])
        org.extend(["?"] * (len(lst) - len(org)))
        lst.append(_wrap(formula))
        org.append(origin or f"{section}[{len(lst) - 1}]")

    # -- queries -----------------------------------------------------------------------------
    @property
    def variables(self) -> dict[str, Variable]:
        """name -> Variable for all declared variables."""
        return {v.name: v for v in self.env_vars + self.sys_vars}

    def origin(self, section: str, i: int) -> str:
        """Where formula `i` of `section` came from."""
        org = self.origins.get(section, [])
        return org[i] if i < len(org) and org[i] != "?" else f"{section}[{i}]"

    def validate(self) -> None:
        """Check that every formula reads only what its section may read.

        Raises:
          ValueError: naming the section, formula origin and offending variable.
        """
        env = {v.name for v in self.env_vars}
        allowed = {
            "env_init": {(n, False) for n in env},
            "sys_init": {(n, False) for n in self.variables},
            "env_trans": {(n, False) for n in self.variables} | {(n, True) for n in env},
            "sys_trans": {(n, p) for n in self.variables for p in (False, True)},
            "env_liveness": {(n, False) for n in self.variables},
            "sys_liveness": {(n, False) for n in self.variables},
        }
        for sec in SECTIONS:
            for i, f in enumerate(getattr(self, sec)):
                for name, primed in sorted(occurrences(f)):
                    if name not in self.variables:
                        raise ValueError(f"{self.origin(sec, i)}: undeclared variable {name!r}")
                    if (name, primed) not in allowed[sec]:
                        what = f"{name}'" if primed else name
                        raise ValueError(
                            f"{self.origin(sec, i)}: {sec} may not read {what!r} "
                            "(init and liveness are state predicates; env_init reads inputs "
                            "only; env_trans may not read primed outputs)"
                        )
