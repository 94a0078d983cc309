"""The PDDL domain, its check against the knowledge schema, and problems generated from the
knowledge base (thesis Fig. 5.2: the database populates the PDDL problem at run time).

Parsing and writing PDDL is done by `unified-planning`; this module only adds messages that
name the file at fault and the schema consistency check.
"""

import os
import pathlib
from collections.abc import Iterable

import unified_planning.model as upm
from unified_planning.io import PDDLReader, PDDLWriter
from unified_planning.shortcuts import get_environment

from bttamp.manipulation.knowledge import (
    LogicalStore,
    PredicateSignature,
    pddl_constants,
    pddl_type_parents,
)

DOMAIN_PATH = pathlib.Path(__file__).with_name("electromechanical.pddl")

get_environment().credits_stream = None  # engines print their credits otherwise


class PddlError(ValueError):
    """A PDDL text could not be parsed, or disagrees with the knowledge schema."""


def _parse(domain: str | os.PathLike, problem: str | os.PathLike | None = None) -> upm.Problem:
    reader = PDDLReader()
    try:
        if problem is None:
            return reader.parse_problem(str(domain))
        return reader.parse_problem(str(domain), str(problem))
    except Exception as err:  # pyparsing and UP raise many types; all mean "invalid PDDL"
        files = str(domain) if problem is None else f"{domain} / {problem}"
        raise PddlError(f"invalid PDDL in {files}: {type(err).__name__}: {err}") from err


def check_against_schema(domain: upm.Problem, predicates: dict[str, PredicateSignature]) -> None:
    """Raises PddlError unless the domain's types, constants and predicates are the schema's.

    Args:
      domain: a parsed domain.
      predicates: the knowledge cell's predicate declarations.
    """
    problems = []
    parents = pddl_type_parents()
    for t in domain.user_types:
        father = t.father.name if t.father is not None else "object"
        if parents.get(t.name) != father:
            problems.append(
                f"type {t.name} - {father}: schema has {t.name} - {parents.get(t.name)}"
            )
    for fluent in domain.fluents:
        sig = predicates.get(fluent.name)
        types = tuple(p.type.name for p in fluent.signature)
        if sig is None:
            problems.append(f"predicate {fluent.name} is not declared in the knowledge schema")
        elif types != sig.types:
            problems.append(f"predicate {fluent.name}{types}: schema declares {sig.types}")
    for obj in domain.all_objects:
        if pddl_constants().get(obj.name) != obj.type.name:
            problems.append(f"constant {obj.name} - {obj.type.name} is not a schema constant")
    if problems:
        raise PddlError("domain disagrees with the knowledge schema:\n  " + "\n  ".join(problems))


def load_domain(
    path: str | os.PathLike = DOMAIN_PATH, predicates: dict[str, PredicateSignature] | None = None
) -> upm.Problem:
    """Parses a PDDL domain file into a unified-planning problem without objects.

    Args:
      path: the domain file (default: the electromechanical domain).
      predicates: if given, the domain is checked against these schema declarations.

    Raises:
      PddlError: the file is not valid PDDL, or disagrees with the schema.
    """
    domain = _parse(path)
    if predicates is not None:
        check_against_schema(domain, predicates)
    return domain


Fact = tuple[str, tuple[str, ...]]


def problem_from_store(
    domain: upm.Problem, store: LogicalStore, goal: Iterable[Fact], name: str = "task"
) -> upm.Problem:
    """Generates the planning problem of the current knowledge base.

    Args:
      domain: the parsed domain (not modified).
      store: the logical store; its instances become objects, its facts the initial state
        (everything else false: closed world).
      goal: ground facts that must hold at the end.
      name: the problem's name.

    Raises:
      PddlError: an instance type, predicate or goal argument the domain does not know.
    """
    problem = domain.clone()
    problem.name = name
    objects = {o.name: o for o in problem.all_objects}
    for inst, pddl_type in sorted(store.instances().items()):
        if inst in objects:
            continue
        if not problem.has_type(pddl_type):
            raise PddlError(f"instance {inst!r}: type {pddl_type!r} is not in the domain")
        objects[inst] = upm.Object(inst, problem.user_type(pddl_type))
        problem.add_object(objects[inst])

    def ground(fact: Fact, role: str):
        pred, args = fact
        if not problem.has_fluent(pred):
            raise PddlError(f"{role} fact ({pred} ...): predicate not in the domain")
        missing = [a for a in args if a not in objects]
        if missing:
            raise PddlError(f"{role} fact ({pred} {' '.join(args)}): unknown objects {missing}")
        return problem.fluent(pred)(*(objects[a] for a in args))

    for fluent in problem.fluents:
        problem.fluents_defaults[fluent] = problem.environment.expression_manager.FALSE()
    for fact in sorted(store.facts()):
        problem.set_initial_value(ground(fact, "initial"), True)
    for fact in goal:
        problem.add_goal(ground(fact, "goal"))
    return problem


def problem_pddl(problem: upm.Problem) -> str:
    """Returns the PDDL problem text (for other planners, or to inspect)."""
    return PDDLWriter(problem).get_problem()


def parse_problem(domain_path: str | os.PathLike, problem_path: str | os.PathLike) -> upm.Problem:
    """Parses a domain and problem pair. Raises PddlError naming the files if invalid."""
    return _parse(domain_path, problem_path)
