"""The static tick: one fixed tree as bit-parallel status arithmetic.

Every node gets one bit position, in *post-order* (a node right after its subtree), and
a tick works on a few bit planes of W = ceil(N / 32) uint32 words per robot: R, S, F
(what each node returns if ticked) and T (ticked). In post-order a node's subtree is the
run of bits just below it, so the rules of a whole tree level become word arithmetic:

- a decorator's child is the bit below it: ``x << 1`` moves child planes to parents;
- Sequence/Fallback: with ``s`` = children that let it go on (SUCCESS / FAILURE) plus
  the deeper descendants between them, and ``H`` = the child it starts at (cursor),
  ``(s + H) & ~s`` is the first child that stops it, or the parent's own bit when all
  went on; ``(s + H) ^ s`` are the children it ticks (carries run through the words);
- an OR over each parent's children lands on the parent's bit: ``(x + INNER) & P``;
- Parallel counts children with ``popcount``.

Two passes of depth D each: bottom-up, what every node would return if ticked (leaves
are called first, all of them, against the blackboard at the start of the tick); then
top-down, which nodes are ticked. Per-node memory (cursors, counters, RunOnce statuses),
live, halted and start times are then computed on unpacked (N,) vectors with constant
gathers. All of it is elementwise in the robot, so under ``vmap`` each op is one loop
over the batch with no switch, scan or data-dependent gather; the op count grows with
the depth and the number of distinct leaf kinds, not with N.

Like any level-by-level tick it needs leaves that do not read, in the same tick, a key
an earlier leaf wrote (``hazards``); ``compile`` refuses such trees (use the node-table
engine, ``static=False``), as it refuses slots (they change at run time).
"""

from __future__ import annotations

from collections import defaultdict

import jax
import jax.numpy as jnp
import numpy as np

from bttamp.bt import _model as M
from bttamp.bt import _table as T
from bttamp.bt._build import Key, Tree
from bttamp.bt._status import FAILURE, RUNNING, SUCCESS

I32, U32 = jnp.int32, jnp.uint32
MAX_NODES = 1024
# Layout knobs for the tests: bit offset of the first node, and whether subtrees of <= 32
# nodes are kept inside one word. An offset without alignment makes small trees straddle
# words, so the carry/broadcast paths of large trees run on trees a property test can draw.
# ``ripple``: carries ripple across at most this many word boundaries of one level, else
# they go through a carry-lookahead (constant depth; 1000 nodes: compile 7 min -> see docs).
_LAYOUT = {"offset": 0, "align": True, "ripple": 3}
_CURSOR = (M.SEQUENCE, M.SEQUENCE_WITH_MEMORY, M.FALLBACK)
_GATED = (M.TIMEOUT, M.RUN_ONCE, M.PRECONDITION)  # decorators that may not tick their child


def hazards(tree: Tree) -> list[tuple]:
    """(writer, reader, key) where a node reads a key an earlier leaf writes in one tick."""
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


# ---------------------------------------------------------------------- word arithmetic
def _col(a, nb: int):
    """A constant over the leading axis, broadcastable against ``nb`` trailing batch axes."""
    a = np.asarray(a)
    return a.reshape(a.shape + (1,) * nb)


def _add_lookahead(a, b, cross):
    """a + b as :func:`_add`, carries through a carry-lookahead over the words (W <= 32):
    constant depth, for runs that cross many words (a ripple there is O(W^2) once fused)."""
    s = a + b
    lanes = _col(np.arange(a.shape[0], dtype=np.uint32), a.ndim - 1)
    allow = np.uint32(sum(1 << w for w in cross))  # words whose carry-out may pass on
    g = ((s < a).astype(U32) << lanes).sum(0, dtype=U32) & allow  # words that carry out
    p = ((s == np.uint32(0xFFFFFFFF)).astype(U32) << lanes).sum(0, dtype=U32) & allow
    x = g | p
    carry_in = (x + g) ^ x ^ g  # binary addition of the carry chain itself
    return s + ((carry_in[None] >> lanes) & 1)


