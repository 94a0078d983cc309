"""Durative actions as tables of literals, grounded against the logical store.

A durative action of the domain becomes an `ActionSchema`: its conditions at start, over all and
at end, and its effects at start and at end, each a tuple of `Literal`s over the parameters.
Grounding with a plan item's arguments gives the sets R (requirements) and E (effects) of the
thesis' action unit <t, rho, R, E> (section 5.3.1). Only conjunctions of (negated) predicates
are accepted, the fragment PlanSys2 executes too; anything else raises naming the action.
"""

import dataclasses
import itertools
from collections.abc import Iterable

import unified_planning.model as upm

Fact = tuple[str, tuple[str, ...]]
WHEN_CONDITION = ("at_start", "over_all", "at_end")
WHEN_EFFECT = ("at_start", "at_end")


@dataclasses.dataclass(frozen=True)
class Literal:
    """A (negated) predicate whose arguments are parameter indices (int) or constants (str)."""

    positive: bool
    predicate: str
    args: tuple[int | str, ...]

    def ground(self, binding: tuple[str, ...]) -> Fact:
        return self.predicate, tuple(binding[a] if isinstance(a, int) else a for a in self.args)


@dataclasses.dataclass(frozen=True)
class ActionSchema:
    """A durative action: parameters, conditions and effects by time point.

    Attributes:
      name: action name.
      parameters: (name, PDDL type) pairs.
      conditions: {"at_start" | "over_all" | "at_end": literals}.
      effects: {"at_start" | "at_end": literals}.
    """

    name: str
    parameters: tuple[tuple[str, str], ...]
    conditions: dict[str, tuple[Literal, ...]]
    effects: dict[str, tuple[Literal, ...]]

    def ground_conditions(self, when: str, args: tuple[str, ...]) -> list[tuple[bool, Fact]]:
        return [(lit.positive, lit.ground(args)) for lit in self.conditions[when]]

    def ground_effects(self, when: str, args: tuple[str, ...]) -> tuple[list[Fact], list[Fact]]:
        """Returns (add, delete) facts of the effects at `when`."""
        lits = self.effects[when]
        return (
            [lit.ground(args) for lit in lits if lit.positive],
            [lit.ground(args) for lit in lits if not lit.positive],
        )

    def all_conditions(self, args) -> list[tuple[bool, Fact]]:
        return [c for w in WHEN_CONDITION for c in self.ground_conditions(w, args)]

    def all_effects(self, args) -> tuple[set[Fact], set[Fact]]:
        add, dele = set(), set()
        for w in WHEN_EFFECT:
            a, d = self.ground_effects(w, args)
            add |= set(a)
            dele |= set(d)
        return add, dele


def _literals(node, params: dict[str, int], where: str) -> list[Literal]:
    if node.is_and():
        return [lit for arg in node.args for lit in _literals(arg, params, where)]
    positive = True
    if node.is_not():
        positive, node = False, node.arg(0)
    if not node.is_fluent_exp():
        raise ValueError(f"{where}: only conjunctions of predicates are executable, got {node}")
    args = []
    for a in node.args:
        if a.is_parameter_exp():
            args.append(params[a.parameter().name])
        elif a.is_object_exp():
            args.append(a.object().name)
        else:
            raise ValueError(f"{where}: unsupported argument {a}")
    return [Literal(positive, node.fluent().name, tuple(args))]


def _when(interval) -> str:
    lo, up = interval.lower, interval.upper
    if lo.is_from_start() and up.is_from_start():
        return "at_start"
    if lo.is_from_end() and up.is_from_end():
        return "at_end"
    return "over_all"


def action_schemas(domain: upm.Problem) -> dict[str, ActionSchema]:
    """Extracts every durative action of `domain` as an `ActionSchema`.

    Raises:
      ValueError: an action that is not durative, or uses conditional effects, numeric fluents
        or non-literal conditions (message names the action).
    """
    out = {}
    for action in domain.actions:
        if not isinstance(action, upm.DurativeAction):
            raise ValueError(f"action {action.name}: only durative actions are executed")
        params = {p.name: i for i, p in enumerate(action.parameters)}
        conds: dict[str, list[Literal]] = {w: [] for w in WHEN_CONDITION}
        for interval, nodes in action.conditions.items():
            for node in nodes:
                conds[_when(interval)] += _literals(node, params, f"action {action.name}")
        effs: dict[str, list[Literal]] = {w: [] for w in WHEN_EFFECT}
        for timing, effects in action.effects.items():
            when = "at_start" if timing.is_from_start() else "at_end"
            for eff in effects:
                if eff.is_conditional() or not eff.value.is_bool_constant():
                    raise ValueError(f"action {action.name}: unsupported effect {eff}")
                (lit,) = _literals(eff.fluent, params, f"action {action.name}")
                effs[when].append(Literal(eff.value.bool_constant_value(), lit.predicate, lit.args))
        out[action.name] = ActionSchema(
            action.name,
            tuple((p.name, p.type.name) for p in action.parameters),
            {k: tuple(v) for k, v in conds.items()},
            {k: tuple(v) for k, v in effs.items()},
        )
    return out


def relaxed_reachable(
    schemas: dict[str, ActionSchema],
    objects_by_type: dict[str, list[str]],
    facts: Iterable[Fact],
) -> set[Fact]:
    """Facts reachable when deletes are ignored (the delete relaxation's fixed point).

    A goal fact outside this set can never be reached, which gives a clear message without
    waiting for a planner's timeout.

    Args:
      schemas: the domain's actions.
      objects_by_type: {PDDL type: objects of that type or a subtype}.
      facts: the initial state.
    """
    reached = set(facts)
    groundings = {
        name: list(itertools.product(*(objects_by_type.get(t, []) for _, t in s.parameters)))
        for name, s in schemas.items()
    }
    changed = True
    while changed:
        changed = False
        for name, schema in schemas.items():
            needs = [lit for w in WHEN_CONDITION for lit in schema.conditions[w] if lit.positive]
            adds = [lit for w in WHEN_EFFECT for lit in schema.effects[w] if lit.positive]
            for args in groundings[name]:
                if all(lit.ground(args) in reached for lit in needs):
                    new = {lit.ground(args) for lit in adds} - reached
                    if new:
                        reached |= new
                        changed = True
    return reached
