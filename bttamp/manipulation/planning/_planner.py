"""Temporal planning through unified-planning, and plans in POPF's text form.

The thesis solved its domain with POPF through PlanSys2 (section 5.6.1: 0.52 s for the assembly
plan). POPF has no PyPI package. The unified-planning engines that install from PyPI were tried
on `electromechanical.pddl` (durative actions, hierarchical types) with the assembly scene of
1, 3 and 6 connectors (`benchmarks/planning_engines.py` prints the table; CPU here, 2 cores
shared with other jobs):

| engine (package) | licence | durative actions | on this domain |
| --- | --- | --- | --- |
| lpg (up-lpg 0.1.3: LPG-td 1.4 binary) | wheel: Apache-2.0; LPG-td upstream: free for research and education | yes | 1 / 3 / 6 connectors in about 0.2 s each |
| aries (up-aries 0.5.0) | MIT | yes | 1 and 3 connectors in 1-4 s; 6 connectors: 4.6 s on an idle machine, no plan within 60 s under load |
| tamer (up-tamer 1.1.6 + pytamer) | pytamer: "free for educational use" | yes | rejects the domain: a `gripper` argument where `tool` is declared |
| enhsp (up-enhsp 0.1.1, Java) | Apache-2.0 | not through UP | NotImplementedError |
| fast-downward, pyperplan, symk | GPL-3 | no (classical) | cannot express durative actions |
| kairos, tempest | Apache-2.0 / GPL-3 | yes | need kairos-planner / pysmt + z3, and are not registered in UP 1.3 |

**Default: lpg.** It is the only engine here that plans the 6-connector task well inside the
thesis' 0.52 s. Its UP wrapper cannot be imported (it needs `pkg_resources`), so `_lpg.py` runs
the binary of the same wheel directly. LPG is a local-search planner: it is not complete and
does not prove unsolvability, so `plan_from_store` first runs a delete-relaxed reachability
check that names unreachable goal facts. **aries** (`engine="aries"`) is the permissive-licence
alternative, and complete for this problem class in the sense that it deepens its horizon
until a plan exists; it is slow on the larger problems. Check LPG-td's terms before any
commercial use.
"""

import dataclasses
import time
from fractions import Fraction

import unified_planning.model as upm
from unified_planning.engines import PlanGenerationResultStatus as Status
from unified_planning.shortcuts import OneshotPlanner

from bttamp.manipulation.knowledge import is_subtype, pddl_constants
from bttamp.manipulation.planning._ground import action_schemas, relaxed_reachable
from bttamp.manipulation.planning._lpg import run_lpg
from bttamp.manipulation.planning._pddl import problem_from_store

DEFAULT_ENGINE = "lpg"


class PlanningError(RuntimeError):
    """The engine could not be run, or returned an error."""


class UnsolvableError(PlanningError):
    """The engine proved the problem unsolvable, or found no plan within its time limit."""


@dataclasses.dataclass(frozen=True)
class PlanItem:
    """One action of a temporal plan (thesis section 5.3.1: the action unit's time and action).

    Attributes:
      start: s, start time.
      action: action name.
      args: object names bound to the parameters, in order (become arg0..argN).
      duration: s.
    """

    start: float
    action: str
    args: tuple[str, ...]
    duration: float

    @property
    def end(self) -> float:
        return self.start + self.duration

    def popf(self) -> str:
        """The POPF line `t: (action args) [duration]`."""
        return f"{self.start:.3f}: ({' '.join((self.action, *self.args))}) [{self.duration:.3f}]"


@dataclasses.dataclass(frozen=True)
class Plan:
    """A temporal plan and how it was found.

    Attributes:
      items: actions sorted by start time.
      engine: the engine's name.
      planning_time: s of wall time spent in the engine call (a measurement, not an input).
    """

    items: tuple[PlanItem, ...]
    engine: str
    planning_time: float

    @property
    def makespan(self) -> float:
        return max((i.end for i in self.items), default=0.0)

    def popf(self) -> str:
        """The plan in POPF's text form, one `t: (action args) [duration]` line per action."""
        return "\n".join(item.popf() for item in self.items)


def parse_popf(text: str) -> tuple[PlanItem, ...]:
    """Parses POPF/LPG-style plan lines `t: (action args) [duration]` (comments `;` skipped).

    Raises:
      ValueError: a line that is not of that form (with its number).
    """
    items = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split(";", 1)[0].strip()
        if not line:
            continue
        try:
            head, rest = line.split(":", 1)
            call, dur = rest.rsplit("[", 1)
            words = call.strip().strip("()").split()
            items.append(
                PlanItem(
                    float(head),
                    words[0].lower(),
                    tuple(w.lower() for w in words[1:]),
                    float(dur.rstrip("])").strip()),
                )
            )
        except (ValueError, IndexError):
            raise ValueError(
                f"plan line {n}: expected 't: (action args) [duration]', got {line!r}"
            ) from None
    return tuple(sorted(items, key=lambda i: i.start))


def _to_float(x) -> float:
    return float(Fraction(str(x))) if not isinstance(x, int | float) else float(x)