def _add(a, b, cross=()):
    """(W, *batch) uint32 words as one little-endian integer: a + b, where a carry may only
    cross the word boundaries in ``cross`` (w: from word w into w + 1); elsewhere the words
    add alone (runs that lie in one word never carry out of it). Ripple carry, word by word."""
    s = a + b
    if not cross:
        return s
    if len(cross) > _LAYOUT["ripple"]:
        return _add_lookahead(a, b, cross)
    rows, c = [], None
    for w in range(s.shape[0]):
        sw, aw = s[w], a[w]
        ovf = sw < aw
        if c is not None:
            ovf = ovf | ((c == 1) & (sw == np.uint32(0xFFFFFFFF)))
            sw = sw + c
        rows.append(sw)
        c = ovf.astype(U32) if w in cross else None
    return jnp.stack(rows)


def _shl1(x):
    """x << 1 across words."""
    low = jnp.concatenate([jnp.zeros_like(x[:1]), x[:-1] >> 31], 0)
    return (x << 1) | low


def _shr(x, k: int, axis: int = 0):
    """x >> k across words on ``axis`` (k >= 0, static)."""
    q, r = divmod(k, 32)
    x = jnp.moveaxis(x, axis, 0)
    if q >= x.shape[0]:
        return jnp.moveaxis(jnp.zeros_like(x), 0, axis)
    y = jnp.concatenate([x[q:], jnp.zeros_like(x[:q])], 0) if q else x
    if r:
        hi = jnp.concatenate([y[1:], jnp.zeros_like(y[:1])], 0)
        y = (y >> r) | (hi << (32 - r))
    return jnp.moveaxis(y, 0, axis)


def _barrier(x):
    """Materialize ``x``: XLA would otherwise re-fuse (recompute) the whole word chain
    into every consumer, e.g. once per node in an unpack (measured: 80x slower)."""
    return jax.lax.optimization_barrier(x)


