"""The plan's action graph G_a = <A_a, C_a> (thesis section 5.3.1).

Nodes are the plan's actions; an arc j -> i means i may start only after j has finished. The
arcs come from the plan's time order restricted to pairs of actions that interact:

* a causal link: j adds a fact that i requires (the latest such j before i, for each fact);
* an ordering constraint: j and i touch a common fact and at least one of them changes it
  (j deletes what i requires, both change the same fact, or i changes what j requires).

Pairs that touch no common changed fact get no arc and run in parallel. This keeps every
ordering the plan's correctness rests on (any reordering of non-interacting actions reaches the
same state), as PlanSys2's executor graph does.
"""

import dataclasses

from bttamp.manipulation.planning._ground import ActionSchema
from bttamp.manipulation.planning._planner import PlanItem

Fact = tuple[str, tuple[str, ...]]


@dataclasses.dataclass(frozen=True)
class Arc:
    """j -> i: `kind` is "causal" (with the supported fact) or "order"."""

    source: int
    target: int
    kind: str
    fact: Fact | None = None


@dataclasses.dataclass(frozen=True)
class ActionGraph:
    """The plan's actions and the arcs between them.

    Attributes:
      items: the plan's actions (node i is items[i]).
      arcs: arcs, sorted.
    """

    items: tuple[PlanItem, ...]
    arcs: tuple[Arc, ...]

    def predecessors(self, i: int) -> set[int]:
        return {a.source for a in self.arcs if a.target == i}

    def roots(self) -> list[int]:
        return [i for i in range(len(self.items)) if not self.predecessors(i)]

    def independent(self, i: int, j: int) -> bool:
        """True if neither action is reachable from the other (they may run in parallel)."""
        return j not in self._reach(i) and i not in self._reach(j)

    def _reach(self, i: int) -> set[int]:
        out, todo = set(), [i]
        while todo:
            k = todo.pop()
            for a in self.arcs:
                if a.source == k and a.target not in out:
                    out.add(a.target)
                    todo.append(a.target)
        return out

    def dot(self) -> str:
        """Graphviz text of the graph (causal arcs solid and labelled, order arcs dashed)."""
        lines = ["digraph plan {", "  rankdir=LR;"]
        for i, item in enumerate(self.items):
            lines.append(f'  a{i} [label="{item.action}({", ".join(item.args)})"];')
        for a in self.arcs:
            if a.kind == "causal":
                label = f"{a.fact[0]}({', '.join(a.fact[1])})"
                lines.append(f'  a{a.source} -> a{a.target} [label="{label}"];')
            else:
                lines.append(f"  a{a.source} -> a{a.target} [style=dashed];")
        return "\n".join([*lines, "}"])


def build_graph(items, schemas: dict[str, ActionSchema]) -> ActionGraph:
    """Builds the action graph of a plan.

    Args:
      items: the plan's `PlanItem`s (ordered by start time; ties keep their order).
      schemas: the domain's action schemas (`action_schemas`).

    Raises:
      KeyError: an item names an action the domain does not have.
    """
    items = tuple(sorted(items, key=lambda it: it.start))
    needs, adds, dels = [], [], []
    for item in items:
        if item.action not in schemas:
            raise KeyError(f"plan action {item.action!r} is not in the domain: {sorted(schemas)}")
        s = schemas[item.action]
        needs.append({f for _, f in s.all_conditions(item.args)})
        a, d = s.all_effects(item.args)
        adds.append(a)
        dels.append(d)
    arcs: dict[tuple[int, int], Arc] = {}
    for i in range(len(items)):
        for fact in needs[i]:
            producers = [j for j in range(i) if fact in adds[j]]
            if producers:
                j = producers[-1]
                arcs[(j, i)] = Arc(j, i, "causal", fact)
        for j in range(i):
            if (j, i) in arcs:
                continue
            changes_j, changes_i = adds[j] | dels[j], adds[i] | dels[i]
            if changes_j & (needs[i] | changes_i) or changes_i & needs[j]:
                arcs[(j, i)] = Arc(j, i, "order")
    return ActionGraph(items, tuple(sorted(arcs.values(), key=lambda a: (a.target, a.source))))
