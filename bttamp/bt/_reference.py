"""A plain, recursive transcription of the tick semantics, for tests.

It shares no code with the host interpreter or the JAX engine. One call is one tick:
``(tree, memory, leaf results, time) -> (root status, per-node statuses, halt set,
memory)``. The definitions it transcribes are the table in ``docs/bt.md``:

- ticked nodes return a status; a node not ticked this tick shows ``IDLE``;
- *live* after a tick: ticked, returned RUNNING, and every ancestor is live;
- *halted* this tick: live after the previous tick and not ticked now, or ticked and
  RUNNING but not live (the RUNNING children of a Parallel that completed);
- halting clears the memory of Sequence, Fallback, Repeat and RetryUntilSuccessful
  (not SequenceWithMemory, as in BehaviorTree.CPP).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

from bttamp.bt import _model as M
from bttamp.bt._build import FlatNode, Tree
from bttamp.bt._status import FAILURE, IDLE, RUNNING, SUCCESS, Status


@dataclasses.dataclass(frozen=True)
class RefMemory:
    """Memory between ticks: cursors/counters, start times and the live set."""

    mem: Mapping[int, int] = dataclasses.field(default_factory=dict)
    t0: Mapping[int, float] = dataclasses.field(default_factory=dict)
    live: frozenset[int] = frozenset()


LeafFn = Callable[[FlatNode, bool, float], Status]
CondFn = Callable[[FlatNode], bool]


def reference_tick(
    tree: Tree, memory: RefMemory, leaf: LeafFn, time: float, cond: CondFn | None = None
) -> tuple[Status, list[Status], frozenset[int], RefMemory]:
    """One tick of ``tree`` by the definitions.

    Args:
      leaf: ``leaf(node, first, elapsed)`` -> status of a user leaf; ``first`` is True when
        the node was not live (on_start), ``elapsed`` the simulated seconds since then.
      time: simulated time, s.
      cond: ``cond(node)`` -> value of a Precondition's test.
    """
    nodes = tree.nodes
    mem, t0 = dict(memory.mem), dict(memory.t0)
    ret: dict[int, Status] = {}

    def run_leaf(n: FlatNode) -> Status:
        elapsed = time - t0[n.index]
        if n.type == "AlwaysSuccess":
            return SUCCESS
        if n.type == "AlwaysFailure":
            return FAILURE
        if n.type == "Sleep":
            return SUCCESS if elapsed >= n.params["T"] else RUNNING
        s = Status(leaf(n, n.index not in memory.live, elapsed))
        if n.kind == M.CONDITION and s == RUNNING:
            raise ValueError(f"{n.where}: a condition returned RUNNING")
        return s

    def tick(i: int) -> Status:
        n = nodes[i]
        k, ch, p = n.kind, n.children, n.params
        if i not in memory.live:
            t0[i] = time
        if n.model.is_leaf:
            s = run_leaf(n)
        elif k in M.SEQUENCE_LIKE or k in M.FALLBACK_LIKE:
            go_on = SUCCESS if k in M.SEQUENCE_LIKE else FAILURE
            start = mem.get(i, 0) if k in (M.SEQUENCE, M.SEQUENCE_WITH_MEMORY, M.FALLBACK) else 0
            s, stop = go_on, None
            for j in range(start, len(ch)):
                c = tick(ch[j])
                if c != go_on:
                    s, stop = c, j
                    break
            if k != M.REACTIVE_SEQUENCE and k != M.REACTIVE_FALLBACK:
                keep = s == RUNNING or (k == M.SEQUENCE_WITH_MEMORY and s == FAILURE)
                mem[i] = stop if keep else 0
        elif k == M.PARALLEL:
            got = [tick(c) for c in ch]
            ns, nf = got.count(SUCCESS), got.count(FAILURE)
            s = SUCCESS if ns >= p["K"] else FAILURE if nf >= p["F"] else RUNNING
        elif k == M.TIMEOUT:
            expired = i in memory.live and time - t0[i] >= p["T"]
            s = FAILURE if expired else tick(ch[0])
        elif k == M.PRECONDITION:
            s = tick(ch[0]) if cond(n) else p["else"]
        elif k == M.RUN_ONCE:
            if mem.get(i, 0):
                s = Status(mem[i])
            else:
                s = tick(ch[0])
                mem[i] = int(s) if s != RUNNING else 0
        elif k == M.SLOT:
            s = tick(ch[0]) if ch else p["empty"]
        else:
            s = decorate(i, n, tick(ch[0]))
        ret[i] = s
        return s

    def decorate(i: int, n: FlatNode, c: Status) -> Status:
        k = n.kind
        if k == M.INVERTER:
            return {SUCCESS: FAILURE, FAILURE: SUCCESS}.get(c, c)
        if k == M.FORCE_SUCCESS:
            return RUNNING if c == RUNNING else SUCCESS
        if k == M.FORCE_FAILURE:
            return RUNNING if c == RUNNING else FAILURE
        if k == M.KEEP_RUNNING:
            return RUNNING if c == SUCCESS else c
        if k in (M.REPEAT, M.RETRY):
            counted = SUCCESS if k == M.REPEAT else FAILURE
            limit = n.params["M" if k == M.REPEAT else "N"]
            if c == counted:
                count = mem.get(i, 0) + 1
                done = limit != -1 and count >= limit
                mem[i] = 0 if done else count
                return c if done else RUNNING
            if c != RUNNING:
                mem[i] = 0
            return c
        return c  # SubTree

    root = tick(0)

    live: set[int] = set()
    for n in nodes:  # pre-order: a parent is decided before its children
        parent_live = n.parent < 0 or n.parent in live
        if n.index in ret and ret[n.index] == RUNNING and parent_live:
            live.add(n.index)
    halted = frozenset(
        i
        for i in range(len(nodes))
        if (i in memory.live and i not in ret) or (ret.get(i) == RUNNING and i not in live)
    )
    for i in halted:
        if nodes[i].kind in M.RESET_ON_HALT:
            mem[i] = 0
    statuses = [ret.get(i, IDLE) for i in range(len(nodes))]
    return root, statuses, halted, RefMemory(mem, t0, frozenset(live))
