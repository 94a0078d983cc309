"""Tree descriptions: immutable nodes built in Python or read from XML.

A description holds raw port strings, exactly as in BehaviorTree.CPP v4 XML; nothing is
checked until :func:`bttamp.bt.build` resolves it against a :class:`Registry`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class Loc:
    """Where a node came from: file (or ``"<python>"``) and 1-based line."""

    file: str
    line: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}"


@dataclasses.dataclass(frozen=True, eq=False)
class Node:
    """One node of a tree description.

    Attributes:
      type: node type name (XML tag), e.g. ``"ReactiveSequence"``, ``"MoveTo"``, ``"SubTree"``.
      children: child nodes, left to right.
      ports: raw port values by name: literals (``"0.5"``) or keys (``"{goal}"``); for
        ``SubTree`` the ``ID``, the remappings and ``_autoremap``.
      name: optional instance name (XML ``name=``).
      loc: source location for error messages.
      meta: other XML attributes kept for writing back (``_description``, ``_uid``).
    """

    type: str
    children: tuple[Node, ...] = ()
    ports: Mapping[str, str] = dataclasses.field(default_factory=dict)
    name: str | None = None
    loc: Loc | None = None
    meta: Mapping[str, str] = dataclasses.field(default_factory=dict)

    def label(self) -> str:
        return f"{self.type} '{self.name}'" if self.name else self.type


@dataclasses.dataclass(frozen=True)
class Document:
    """A set of named trees, as in one ``<root BTCPP_format="4">`` file.

    Attributes:
      trees: ``<BehaviorTree ID>`` -> root node, in file order.
      main: ID of the tree to execute (``main_tree_to_execute``), or None.
      file: source path (or ``"<python>"``).
      models: ``<TreeNodesModel>`` entries read from the file (kept for writing back).
    """

    trees: Mapping[str, Node]
    main: str | None = None
    file: str = "<python>"
    models: tuple = ()

    def main_id(self) -> str:
        """The tree to execute: ``main``, else the only tree; ambiguity raises."""
        if self.main is not None:
            if self.main not in self.trees:
                raise ValueError(f"{self.file}: main_tree_to_execute {self.main!r} is not defined")
            return self.main
        if len(self.trees) == 1:
            return next(iter(self.trees))
        raise ValueError(
            f"{self.file}: {len(self.trees)} trees and no main_tree_to_execute; pass main="
        )


def _fmt(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, np.ndarray | list | tuple):
        return ";".join(repr(float(v)) for v in np.ravel(value))
    return str(value)


def _node(type_: str, children, name, ports: Mapping[str, Any]) -> Node:
    clean = {k.rstrip("_"): _fmt(v) for k, v in ports.items() if v is not None}
    return Node(type_, tuple(children), clean, name)


def _msec(seconds: float) -> str:
    ms = 1000.0 * float(seconds)
    return str(int(ms)) if ms == int(ms) else repr(ms)  # BT.CPP reads msec as an unsigned int


def Leaf(type: str, name: str | None = None, **ports: Any) -> Node:  # noqa: N802,A002
    """An Action or Condition node of a registered type; ``ports`` are literals or ``"{key}"``."""
    return _node(type, (), name, ports)


def Sequence(*children: Node, name: str | None = None) -> Node:  # noqa: N802
    """BT.CPP ``Sequence``: memory sequence (resumes at a RUNNING child)."""
    return _node("Sequence", children, name, {})


def SequenceWithMemory(*children: Node, name: str | None = None) -> Node:  # noqa: N802
    """BT.CPP ``SequenceWithMemory``: resumes at the RUNNING or FAILED child."""
    return _node("SequenceWithMemory", children, name, {})


def ReactiveSequence(*children: Node, name: str | None = None) -> Node:  # noqa: N802
    """Classical memoryless sequence "->" (thesis §2.1.2)."""
    return _node("ReactiveSequence", children, name, {})


def Fallback(*children: Node, name: str | None = None) -> Node:  # noqa: N802
    """BT.CPP ``Fallback``: memory fallback (resumes at a RUNNING child)."""
    return _node("Fallback", children, name, {})


def ReactiveFallback(*children: Node, name: str | None = None) -> Node:  # noqa: N802
    """Classical memoryless fallback "?" (thesis §2.1.2)."""
    return _node("ReactiveFallback", children, name, {})


def Parallel(  # noqa: N802
    *children: Node,
    success_count: int = -1,
    failure_count: int | None = None,
    name: str | None = None,
) -> Node:
    """Parallel "=>": SUCCESS when K children succeed, FAILURE when F fail (thesis §2.1.2).

    Args:
      success_count: K; negative counts from N (-1 = all children), as in BT.CPP.
      failure_count: F; None gives the book's N - K + 1. (An XML file that omits
        ``failure_count`` gets BehaviorTree.CPP's default, 1.)
    """
    n = len(children)
    k = success_count if success_count >= 0 else n + success_count + 1
    f = n - k + 1 if failure_count is None else failure_count
    return _node("Parallel", children, name, {"success_count": k, "failure_count": f})


def Inverter(child: Node, name: str | None = None) -> Node:  # noqa: N802
    """Swaps SUCCESS and FAILURE."""
    return _node("Inverter", (child,), name, {})


def ForceSuccess(child: Node, name: str | None = None) -> Node:  # noqa: N802
    """Turns a completed child into SUCCESS."""
    return _node("ForceSuccess", (child,), name, {})


def ForceFailure(child: Node, name: str | None = None) -> Node:  # noqa: N802
    """Turns a completed child into FAILURE."""
    return _node("ForceFailure", (child,), name, {})


def KeepRunningUntilFailure(child: Node, name: str | None = None) -> Node:  # noqa: N802
    """RUNNING while the child succeeds; FAILURE when it fails."""
    return _node("KeepRunningUntilFailure", (child,), name, {})


def Repeat(child: Node, num_cycles: int, name: str | None = None) -> Node:  # noqa: N802
    """SUCCESS after the child succeeds ``num_cycles`` times (one child tick per tick)."""
    return _node("Repeat", (child,), name, {"num_cycles": num_cycles})


def RetryUntilSuccessful(child: Node, num_attempts: int, name: str | None = None) -> Node:  # noqa: N802
    """FAILURE after the child fails ``num_attempts`` times; the thesis's Repeat(M)."""
    return _node("RetryUntilSuccessful", (child,), name, {"num_attempts": num_attempts})