def solve(problem: upm.Problem, engine: str = DEFAULT_ENGINE, timeout: float = 60.0) -> Plan:
    """Plans `problem` with a unified-planning engine.

    Args:
      problem: a temporal problem (e.g. from `problem_from_store`).
      engine: "lpg" (default, see the module docstring) or a registered unified-planning
        engine name such as "aries".
      timeout: s given to the engine.

    Returns:
      The plan, sorted by start time.

    Raises:
      UnsolvableError: the engine proved it unsolvable or found no plan in time.
      PlanningError: the engine is not installed, rejects the problem, or failed.
    """
    if engine == "lpg":
        return _solve_lpg(problem, timeout)
    try:
        planner = OneshotPlanner(name=engine)
    except Exception as err:
        raise PlanningError(f"planning engine {engine!r} is not available: {err}") from err
    t0 = time.perf_counter()
    try:
        with planner:
            result = planner.solve(problem, timeout=timeout)
    except Exception as err:
        raise PlanningError(f"engine {engine!r} failed on {problem.name!r}: {err}") from err
    elapsed = time.perf_counter() - t0
    if result.status in (Status.SOLVED_SATISFICING, Status.SOLVED_OPTIMALLY):
        items = tuple(
            PlanItem(
                _to_float(start),
                ai.action.name,
                tuple(str(a) for a in ai.actual_parameters),
                _to_float(dur),
            )
            for start, ai, dur in result.plan.timed_actions
        )
        return Plan(tuple(sorted(items, key=lambda i: (i.start, i.action))), engine, elapsed)
    goals = ", ".join(str(g) for g in problem.goals)
    if result.status in (Status.UNSOLVABLE_PROVEN, Status.UNSOLVABLE_INCOMPLETELY, Status.TIMEOUT):
        why = {
            Status.UNSOLVABLE_PROVEN: "is unsolvable (proven)",
            Status.UNSOLVABLE_INCOMPLETELY: "has no plan the engine could find (search exhausted)",
            Status.TIMEOUT: f"has no plan found within {timeout} s",
        }[result.status]
        raise UnsolvableError(f"problem {problem.name!r} {why} by {engine}; goals: {goals}")
    log = "; ".join(m.message for m in result.log_messages or [])[-500:]
    raise PlanningError(
        f"engine {engine!r} returned {result.status.name} on {problem.name!r}: {log}"
    )


def _solve_lpg(problem: upm.Problem, timeout: float) -> Plan:
    try:
        text, log, elapsed = run_lpg(problem, timeout)
    except FileNotFoundError as err:
        raise PlanningError(f"planning engine 'lpg' is not available: {err}") from err
    if text is None:
        tail = log.strip().splitlines()[-3:]
        raise UnsolvableError(f"problem {problem.name!r}: lpg found no plan ({' | '.join(tail)})")
    return Plan(parse_popf(text), "lpg", elapsed)


def plan_from_store(
    domain: upm.Problem,
    store,
    goal,
    engine: str = DEFAULT_ENGINE,
    timeout: float = 60.0,
) -> Plan:
    """Generates the problem of the current knowledge base and plans it.

    Goal facts that are unreachable even with deletes ignored raise at once, naming them,
    instead of waiting for the engine's timeout (aries does not prove unsolvability).

    Args:
      domain: the parsed domain.
      store: the `LogicalStore` (instances and facts of now).
      goal: ground goal facts.
      engine, timeout: as for `solve`.

    Raises:
      UnsolvableError, PlanningError, PddlError: as for `solve` and `problem_from_store`.
    """
    goal = list(goal)
    problem = problem_from_store(domain, store, goal)
    objects = {**store.instances(), **pddl_constants()}
    types = {t.name for t in domain.user_types}
    by_type = {t: sorted(o for o, ot in objects.items() if is_subtype(ot, t)) for t in types}
    reached = relaxed_reachable(action_schemas(domain), by_type, store.facts())
    missing = [f"({p} {' '.join(a)})" for p, a in goal if (p, tuple(a)) not in reached]
    if missing:
        raise UnsolvableError(
            f"problem {problem.name!r} is unsolvable: goal facts {', '.join(missing)} are "
            "unreachable from the current knowledge base even ignoring delete effects"
        )
    return solve(problem, engine, timeout)


def validate(problem: upm.Problem, plan: Plan) -> None:
    """Checks `plan` with unified-planning's time-triggered plan validator.

    Raises:
      PlanningError: the plan is invalid for `problem` (with the validator's reason), or names
        an action or object the problem does not have.
    """
    from unified_planning.plans import ActionInstance, TimeTriggeredPlan
    from unified_planning.shortcuts import PlanValidator

    try:
        timed = [
            (
                Fraction(str(i.start)),
                ActionInstance(problem.action(i.action), [problem.object(a) for a in i.args]),
                Fraction(str(i.duration)),
            )
            for i in plan.items
        ]
    except Exception as err:
        raise PlanningError(f"plan does not fit problem {problem.name!r}: {err}") from err
    tt = TimeTriggeredPlan(timed)
    with PlanValidator(problem_kind=problem.kind, plan_kind=tt.kind) as validator:
        result = validator.validate(problem, tt)
    if result.status.name != "VALID":
        raise PlanningError(f"invalid plan for {problem.name!r}: {result.reason or result}")
