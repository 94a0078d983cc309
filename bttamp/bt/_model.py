"""Node models (type name, category, ports) and the registry users add leaves to.

The built-in control and decorator nodes carry BehaviorTree.CPP v4 names; their
meaning is tabulated in ``docs/bt.md``. ``KIND`` gives each built-in the integer code
the JAX table stores.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

from bttamp.bt._ports import Bool, Float, Input, Int, Port, Str

CATEGORIES = ("Action", "Condition", "Control", "Decorator", "SubTree")

# Integer node kinds of the JAX node table (bttamp.bt._engine).
NOP, ACTION, CONDITION = 0, 1, 2
SEQUENCE, SEQUENCE_WITH_MEMORY, REACTIVE_SEQUENCE = 3, 4, 5
FALLBACK, REACTIVE_FALLBACK, PARALLEL = 6, 7, 8
INVERTER, FORCE_SUCCESS, FORCE_FAILURE = 9, 10, 11
REPEAT, RETRY, TIMEOUT, KEEP_RUNNING, RUN_ONCE, PRECONDITION = 12, 13, 14, 15, 16, 17
SUBTREE, SLOT = 18, 19
NUM_KINDS = 20

SEQUENCE_LIKE = (SEQUENCE, SEQUENCE_WITH_MEMORY, REACTIVE_SEQUENCE)
FALLBACK_LIKE = (FALLBACK, REACTIVE_FALLBACK)
# Kinds whose memory (cursor or counter) is cleared when the node is halted.
RESET_ON_HALT = (SEQUENCE, FALLBACK, REPEAT, RETRY)


@dataclasses.dataclass(frozen=True)
class NodeModel:
    """What a node type is: its name, category, ports and number of children.

    Attributes:
      name: type name (the XML tag), e.g. ``"Sequence"`` or ``"MoveTo"``.
      category: one of ``CATEGORIES``.
      ports: ports by name.
      kind: JAX table kind code (``ACTION``/``CONDITION`` for user leaves).
      description: one line.
    """

    name: str
    category: str
    ports: Mapping[str, Port] = dataclasses.field(default_factory=dict)
    kind: int = ACTION
    description: str = ""

    @property
    def children(self) -> tuple[int, int | None]:
        """(min, max) number of children; max None = unbounded."""
        if self.category == "Control":
            return (0, 1) if self.kind == SLOT else (1, None)
        if self.category in ("Decorator", "SubTree"):
            return (1, 1)
        return (0, 0)

    @property
    def is_leaf(self) -> bool:
        return self.category in ("Action", "Condition")


def _model(name, category, kind, *ports, description=""):
    return NodeModel(name, category, {p.name: p for p in ports}, kind, description)


BUILTINS: dict[str, NodeModel] = {
    m.name: m
    for m in [
        _model(
            "Sequence",
            "Control",
            SEQUENCE,
            description="memory sequence (resumes at the running child, restarts after a failure)",
        ),
        _model(
            "SequenceWithMemory",
            "Control",
            SEQUENCE_WITH_MEMORY,
            description="memory sequence that resumes even at a failed child",
        ),
        _model(
            "ReactiveSequence",
            "Control",
            REACTIVE_SEQUENCE,
            description="classical memoryless sequence (Colledanchise & Ogren)",
        ),
        _model(
            "Fallback",
            "Control",
            FALLBACK,
            description="memory fallback (resumes at the running child)",
        ),
        _model(
            "ReactiveFallback",
            "Control",
            REACTIVE_FALLBACK,
            description="classical memoryless fallback",
        ),
        _model(
            "Parallel",
            "Control",
            PARALLEL,
            Input("success_count", Int, "-1", "successes needed (K); -1 = all children"),
            Input(
                "failure_count",
                Int,
                "1",
                "failures that fail it (BT.CPP default 1; the Python builder defaults to N-K+1)",
            ),
            description="ticks every child; SUCCESS at K successes, FAILURE at F failures",
        ),
        _model("Inverter", "Decorator", INVERTER),
        _model("ForceSuccess", "Decorator", FORCE_SUCCESS),
        _model("ForceFailure", "Decorator", FORCE_FAILURE),
        _model(
            "Repeat",
            "Decorator",
            REPEAT,
            Input("num_cycles", Int, None, "successes needed (M); -1 = forever"),
        ),
        _model(
            "RetryUntilSuccessful",
            "Decorator",
            RETRY,
            Input("num_attempts", Int, None, "attempts before failing (N); -1 = forever"),
        ),
        _model(
            "Timeout",
            "Decorator",
            TIMEOUT,
            Input("msec", Float, None, "simulated time allowed, milliseconds"),
        ),
        _model("KeepRunningUntilFailure", "Decorator", KEEP_RUNNING),
        _model(
            "RunOnce",
            "Decorator",
            RUN_ONCE,
            Input("then_skip", Bool, "true", "must be false here (no SKIPPED status)"),
        ),
        _model(
            "Precondition",
            "Decorator",
            PRECONDITION,
            Input("if", Str, None, "condition on the blackboard: key, !key or key OP number"),
            Input("else", Str, "FAILURE", "status returned when the condition is false"),
        ),
        _model(
            "SubTreeSlot",
            "Control",
            SLOT,
            Input("capacity", Int, None, "nodes the slot can hold"),
            Input("empty", Str, "FAILURE", "status returned while the slot is empty"),
            description="a fixed-capacity place filled with a subtree at run time (JAX)",
        ),
        _model("AlwaysSuccess", "Action", ACTION),
        _model("AlwaysFailure", "Action", ACTION),
        _model(
            "Sleep",
            "Action",
            ACTION,
            Input("msec", Float, None, "simulated time to wait, milliseconds"),
        ),
    ]
}
SUBTREE_MODEL = NodeModel("SubTree", "SubTree", {}, SUBTREE)


class Registry:
    """The node types a tree may use: the built-ins plus registered leaves.

    Example::

        reg = bt.Registry()
        reg.action("MoveTo", bt.Input("goal", bt.Array(3)), bt.Output("dist", bt.Float))
        reg.condition("IsClose", bt.Input("dist", bt.Float))
    """

    def __init__(self, models: Iterable[NodeModel] = ()):
        self._models: dict[str, NodeModel] = dict(BUILTINS)
        for m in models:
            self.add(m)

    def add(self, model: NodeModel) -> NodeModel:
        """Register a model; a name taken by a built-in or another model raises."""
        if model.category not in ("Action", "Condition"):
            raise ValueError(f"only leaves can be registered; {model.name!r} is a {model.category}")
        if model.name in self._models or model.name == "SubTree":
            raise ValueError(f"node type {model.name!r} is already registered")
        self._models[model.name] = model
        return model

    def action(self, name: str, *ports: Port, description: str = "") -> NodeModel:
        """Register an Action leaf type."""
        return self.add(_model(name, "Action", ACTION, *ports, description=description))

    def condition(self, name: str, *ports: Port, description: str = "") -> NodeModel:
        """Register a Condition leaf type (it never returns RUNNING)."""
        for p in ports:
            if p.writes:
                raise ValueError(
                    f"condition {name!r}: port {p.name!r} writes; conditions only read"
                )
        return self.add(_model(name, "Condition", CONDITION, *ports, description=description))

    def get(self, name: str, where: str = "") -> NodeModel:
        """The model of ``name``; an unknown name raises and lists the known ones."""
        if name == "SubTree":
            return SUBTREE_MODEL
        try:
            return self._models[name]
        except KeyError:
            known = ", ".join(sorted(self._models))
            raise ValueError(f"{where}unknown node type {name!r}; known: {known}") from None

    def __contains__(self, name: str) -> bool:
        return name in self._models or name == "SubTree"

    def user_models(self) -> list[NodeModel]:
        """The registered (non-built-in) models, in registration order."""
        return [m for n, m in self._models.items() if n not in BUILTINS]