def Timeout(child: Node, seconds: float, name: str | None = None) -> Node:  # noqa: N802
    """FAILURE (halting the child) once it has run ``seconds`` of simulated time."""
    return _node("Timeout", (child,), name, {"msec": _msec(seconds)})


RepeatSeconds = Timeout  # the thesis's name (§2.1.2) for the same decorator


def RunOnce(child: Node, name: str | None = None) -> Node:  # noqa: N802
    """Ticks the child until it completes once, then returns that status forever."""
    return _node("RunOnce", (child,), name, {"then_skip": False})


def Precondition(child: Node, if_: str, else_: str = "FAILURE", name: str | None = None) -> Node:  # noqa: N802
    """Ticks the child while ``if_`` (``key``, ``!key`` or ``key OP number``) holds."""
    return _node("Precondition", (child,), name, {"if": if_, "else": else_})


def SubTree(tree_id: str, autoremap: bool = False, name: str | None = None, **remap: Any) -> Node:  # noqa: N802
    """Call the tree ``tree_id`` of the same document; ``remap`` maps its keys to ``"{key}"``/literals."""
    ports = {"ID": tree_id, **remap}
    if autoremap:
        ports["_autoremap"] = True
    return _node("SubTree", (), name, ports)


def Slot(
    capacity: int, empty: str = "FAILURE", name: str | None = None, child: Node | None = None
) -> Node:  # noqa: N802
    """A fixed-capacity subtree slot (``SubTreeSlot``), filled at run time by the JAX engine."""
    return _node(
        "SubTreeSlot",
        () if child is None else (child,),
        name,
        {"capacity": capacity, "empty": empty},
    )
