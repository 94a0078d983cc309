"""The logical store: named instances with their PDDL types, and ground predicate facts.

It is the symbolic half of the knowledge base (thesis Fig. 5.2): problems are generated from it,
and the executor checks action conditions against it and applies action effects to it. Every
fact is type-checked against the predicate declarations of the knowledge schema. A lock makes it
safe to update from a perception thread while the executor reads it.
"""

import threading
from collections.abc import Iterable, Mapping

from bttamp.manipulation.knowledge._document import KnowledgeCell, PredicateSignature
from bttamp.manipulation.knowledge._pddl_types import is_subtype, pddl_constants

Fact = tuple[str, tuple[str, ...]]


class LogicalStore:
    """Instances (name -> PDDL type) and the set of true ground facts.

    Args:
      predicates: {name: signature} of the declared predicates.
      instances: {name: PDDL type} of the known instances.
      facts: initially true facts.
    """

    def __init__(
        self,
        predicates: Mapping[str, PredicateSignature],
        instances: Mapping[str, str] = (),
        facts: Iterable[Fact] = (),
    ):
        self._lock = threading.RLock()
        self.predicates = dict(predicates)
        self._instances: dict[str, str] = dict(instances)
        self._facts: set[Fact] = set()
        for fact in facts:
            self.add_fact(*fact)

    @classmethod
    def from_cell(cls, cell: KnowledgeCell) -> "LogicalStore":
        """Builds the store from a decoded knowledge document (its facts, not its goal)."""
        instances = {name: obj.ELEMENT for name, obj in cell.instances.items()}
        return cls(cell.predicates, instances, cell.facts)

    # instances
    def add_instance(self, name: str, pddl_type: str) -> None:
        """Adds an instance. Raises ValueError if it exists with another type, KeyError if
        the type is unknown."""
        is_subtype(pddl_type, "object")  # raises KeyError for unknown types
        with self._lock:
            old = self._instances.get(name)
            if old is not None and old != pddl_type:
                raise ValueError(f"instance {name!r} exists as a {old}, not a {pddl_type}")
            self._instances[name] = pddl_type

    def remove_instance(self, name: str) -> None:
        """Removes an instance and every fact that mentions it."""
        with self._lock:
            self._instances.pop(name)
            self._facts = {f for f in self._facts if name not in f[1]}

    def instances(self) -> dict[str, str]:
        """Returns a copy of {name: PDDL type}."""
        with self._lock:
            return dict(self._instances)

    def type_of(self, name: str) -> str:
        if name in pddl_constants():
            return pddl_constants()[name]
        with self._lock:
            if name not in self._instances:
                raise KeyError(f"unknown instance {name!r}; known: {sorted(self._instances)}")
            return self._instances[name]

    # facts
    def check_fact(self, predicate: str, args: tuple[str, ...]) -> None:
        """Raises ValueError (naming predicate, parameter and type) if the fact is ill-typed."""
        sig = self.predicates.get(predicate)
        if sig is None:
            raise ValueError(
                f"undeclared predicate {predicate!r}; declared: {sorted(self.predicates)}"
            )
        if len(args) != len(sig.parameters):
            raise ValueError(f"({predicate} ...) takes {sig.types}, got {args}")
        for arg, (pname, ptype) in zip(args, sig.parameters, strict=True):
            try:
                got = self.type_of(arg)
            except KeyError as err:
                raise ValueError(f"({predicate} ...): {err.args[0]}") from None
            if not is_subtype(got, ptype):
                raise ValueError(
                    f"({predicate} ...): ?{pname} must be a {ptype}, {arg!r} is a {got}"
                )

    def add_fact(self, predicate: str, args: Iterable[str]) -> None:
        args = tuple(args)
        self.check_fact(predicate, args)
        with self._lock:
            self._facts.add((predicate, args))

    def remove_fact(self, predicate: str, args: Iterable[str]) -> None:
        """Removes a fact (no error if it was false)."""
        with self._lock:
            self._facts.discard((predicate, tuple(args)))

    def holds(self, predicate: str, args: Iterable[str]) -> bool:
        with self._lock:
            return (predicate, tuple(args)) in self._facts

    def facts(self) -> frozenset[Fact]:
        """Returns a snapshot of the true facts."""
        with self._lock:
            return frozenset(self._facts)

    def apply(self, add: Iterable[Fact] = (), delete: Iterable[Fact] = ()) -> None:
        """Applies effects atomically: deletes first, then adds (PDDL semantics)."""
        add, delete = list(add), list(delete)
        for p, a in add:
            self.check_fact(p, tuple(a))
        with self._lock:
            self._facts -= {(p, tuple(a)) for p, a in delete}
            self._facts |= {(p, tuple(a)) for p, a in add}
