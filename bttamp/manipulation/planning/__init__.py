"""Task planning and plan execution (thesis sections 5.3.1 and 5.6.1, Fig. 5.2, Table 5.2).

* `electromechanical.pddl`: the durative-action domain; `load_domain` parses and checks it
  against the knowledge schema; `problem_from_store` generates problems from the knowledge base.
* `solve` / `plan_from_store`: planning through unified-planning (default engine lpg; the
  comparison of engines is in `_planner.py`), plans printable in POPF's form.
* `ActionGraph`, `Executor`: the plan's causal-link graph, run with one behavior tree per action,
  with condition checks, effects applied to the knowledge base, and replanning on failure.
"""

from bttamp.manipulation.planning._executor import (
    TREES_PATH,
    Counters,
    Executed,
    ExecutionResult,
    Executor,
    ExecutorConfig,
    FailureRecord,
)
from bttamp.manipulation.planning._graph import ActionGraph, Arc, build_graph
from bttamp.manipulation.planning._ground import (
    ActionSchema,
    Literal,
    action_schemas,
    relaxed_reachable,
)
from bttamp.manipulation.planning._pddl import (
    DOMAIN_PATH,
    PddlError,
    check_against_schema,
    load_domain,
    parse_problem,
    problem_from_store,
    problem_pddl,
)
from bttamp.manipulation.planning._planner import (
    DEFAULT_ENGINE,
    Plan,
    PlanItem,
    PlanningError,
    UnsolvableError,
    parse_popf,
    plan_from_store,
    solve,
    validate,
)
from bttamp.manipulation.planning._skills import SKILLS, skill_registry

__all__ = [
    "SKILLS",
    "TREES_PATH",
    "ActionGraph",
    "Arc",
    "Counters",
    "Executed",
    "ExecutionResult",
    "Executor",
    "ExecutorConfig",
    "FailureRecord",
    "build_graph",
    "skill_registry",
    "DEFAULT_ENGINE",
    "DOMAIN_PATH",
    "ActionSchema",
    "Literal",
    "PddlError",
    "Plan",
    "PlanItem",
    "PlanningError",
    "UnsolvableError",
    "action_schemas",
    "check_against_schema",
    "load_domain",
    "parse_popf",
    "parse_problem",
    "plan_from_store",
    "problem_from_store",
    "problem_pddl",
    "relaxed_reachable",
    "solve",
    "validate",
]
