"""The static tick: one fixed tree, evaluated level by level instead of event by event.

For a tree known at compile time, a tick is computed in three vectorized passes over
node groups (a group: nodes of one kind at one depth), with no loop over events:

1. every leaf (and Precondition test) is evaluated as if ticked, one ``vmap`` per leaf
   branch, against the blackboard as it was at the start of the tick;
2. bottom-up, each control node's would-be status follows from its children's, with the
   same per-kind rules (``_engine._finish``) as the sequential tick;
3. top-down, "ticked" flows from the root: a Sequence/Fallback ticks its children from
   its cursor up to the one that stopped it, a Parallel all, a decorator its child if
   it goes on.

Leaf writes are then applied in pre-order (= tick order) for the ticked leaves, so the
final blackboard equals the sequential tick's. The one difference would be a leaf that
reads, in the same tick, a key an earlier leaf wrote; :class:`StaticTick` refuses such
trees at compile time (use the sequential engine, ``static=False``).
"""

from __future__ import annotations

from collections import defaultdict

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.bt import _model as M
from bttamp.bt import _table as T
from bttamp.bt._build import Key, Tree
from bttamp.bt._status import FAILURE, IDLE, RUNNING, SUCCESS

I32 = jnp.int32


def hazards(tree: Tree) -> list[tuple]:
    """(writer, reader, key) where a leaf reads a key an earlier leaf writes in one tick."""
    writes: dict[str, int] = {}
    out = []
    for n in tree.nodes:
        reads = []
        if n.model.is_leaf:
            reads = [
                v.name for p, v in n.values.items() if isinstance(v, Key) and n.model.ports[p].reads
            ]
        elif n.kind == M.PRECONDITION:
            reads = [n.params["cond"].key]
        for k in reads:
            if k in writes and writes[k] != n.index:
                out.append((tree.nodes[writes[k]], n, k))
        if n.model.is_leaf:
            for p, v in n.values.items():
                if isinstance(v, Key) and n.model.ports[p].writes:
                    writes.setdefault(v.name, n.index)
    return out