class BitTick:
    """Constant bit masks and index arrays of one tree for the bit-parallel tick.

    Args:
      engine: the :class:`~bttamp.bt._engine.CompiledTree` holding the leaf outputs.
      tree: the built tree (no slots, no same-tick read-after-write, <= 1024 nodes).
    """

    def __init__(self, engine, tree: Tree):
        if T.rows_of(tree) != list(range(len(tree.nodes))):
            raise ValueError(
                "static=True does not support slots (filled at run time); use static=False"
            )
        found = hazards(tree)
        if found:
            w, r, k = found[0]
            raise ValueError(
                f"static=True evaluates leaves against the blackboard at the start of the tick, "
                f"but {r.where} reads {k!r}, written earlier in the same tick by {w.where}; "
                "compile with static=False"
            )
        n = len(tree.nodes)
        if n > MAX_NODES:
            raise ValueError(f"static=True handles up to {MAX_NODES} nodes, got {n}")
        if engine.num_nodes != n:
            raise ValueError(f"static=True: num_nodes must be the tree's {n} nodes")
        self.tree, self.n, self.engine = tree, n, engine
        table = engine.tables[0]
        self.param = np.asarray(table.param[:n])
        nodes = tree.nodes
        pos, low, counter = [0] * n, [0] * n, [int(_LAYOUT["offset"])]

        def post(i, aligned):
            # A subtree of <= 32 nodes starts a new word if it would straddle one, so its
            # run (and every run inside it) lies in one word: the level's carries, shifts
            # and smears are then plain per-word ops (crossing runs get the general ones).
            if not aligned and nodes[i].size <= 32 and _LAYOUT["align"]:
                if counter[0] % 32 + nodes[i].size > 32:
                    counter[0] += -counter[0] % 32
                aligned = True
            low[i] = counter[0]
            for c in nodes[i].children:
                post(c, aligned)
            pos[i] = counter[0]
            counter[0] += 1

        post(0, False)
        if counter[0] > 32 * 32 and _LAYOUT["align"]:  # the lookahead needs W <= 32
            pos, low, counter = [0] * n, [0] * n, [int(_LAYOUT["offset"])]
            post(0, True)
        self.pos = np.array(pos, np.int32)
        self.low = np.array(low, np.int32)  # a node's run (subtree, padding bits included)
        self.w = (counter[0] + 31) // 32
        self.depth = max(x.depth for x in nodes)
        self._levels()
        self._groups(table)
        self._node_arrays()

    # ------------------------------------------------------------------ constants
    def _bits(self, positions) -> np.ndarray:
        """(W,) uint32 words with the given bit positions set."""
        bits = np.zeros(self.w * 32, np.uint64)
        bits[np.asarray(list(positions), np.int64)] = 1
        return (
            (bits.reshape(self.w, 32) << np.arange(32, dtype=np.uint64)).sum(-1).astype(np.uint32)
        )

    def _mask(self, idx) -> np.ndarray:
        """(W,) uint32 words with the bits of nodes ``idx`` set."""
        return self._bits(self.pos[np.asarray(list(idx), np.int64)])

    def _run(self, xs) -> np.ndarray:
        """The runs of nodes ``xs``: the bits below each node down to its subtree's first."""
        return self._bits([p for x in xs for p in range(self.low[x], self.pos[x])])

    def _crossing(self, x) -> bool:
        return self.low[x] // 32 != self.pos[x] // 32

    def _levels(self):
        nodes = self.tree.nodes
        kinds = defaultdict(list)  # (depth, group) -> node indices
        for x in nodes:
            if x.model.is_leaf:
                continue
            if x.kind in M.SEQUENCE_LIKE:
                g = "seq"
            elif x.kind in M.FALLBACK_LIKE:
                g = "fb"
            elif x.kind == M.PARALLEL:
                g = "par"
            else:
                g = x.kind
            kinds[(x.depth, g)].append(x.index)
        self.levels = []
        for d in range(self.depth, 0, -1):
            lv = {g: kinds.get((d, g), []) for g in ("seq", "fb", "par")}
            scan = lv["seq"] + lv["fb"]
            multi = scan + lv["par"]
            dec = {k: v for (dd, k), v in kinds.items() if dd == d and isinstance(k, int)}
            ch = lambda xs: [c for x in xs for c in nodes[x].children]
            local = [x for x in multi if not self._crossing(x)]
            # word boundaries w -> w + 1 that a carry of this level's scan runs may cross
            cross = sorted({w for x in scan for w in range(self.low[x] // 32, self.pos[x] // 32)})
            level = dict(
                d=d,
                any_scan=bool(scan),
                any_multi=bool(multi),
                P_seq=self._mask(lv["seq"]),
                P_fb=self._mask(lv["fb"]),
                P_scan=self._mask(scan),
                CH_seq=self._mask(ch(lv["seq"])),
                CH_fb=self._mask(ch(lv["fb"])),
                CH_scan=self._mask(ch(scan)),
                CH_par=self._mask(ch(lv["par"])),
                GAP_scan=self._run(scan) & ~self._mask(ch(scan)),
                INNER_scan=self._run(scan),
                INNER=self._run(multi),
                P_multi=self._mask(multi),
                P_local=self._mask(local),
                cross=cross,
                wide=[  # (word, bit, run) of the parents whose run crosses words
                    (int(self.pos[x] // 32), int(self.pos[x] % 32), self._run([x]))
                    for x in multi
                    if self._crossing(x)
                ],
                par=np.array(lv["par"], np.int32),
                par_ch=np.stack([self._mask(nodes[x].children) for x in lv["par"]])
                if lv["par"]
                else None,
                dec={k: self._mask(v) for k, v in dec.items()},
                # a decorator at bit 0 has its child in the word below
                dec_cross=any(self.pos[i] % 32 == 0 for v in dec.values() for i in v),
                P_dec=self._mask([i for v in dec.values() for i in v]),
                P_gated=self._mask([i for k, v in dec.items() if k in _GATED for i in v]),
                smear=self._smear_guards(local),
            )
            self.levels.append(level)

    def _smear_guards(self, local) -> list[tuple[int, np.ndarray]]:
        """(k, G): bits p whose p + k lies in the same (one-word) run as p, for a smear down."""
        longest = max([1] + [int(self.pos[x] - self.low[x] + 1) for x in local])
        out, k = [], 1
        while k < longest:
            keep = [p for x in local for p in range(self.low[x], self.pos[x] - k + 1)]
            out.append((k, self._bits(keep)))
            k *= 2
        return out

    def _groups(self, table):
        self.groups = defaultdict(list)  # branch -> leaf (or Precondition) node indices
        for x in self.tree.nodes:
            if x.model.is_leaf or x.kind == M.PRECONDITION:
                self.groups[int(table.branch[x.index])].append(x.index)
        self.groups = {  # rows in bit order, so packing needs no permutation
            b: np.array(sorted(v, key=lambda i: self.pos[i]), np.int32)
            for b, v in self.groups.items()
        }
        self.leaves = np.array([x.index for x in self.tree.leaves], np.int32)
        self.conds = np.array(
            [x.index for x in self.tree.leaves if x.kind == M.CONDITION], np.int32
        )
        self.writers = []  # (leaf index, key) in pre-order
        for x in self.tree.leaves:
            for p, v in x.values.items():
                if isinstance(v, Key) and x.model.ports[p].writes:
                    self.writers.append((x.index, v.name))

    def _node_arrays(self):
        nodes = self.tree.nodes
        by = lambda ks: np.array([x.index for x in nodes if x.kind in ks], np.int32)
        self.cursor = by(_CURSOR)
        width = max([1] + [len(nodes[i].children) for i in self.cursor])
        self.cursor_ch = np.full((len(self.cursor), width), self.n, np.int32)
        self.cursor_pos = np.full((len(self.cursor), width), self.n, np.int32)  # bit of each child
        for r, i in enumerate(self.cursor):
            ch = nodes[i].children
            self.cursor_ch[r, : len(ch)] = ch
        self.swm = np.array([nodes[i].kind == M.SEQUENCE_WITH_MEMORY for i in self.cursor])
        self.first_child = by((M.REACTIVE_SEQUENCE, M.REACTIVE_FALLBACK))
        self.timeout, self.run_once, self.precond = (
            by((M.TIMEOUT,)),
            by((M.RUN_ONCE,)),
            by((M.PRECONDITION,)),
        )
        self.repeat, self.retry = by((M.REPEAT,)), by((M.RETRY,))
        parent = np.array([max(x.parent, 0) for x in nodes], np.int32)
        anc = [[i] for i in range(self.n)]
        for i in range(self.n):
            j = i
            while nodes[j].parent >= 0:
                j = nodes[j].parent
                anc[i].append(j)
        self.anc = np.array([a + [a[-1]] * (self.depth - len(a)) for a in anc], np.int32)
        self.parent = parent
        self.ctrl = np.array([not x.model.is_leaf for x in nodes])
        self.reset = np.array([x.kind in M.RESET_ON_HALT for x in nodes])

    # ------------------------------------------------------------------ packing
    def pack(self, values, idx) -> jax.Array:
        """(*lead, W, *batch) words with bit pos[idx[j]] = values[..., j, :] (bool
        (*lead, m, *batch), or a list of m rows).

        Rows are shifted to their bit, gathered into (words with bits, 32) and summed over
        the 32: a few ops whatever m, all along the batch; a leading axis packs several
        planes of the same nodes in one pass over their rows."""
        if isinstance(values, list | tuple):
            values = jnp.stack([jnp.broadcast_to(v, self.bs) for v in values])
        ax = values.ndim - 1 - self.nb  # the row axis
        p = self.pos[np.asarray(idx, np.int64)]
        v = values.astype(U32) << _col((p % 32).astype(np.uint32), self.nb)
        used = np.unique(p // 32)  # words with bits: each a sum of its (<= 32) rows
        table = np.full((len(used), 32), len(p), np.int32)
        for r, w in enumerate(used):
            rows = np.nonzero(p // 32 == w)[0]
            table[r, : len(rows)] = rows
        fill = table == len(p)  # unused slots: any row, masked (a zero row costs a copy)
        v = jnp.take(v, np.where(fill, 0, table), axis=ax)  # (*lead, used, 32, *batch)
        v = v & _col(np.where(fill, 0, 0xFFFFFFFF).astype(np.uint32), self.nb)
        for h in (16, 8, 4, 2, 1):  # OR of halves (elementwise; a reduce here is 1.5x slower)
            lo = jax.lax.slice_in_dim(v, 0, h, axis=ax + 1)
            v = lo | jax.lax.slice_in_dim(v, h, 2 * h, axis=ax + 1)
        v = jax.lax.squeeze(v, (ax + 1,))
        blank = lambda k: jnp.zeros(v.shape[:ax] + (k,) + v.shape[ax + 1 :], U32)
        parts, at = [], 0
        for r, w in enumerate(used):
            if w > at:
                parts.append(blank(w - at))
            parts.append(jax.lax.slice_in_dim(v, r, r + 1, axis=ax))
            at = w + 1
        if at < self.w:
            parts.append(blank(self.w - at))
        return jnp.concatenate(parts, ax) if len(parts) > 1 else parts[0]

    def unpack(self, words, idx=None) -> jax.Array:
        """bool (m, *batch) bits of nodes ``idx`` (default: all, in node order)."""
        p = self.pos if idx is None else self.pos[np.asarray(idx, np.int64)]
        shift = _col((p % 32).astype(np.uint32), self.nb)
        return ((words[p // 32] >> shift) & 1).astype(bool)

    def const(self, mask) -> np.ndarray:
        return _col(mask, self.nb)

    def zeros(self):
        return jnp.zeros((self.w, *self.bs), U32)

    # ------------------------------------------------------------------ the tick
    def tick(self, state, bb, time):
        """One tick: ``(root status, dict of new BTState fields, blackboard)``.

        State fields are (N, *batch) (robots on the trailing axes); blackboard values
        (*batch, ...) (robots leading, as a vmapped blackboard); ``batch`` may be empty.
        """
        from bttamp.bt._engine import LeafContext  # circular at import time

        self.bs = tuple(state.live.shape[1:])
        self.nb = len(self.bs)
        leaf_s, writes = self._call_leaves(state, bb, time, LeafContext)
        planes, go, changed, bad = self._bottom_up(state, time, leaf_s)
        ticked, live = self._top_down(planes, go, changed)
        return self._finish(state, bb, time, planes, ticked, live, bad, writes)

    def _call_leaves(self, state, bb, time, ctx_type):
        """Every leaf and Precondition test, as if ticked: {branch: status (G, *batch) int32}
        (rows in ``groups[branch]`` order, sorted by bit), writes."""
        status = {}
        writes = {}
        for branch, idx in self.groups.items():
            live = state.live[idx]
            start = jnp.where(live, state.t0[idx], time)
            node = jnp.broadcast_to(_col(idx, self.nb), live.shape)
            ctx = ctx_type(jnp.broadcast_to(time, live.shape), time - start, ~live, node)
            param = jnp.asarray(self.param[idx])
            fn = self.engine.outputs[branch]
            for _ in self.bs:  # over robots (inner, so statuses come out (G, *batch))
                fn = jax.vmap(fn, in_axes=(0, None, 0), out_axes=(0, 0))
            fn = jax.vmap(fn, in_axes=(None, 0, 0), out_axes=(0, self.nb))  # over the group
            s, out = fn(bb, param, ctx)
            status[branch] = s
            for j, i in enumerate(idx):
                writes[int(i)] = {k: v[(slice(None),) * self.nb + (j,)] for k, v in out.items()}
        return status, writes

    def _bottom_up(self, state, time, leaf_s):
        """What every node returns if ticked: planes (R, S, F), the decorators' go bits and
        the children each Sequence/Fallback level would tick."""
        nodes, k_ = self.tree.nodes, self.const
        nodes = self.tree.nodes
        R = S = F = bad_c = bad_s = self.zeros()
        test = {}  # Precondition node -> its test's status row
        for branch, idx in self.groups.items():
            x = leaf_s[branch]
            if nodes[idx[0]].kind == M.PRECONDITION:
                test.update({int(i): x[j] for j, i in enumerate(idx)})
                continue
            valid = (x == RUNNING) | (x == SUCCESS) | (x == FAILURE)
            is_cond = nodes[idx[0]].kind == M.CONDITION
            # Status codes R=01, S=10, F=11: two packed bits give the three planes; error
            # bits, if ticked: an invalid status; a condition returned RUNNING (both are
            # taken as FAILURE).
            x = jnp.where(valid, x, FAILURE | 8)
            if is_cond:
                x = jnp.where(x == RUNNING, FAILURE | 4, x)
            # One byte per leaf, materialized: packing would otherwise re-run the leaves
            # inside its reduction, once per plane and bit (measured 2x slower).
            x = _barrier(x.astype(jnp.uint8))
            rows = [(x & 1) == 1, (x & 2) == 2, (x & 8) == 8] + ([(x & 4) == 4] if is_cond else [])
            planes = [self.pack(r, idx) for r in rows]  # one stacked pack: 1.3x slower
            b0, b1 = planes[0], planes[1]
            R, S, F = R | (b0 & ~b1), S | (b1 & ~b0), F | (b0 & b1)
            bad_s = bad_s | planes[2]
            if is_cond:
                bad_c = bad_c | planes[3]
        bad = (bad_c, bad_s)
        mem = state.mem
        # Start bits H: cursor child of memory composites, first child of reactive ones.
        H = self.const(self._mask([nodes[i].children[0] for i in self.first_child]))
        if len(self.cursor):
            kids = [(c, i, j) for i in self.cursor for j, c in enumerate(nodes[i].children)]
            kid, par, pos = (np.array(x, np.int32) for x in zip(*kids, strict=True))
            H = H | self.pack(mem[par] == _col(pos, self.nb), kid)
        # Decorators that may decide alone: go bits and their own statuses.
        go_idx, go_val, own = [], [], {RUNNING: [], SUCCESS: [], FAILURE: []}
        for i in self.timeout:
            expired = state.live[i] & (time - state.t0[i] >= self.param[i, 0])
            go_idx.append(i)
            go_val.append(~expired)
            for st in own:
                own[st].append(jnp.full(self.bs, st == FAILURE))
        for i in self.run_once:
            go_idx.append(i)
            go_val.append(mem[i] == 0)
            for st in own:
                own[st].append(mem[i] == st)
        for i in self.precond:
            go_idx.append(i)
            go_val.append(test[int(i)] == SUCCESS)
            for st in own:
                own[st].append(jnp.full(self.bs, int(self.param[i, 0]) == st))
        GO = self.pack(jnp.stack(go_val), go_idx) if go_idx else self.zeros()
        OWN = {
            st: self.pack(jnp.stack(v), go_idx) if go_idx else self.zeros() for st, v in own.items()
        }
        done_idx, done_val = [], []
        for i in [*self.repeat, *self.retry]:
            limit = int(self.param[i, 0])
            done_idx.append(i)
            done_val.append(jnp.zeros(self.bs, bool) if limit == -1 else mem[i] + 1 >= limit)
        DONE = self.pack(jnp.stack(done_val), done_idx) if done_idx else self.zeros()
        R, S, F, H, GO, DONE, bad = _barrier((R, S, F, H, GO, DONE, bad))
        OWN = _barrier(OWN)
        changed = {}
        for L in self.levels:  # deepest first
            if L["any_scan"]:
                go_on = (S & k_(L["CH_seq"])) | (F & k_(L["CH_fb"])) | k_(L["GAP_scan"])
                total = _add(go_on, H & k_(L["CH_scan"]), L["cross"])
                first = total & ~go_on
                changed[L["d"]] = (total ^ go_on) & k_(L["CH_scan"])
                stop = first & k_(L["CH_scan"])
                inner, P = k_(L["INNER_scan"]), k_(L["P_scan"])
                stop_r = _add(stop & R, inner, L["cross"]) & P
                x = stop & ((F & k_(L["CH_seq"])) | (S & k_(L["CH_fb"])))
                stop_x = _add(x, inner, L["cross"]) & P
                all_on = first & P
                R = R | (stop_r & ~all_on)
                S = S | (all_on & k_(L["P_seq"])) | (stop_x & k_(L["P_fb"]))
                F = F | (all_on & k_(L["P_fb"])) | (stop_x & k_(L["P_seq"]))
            if len(L["par"]):
                ns, nf = self._counts(S, L), self._counts(F, L)
                kk = _col(self.param[L["par"], 0], self.nb)
                ff = _col(self.param[L["par"], 1], self.nb)
                succ = ns >= kk
                fail = ~succ & (nf >= ff)
                R = R | self.pack(~succ & ~fail, L["par"])
                S = S | self.pack(succ, L["par"])
                F = F | self.pack(fail, L["par"])
            if L["dec"]:
                sh = _shl1 if L["dec_cross"] else (lambda x: x << 1)
                cR, cS, cF = sh(R), sh(S), sh(F)
                for kind, mask in L["dec"].items():
                    P = k_(mask)
                    r, s_, f_ = self._decorate(kind, cR, cS, cF, DONE)
                    if kind in _GATED:
                        g = GO & P
                        r = (r & g) | (OWN[RUNNING] & P & ~g)
                        s_ = (s_ & g) | (OWN[SUCCESS] & P & ~g)
                        f_ = (f_ & g) | (OWN[FAILURE] & P & ~g)
                    R, S, F = R | (r & P), S | (s_ & P), F | (f_ & P)
            R, S, F = _barrier((R, S, F))
        return (R, S, F), GO, changed, bad

    def _counts(self, plane, L):
        """(n_par, *batch) children of each Parallel of level L set in ``plane``: popcount
        over the words its subtree spans only (the root's span all W, deeper ones few)."""
        out = []
        for x, mask in zip(L["par"], L["par_ch"], strict=True):
            a = self.low[x] // 32
            b = self.pos[x] // 32 + 1
            words = plane[a:b] & self.const(mask[a:b])
            out.append(jax.lax.population_count(words).sum(0))
        return jnp.stack(out)

    @staticmethod
    def _decorate(k, cR, cS, cF, DONE):
        """Planes of decorators of kind ``k`` from their child's planes (shifted to them)."""
        zero = cR & 0
        if k == M.INVERTER:
            return cR, cF, cS
        if k == M.FORCE_SUCCESS:
            return cR, cS | cF, zero
        if k == M.FORCE_FAILURE:
            return cR, zero, cS | cF
        if k == M.KEEP_RUNNING:
            return cR | cS, zero, cF
        if k == M.REPEAT:
            return cR | (cS & ~DONE), cS & DONE, cF
        if k == M.RETRY:
            return cR | (cF & ~DONE), cS, cF & DONE
        return cR, cS, cF  # SubTree, Timeout/RunOnce/Precondition (gated by the caller)

    def _top_down(self, planes, go, changed):
        """Ticked and live bits, level by level from the root. Live: ticked, RUNNING and
        every ancestor live (so the RUNNING children of a completed Parallel are not)."""
        k_, R = self.const, planes[0]
        root = jnp.broadcast_to(self.const(self._mask([0])), (self.w, *self.bs))
        ticked, live = root, root & R
        for L in reversed(self.levels):  # root level first
            add, add_live = self.zeros(), self.zeros()
            if L["any_multi"]:
                both = jnp.stack([ticked, live]) & k_(L["P_multi"])
                under, under_live = self._smear(both, L)
                kids = k_(L["CH_par"])
                if L["any_scan"]:
                    kids = kids | changed[L["d"]]
                add = under & kids
                add_live = under_live & kids
            if L["dec"]:
                dec = k_(L["P_dec"])
                sh = (lambda x: _shr(x, 1)) if L["dec_cross"] else (lambda x: x >> 1)
                add = add | sh(ticked & dec & (go | k_(~L["P_gated"])))
                add_live = add_live | sh(live & dec)
            ticked = ticked | add
            live = live | (add_live & add & R)
            ticked, live = _barrier((ticked, live))
        return ticked, live

    def _smear(self, m, L):
        """Each parent's bit copied down its subtree (below it in post-order): shifts inside
        the words for one-word runs, a word-wide broadcast of the bit for the others."""
        axis = m.ndim - 1 - self.nb  # the word axis (after a leading stack axis)
        out = m & self.const(L["P_local"])
        for k, guard in L["smear"]:
            out = out | ((out >> k) & self.const(guard))
        for w, b, run in L["wide"]:
            bit = (jax.lax.index_in_dim(m, w, axis, keepdims=True) >> b) & 1
            out = out | ((0 - bit) & self.const(run))  # 0 - 1 = all ones
        return out & self.const(L["INNER"])

    def _finish(self, state, bb, time, planes, ticked, live_bits, bad, writes):
        """Statuses, errors, live, halted, memory and start times as (N, *batch) arrays."""
        R, S, F = planes
        # One byte per node and robot (status bits, ticked, live), materialized once:
        # every output below reads it instead of unpacking the planes again (1.2x faster).
        code = sum(
            self.unpack(w).astype(jnp.uint8) << k
            for k, w in enumerate(((R | F) & ticked, (S | F) & ticked, ticked, live_bits))
        )
        code = _barrier(code)
        status = (code & 3).astype(I32)  # IDLE where not ticked
        tk, live = (code & 4) != 0, (code & 8) != 0
        running = tk & ((code & 3) == RUNNING)
        bad_cond, bad_status = ((b & ticked).any(0) for b in bad)
        errors = state.errors | jnp.where(bad_cond, 1, 0) | jnp.where(bad_status, 2, 0)
        halted = (state.live & ~tk) | (running & ~live)
        mem = self._memory(state.mem, status, tk, halted)
        t0 = jnp.where(tk & ~state.live, time, state.t0)
        bb = dict(bb)
        for i, key in self.writers:  # pre-order: the last ticked writer wins
            new = writes[i][key]
            gate = tk[i].reshape(self.bs + (1,) * (new.ndim - self.nb))
            bb[key] = jnp.where(gate, new, bb[key])
        fields = dict(
            mem=mem, t0=t0, live=live, status=status, halted=halted, errors=errors.astype(I32)
        )
        return status[0], fields, bb

    def _memory(self, mem, status, tk, halted):
        """New cursors (memory composites), counters (Repeat/Retry), RunOnce statuses;
        halting clears them (RESET_ON_HALT). Rows of other nodes are left as they are."""
        nodes, out, nb = self.tree.nodes, mem, self.nb
        if len(self.cursor):
            idx = self.cursor
            st = jnp.concatenate([status, jnp.zeros((1, *self.bs), I32)])
            ch = st[self.cursor_ch]  # (m, C, *batch) child statuses, IDLE where not ticked
            go_on = [SUCCESS if nodes[i].kind in M.SEQUENCE_LIKE else FAILURE for i in idx]
            stops = (ch != 0) & (ch != _col(np.array(go_on)[:, None], nb))
            stop = jnp.argmax(stops, 1).astype(I32)
            s = status[idx]
            keep = (s == RUNNING) | (_col(self.swm, nb) & (s == FAILURE))
            new = jnp.where(tk[idx], jnp.where(keep, stop, 0), mem[idx])
            out = out.at[idx].set(self._reset(new, idx, halted))
        for idx, counted in ((self.repeat, SUCCESS), (self.retry, FAILURE)):
            if not len(idx):
                continue
            c, m = status[idx + 1], mem[idx]  # the one child is the next node in pre-order
            limit = _col(self.param[idx, 0].astype(np.int32), nb)
            done = (limit != -1) & (m + 1 >= limit)
            new = jnp.where(c == counted, jnp.where(done, 0, m + 1), jnp.where(c == RUNNING, m, 0))
            out = out.at[idx].set(self._reset(jnp.where(tk[idx], new, m), idx, halted))
        if len(self.run_once):
            idx = self.run_once
            c, m = status[idx + 1], mem[idx]
            go = tk[idx] & (m == 0)
            out = out.at[idx].set(jnp.where(go, jnp.where(c == RUNNING, 0, c), m))
        return out.astype(I32)

    def _reset(self, new, idx, halted):
        reset = _col(self.reset[idx], self.nb)
        return jnp.where(halted[idx] & reset, 0, new) if self.reset[idx].any() else new