class StaticTick:
    """Precomputed index arrays of one tree for the level-by-level tick."""

    def __init__(self, engine, tree: Tree):
        found = hazards(tree)
        if found:
            w, r, k = found[0]
            raise ValueError(
                f"static=True reads the blackboard of the previous tick, but {r.where} reads {k!r}, "
                f"written earlier in the same tick by {w.where}; compile with static=False"
            )
        from bttamp.bt._engine import _finish, _Frame  # noqa: F401 (circular at import time)

        self.engine, self.tree = engine, tree
        n = len(tree.nodes)
        self.n = n
        table = engine.tables[0]
        self.kind, self.size = np.asarray(table.kind[:n]), np.asarray(table.size[:n])
        self.param = np.asarray(table.param[:n])
        self.rows = T.rows_of(tree)
        if self.rows != list(range(n)):
            raise ValueError(
                "static=True does not support slots (their rows are reserved); use static=False"
            )
        self.leaf_groups = defaultdict(list)  # branch -> node indices
        for node in tree.nodes:
            if node.model.is_leaf or node.kind == M.PRECONDITION:
                self.leaf_groups[int(table.branch[node.index])].append(node.index)
        self.levels = []  # deepest first: (depth, kind, nodes, children [m, C], valid [m, C])
        by_level = defaultdict(list)
        for node in tree.nodes:
            if not node.model.is_leaf:
                by_level[(node.depth, node.kind)].append(node)
        for (depth, kind), nodes in sorted(by_level.items(), key=lambda kv: -kv[0][0]):
            width = max(1, max(len(x.children) for x in nodes))
            ch = np.full((len(nodes), width), n, np.int32)  # n: a padding slot
            for r, x in enumerate(nodes):
                ch[r, : len(x.children)] = x.children
            idx = np.array([x.index for x in nodes], np.int32)
            self.levels.append(
                (depth, kind, idx, ch, ch < n, np.array([len(x.children) for x in nodes], np.int32))
            )
        self.writers = defaultdict(list)  # key -> [(leaf index, branch)] in pre-order
        for node in tree.leaves:
            for p, v in node.values.items():
                if isinstance(v, Key) and node.model.ports[p].writes:
                    self.writers[v.name].append(node.index)

    def tick(self, state, bb, time):
        """One tick: (ticked, ret, mem, t0, errors, bb), each (N,) but bb and errors.

        Per-node values are kept as separate scalars (vmapped: separate (B,) vectors),
        so the whole tick is elementwise code XLA fuses, with no gather or scatter.
        """
        from bttamp.bt._engine import LeafContext, _finish, _Frame

        nodes, eng = self.tree.nodes, self.engine
        live, t0, mem = state.live, state.t0, state.mem
        res: list = [None] * self.n
        writes: dict[int, dict] = {}
        for branch, idx in self.leaf_groups.items():
            idx = np.array(idx, np.int32)
            lv = jnp.stack([live[i] for i in idx])
            start = jnp.where(lv, jnp.stack([t0[i] for i in idx]), time)
            ctx = LeafContext(
                jnp.broadcast_to(time, idx.shape), time - start, ~lv, jnp.asarray(idx)
            )
            status, out = jax.vmap(eng.outputs[branch], in_axes=(None, 0, 0))(
                bb, jnp.asarray(self.param[idx]), ctx
            )
            for j, i in enumerate(idx):
                res[i] = status[j]
                writes[int(i)] = {k: v[j] for k, v in out.items()}
        cond = list(res)  # Precondition tests, until their node is combined below
        going, first_pos, last_pos = {}, {}, {}
        mem_new = [mem[i] for i in range(self.n)]
        for node in reversed(nodes):  # children before parents
            if node.model.is_leaf:
                continue
            i, k, ch = node.index, node.kind, node.children
            m, p = mem[i], jnp.asarray(self.param[i])
            start = (
                m if k in (M.SEQUENCE, M.SEQUENCE_WITH_MEMORY, M.FALLBACK) else jnp.zeros((), I32)
            )
            if k in M.SEQUENCE_LIKE or k in M.FALLBACK_LIKE:
                go_on = SUCCESS if k in M.SEQUENCE_LIKE else FAILURE
                hit, child, stop = jnp.asarray(False), jnp.asarray(IDLE, I32), jnp.zeros((), I32)
                for j, c in enumerate(ch):
                    now = ~hit & (j >= start) & (res[c] != go_on)
                    child = jnp.where(now, res[c], child)
                    stop = jnp.where(now, j, stop)
                    hit = hit | now
                frame = _Frame(k, True, ~hit, start, 0, 0, child, stop)
                going[i], last_pos[i] = jnp.asarray(True), jnp.where(hit, stop, len(ch) - 1)
            elif k == M.PARALLEL:
                ns = sum((res[c] == SUCCESS).astype(I32) for c in ch)
                nf = sum((res[c] == FAILURE).astype(I32) for c in ch)
                frame = _Frame(k, True, True, start, ns, nf, IDLE, 0)
                going[i], last_pos[i] = jnp.asarray(True), len(ch) - 1
            else:  # decorators, SubTree and slots: one child, ticked if the node goes on
                expired = (k == M.TIMEOUT) & live[i] & (time - t0[i] >= p[0])
                done = (k == M.RUN_ONCE) & (m != 0)
                empty = k == M.SLOT and not ch
                ok = cond[i] == SUCCESS if k == M.PRECONDITION else True
                go = ~(expired | done | empty) & ok
                child = jnp.where(go, res[ch[0]], IDLE) if ch else jnp.asarray(IDLE, I32)
                frame = _Frame(k, True, go, start, 0, 0, child, 0)
                going[i], last_pos[i] = go, 0
            first_pos[i] = start
            res[i], mem_new[i] = _finish(k, frame, m, p)
        ticked = [None] * self.n
        ticked[0] = jnp.asarray(True)
        for node in nodes:  # parents before children
            i = node.index
            for j, c in enumerate(node.children):
                ticked[c] = ticked[i] & going[i] & (j >= first_pos[i]) & (j <= last_pos[i])
        errors = state.errors
        ret = []
        for node in nodes:
            i, s_ = node.index, res[node.index]
            if node.model.is_leaf:
                valid = (s_ == RUNNING) | (s_ == SUCCESS) | (s_ == FAILURE)
                bad_cond = ticked[i] & (node.kind == M.CONDITION) & (s_ == RUNNING)
                bad = ticked[i] & ~valid
                errors = errors | jnp.where(bad_cond, 1, 0) | jnp.where(bad, 2, 0)
                s_ = jnp.where(bad_cond | bad, FAILURE, s_)
            ret.append(jnp.where(ticked[i], s_, IDLE).astype(I32))
        bb = dict(bb)
        for i in sorted(writes):  # pre-order = the order of the sequential tick
            for key, value in writes[i].items():
                bb[key] = jnp.where(ticked[i], value, bb[key])
        tk = jnp.stack(ticked)
        is_ctrl = ~np.isin(self.kind, (M.ACTION, M.CONDITION))
        mem = jnp.where(tk & is_ctrl, jnp.stack(mem_new).astype(I32), mem)
        t0 = jnp.where(tk & ~live, time, t0)
        return tk, jnp.stack(ret), mem, t0, errors, bb
