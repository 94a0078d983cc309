"""The keyframe push-recovery game of thesis §3.3.2-§3.3.3 as an explicit arena.

Cells and keyframes (Definitions 3.3.1-3.3.3). Each axis (sagittal, lateral) has
`C = n_pos * n_vel` Riemannian cells, cell index `c = pos * n_vel + vel`; position classes
0..n_pos-1 (the middle one is r_{p,z}), velocity classes 0 (r_{v,z}, zero) .. n_vel-1 (fast).
A keyframe is (sagittal cell, lateral cell, stance foot), index `k = (cs * C + cl) * 2 + f`,
f = 0 left, 1 right. Steady-state keyframes have sagittal position z and lateral velocity zero.

TO-feasibility table (the input). `feasible[cs, cl, f, ns, nl, l, w]`, bool, shape
(C, C, 2, C, C, 3, 3): the one-walking-step transition from keyframe (cs, cl, f) to the next
apex cells (ns, nl) (stance foot 1 - f) with step-length class l and step-width class w
(0 small, 1 medium, 2 large) is feasible for the whole-body trajectory optimisation (§3.3.6)
and its MJX verification. Until those stages exist, `random_feasibility` makes one.

The game (hand-reduced from the slugs encoding of `keyframe_spec`, same plays):

  system node (k, wc, r, q)  --action (ns, nl, l, w) feasible from k-->  env node (t, wc', r, q)
  env node (t, wc, r, q)     --no push: k' = t | push to cell pair p: k' = (p, foot of t)-->
                             system node (k', wc, r', q')

wc is the width class of the last step (restricted after small or large, free after medium:
the rule G((w = small | w = large) -> X w = small)); r counts consecutive non-steady
keyframes (recovery within `recovery_steps`: G(~ss -> X ss | X X ss) for 2), q the keyframes
since the last push, capped (pushes at most once every `push_gap` steps:
G(p != none -> X p = none) for 2). A push that makes r exceed `recovery_steps` leads to a dead
system node (no moves: the system has violated its guarantee). The lateral velocity may only
decrease, by at most `max_drop` classes per step (thesis: medium -> medium | slow | zero).

Variants of the realizability finding (issue 5): "literal" (unrealizable), "a" (a push
restarts the recovery clock, the default), "b" (fast may drop to zero in one step), "c"
(pushes at most once every three steps).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from bttamp.synthesis._arena import BIG, AbstractArena
from bttamp.synthesis._expr import Table
from bttamp.synthesis._spec import Spec

SMALL, MEDIUM, LARGE = 0, 1, 2
RESTRICTED, FREE = 0, 1
_BLOCK_WORDS = 2**16  # words per block of a whole-row scan: temporaries stay in L2 (512 KiB)
VARIANTS = ("literal", "a", "b", "c")


@dataclass(frozen=True)
class KeyframeGameConfig:
    """Parameters of the keyframe game (see module docstring).

    Attributes:
      n_pos: position classes per axis (odd; the middle one is r_{p,z}).
      n_vel: velocity classes per axis (0 zero ... n_vel-1 fast).
      recovery_steps: most consecutive non-steady keyframes (thesis: 2).
      push_gap: pushes at most once every push_gap steps (thesis: 2; variant c: 3).
      restart_on_push: a push restarts the recovery clock (variant a).
      fast_to_zero: the fastest class may drop to zero in one step (variant b).
      max_drop: lateral velocity classes that may be dropped per step; None = ceil((n_vel-1)/2),
        which is the thesis' "one or two levels" for 4 classes and keeps "fast needs two steps".
      width_rule: apply G((w = small | w = large) -> X w = small).
      liveness: add GF(steady & left), GF(steady & right) under GF(quiet_steps push-free steps).
      quiet_steps: length of the push-free window of the environment assumption.
      init_sag_vel: sagittal velocity class of the initial keyframe; None = n_vel // 2 (medium).
    """

    n_pos: int = 3
    n_vel: int = 4
    recovery_steps: int = 2
    push_gap: int = 2
    restart_on_push: bool = True
    fast_to_zero: bool = False
    max_drop: int | None = None
    width_rule: bool = True
    liveness: bool = False
    quiet_steps: int = 3
    init_sag_vel: int | None = None

    def __post_init__(self):
        if self.n_pos < 1 or self.n_pos % 2 == 0:
            raise ValueError(f"KeyframeGameConfig.n_pos must be odd and >= 1, got {self.n_pos}")
        if self.n_vel < 2:
            raise ValueError(f"KeyframeGameConfig.n_vel must be >= 2, got {self.n_vel}")
        if self.recovery_steps < 1 or self.push_gap < 1 or self.quiet_steps < 1:
            raise ValueError("KeyframeGameConfig: recovery_steps, push_gap, quiet_steps >= 1")

    @classmethod
    def variant(cls, name: str, **kw) -> KeyframeGameConfig:
        """The thesis rules read literally, or with variant "a", "b" or "c" of issue 5."""
        if name not in VARIANTS:
            raise ValueError(f"unknown variant {name!r}; expected one of {VARIANTS}")
        base = {"restart_on_push": False, "fast_to_zero": False, "push_gap": 2}
        base.update(
            {"a": {"restart_on_push": True}, "b": {"fast_to_zero": True}, "c": {"push_gap": 3}}.get(
                name, {}
            )
        )
        base.update(kw)
        return cls(**base)

    # derived sizes -------------------------------------------------------------------------
    @property
    def cells(self) -> int:
        """C, cells per axis."""
        return self.n_pos * self.n_vel

    @property
    def n_keyframes(self) -> int:
        return 2 * self.cells**2

    @property
    def drop(self) -> int:
        return (self.n_vel) // 2 if self.max_drop is None else self.max_drop

    @property
    def q_max(self) -> int:
        return max(self.push_gap - 1, self.quiet_steps if self.liveness else 0)

    @property
    def n_wc(self) -> int:
        return 2 if self.width_rule else 1

    @property
    def mem_shape(self) -> tuple[int, int, int]:
        """(width classes, recovery counter values, push clock values)."""
        return (self.n_wc, self.recovery_steps + 1, self.q_max + 1)

    @property
    def init_keyframe(self) -> int:
        """k^ss_sys = ((z, m)_s, (z, zero)_l, right)."""
        z = self.n_pos // 2
        m = self.n_vel // 2 if self.init_sag_vel is None else self.init_sag_vel
        return ((z * self.n_vel + m) * self.cells + z * self.n_vel) * 2 + 1

    def replace(self, **kw) -> KeyframeGameConfig:
        return dataclasses.replace(self, **kw)


def cell_classes(cfg: KeyframeGameConfig) -> tuple[np.ndarray, np.ndarray]:
    """(position class, velocity class) of every cell index, each (C,) int."""
    c = np.arange(cfg.cells)
    return c // cfg.n_vel, c % cfg.n_vel


def steady_cells(cfg: KeyframeGameConfig) -> np.ndarray:
    """(C, C) bool: (sagittal cell, lateral cell) is steady state (Definition 3.3.3)."""
    pos, vel = cell_classes(cfg)
    return (pos == cfg.n_pos // 2)[:, None] & (vel == 0)[None, :]


def velocity_rule(cfg: KeyframeGameConfig) -> np.ndarray:
    """(C, C) bool over (current lateral cell, next lateral cell): allowed velocity change."""
    _, vel = cell_classes(cfg)
    v, vn = vel[:, None], vel[None, :]
    ok = (vn <= v) & (vn >= v - cfg.drop)
    if cfg.fast_to_zero:
        ok |= (v == cfg.n_vel - 1) & (vn == 0)
    return ok


def random_feasibility(key, cfg: KeyframeGameConfig, keep: float = 0.7) -> np.ndarray:
    """A random TO-feasibility table keeping each candidate transition with probability keep.

    Args:
      key: jax.random key.
      cfg: the game size.
      keep: probability that a transition is feasible (quantised to 1/256).

    Returns:
      (C, C, 2, C, C, 3, 3) bool, layout in the module docstring.
    """
    import jax

    c = cfg.cells
    thresh = int(round(keep * 256))  # keep is quantised to 1/256
    # the explicit jax key seeds a numpy stream: as reproducible, and no XLA compile per shape
    rng = np.random.default_rng(np.asarray(jax.random.key_data(key)).ravel().tolist())
    shape = (c, c, 2, c, c, 3, 3)
    out = np.empty(shape, dtype=bool)
    for i in range(c):  # chunks keep the uint8 draw small
        out[i] = rng.integers(0, 256, shape[1:], dtype=np.uint8) < thresh
    return out


def _check_table(cfg, feasible):
    c = cfg.cells
    want = (c, c, 2, c, c, 3, 3)
    feasible = np.asarray(feasible)
    if feasible.shape != want or feasible.dtype != bool:
        raise ValueError(
            f"TO-feasibility table: expected bool array of shape {want} "
            f"(cs, cl, foot, ns, nl, length, width) for {cfg.n_pos}x{cfg.n_vel} cells, got "
            f"{feasible.dtype} {feasible.shape}"
        )
    return feasible


def _pack(m: np.ndarray) -> np.ndarray:
    """Pack the last axis of a bool array into little-endian uint64 words."""
    n = m.shape[-1]
    pad = (-n) % 64
    if pad:
        m = np.concatenate([m, np.zeros(m.shape[:-1] + (pad,), bool)], axis=-1)
    b = np.packbits(m, axis=-1, bitorder="little")
    return np.ascontiguousarray(b).view(np.uint64)


class KeyframeArena(AbstractArena):
    """The keyframe game as an arena with bit-packed dense action relations.

    Node layout: system nodes (k, wc, r, q) first, in C order of shape
    (K, n_wc, R, Q); then environment nodes (t, wc, r, q) of the same shape; then one dead
    system node.

    Action relation, `rel`: (2 * n_wc * C^2, n_wc * S) uint64, S = ceil(C^2 / 64) words. Row
    `(f * n_wc + wc) * C^2 + c` is the current cell c with stance foot f and width class wc;
    its bits, segment w2 (S words) then bit n, say "the next cells n are reachable with a step
    whose width has class w2". A successor set of env nodes is packed the same way per
    (target foot, r, q) column, so one system node's cpre is one AND of two rows of
    `n_wc * S` words (`_meet`).

    Args:
      cfg: KeyframeGameConfig.
      feasible: TO-feasibility table (module docstring).
    """

    def __init__(self, cfg: KeyframeGameConfig, feasible):
        feasible = _check_table(cfg, feasible)
        self.cfg = cfg
        c, c2 = cfg.cells, cfg.cells**2
        self.c2, self.shape = c2, (cfg.n_keyframes,) + cfg.mem_shape
        self.ns = int(np.prod(self.shape))
        self.n = 2 * self.ns + 1
        self.dead = 2 * self.ns
        self.is_sys = np.zeros(self.n, bool)
        self.is_sys[: self.ns] = True
        self.is_sys[self.dead] = True
        n_wc, n_r, n_q = cfg.mem_shape
        self.rq = n_r * n_q
        self.init = np.array(
            [np.ravel_multi_index((cfg.init_keyframe, n_wc - 1, 0, n_q - 1), self.shape)]
        )
        self.feasible = feasible
        self.seg = (c2 + 63) // 64  # words per width segment
        self.words = n_wc * self.seg
        # feasible widths per (k, n): exists a length. The (length, width) axes are 9
        # contiguous bytes l * 3 + w: in blocks of rows that fit the cache, OR each byte with
        # the bytes 3 and 6 further on (contiguous), read every 9th byte per width, pack along
        # n, then apply the velocity rule (it reads the lateral cells only) on packed words.
        rows9 = feasible.reshape(2 * c2, 9 * c2).view(np.uint8)  # rows k = c * 2 + f
        vel = np.tile(velocity_rule(cfg), (1, c))  # (C lat, c2): next cell n = ns * C + nl
        velp = _pack(vel)[np.arange(c2) % c]  # (c2 current cells, seg)
        any_len = np.empty((3, 2 * c2, c2), np.uint8)
        step = max(8, 2**20 // (9 * c2))
        buf = np.empty((step, 9 * c2 - 6), np.uint8)
        for a in range(0, 2 * c2, step):
            blk = rows9[a : a + step]
            y = buf[: blk.shape[0]]
            np.bitwise_or(blk[:, :-6], blk[:, 3:-3], out=y)
            np.bitwise_or(y, blk[:, 6:], out=y)
            for w in range(3):
                any_len[w, a : a + step] = y[:, w::9]

        def by_width(ws):
            m = any_len[ws[0]]
            for w in ws[1:]:
                m = m | any_len[w]
            pw = _pack(m.view(bool)).reshape(c2, 2, self.seg) & velp[:, None, :]
            return pw.transpose(1, 0, 2)  # (2 feet, c2, seg)

        rel = np.zeros((2, n_wc, c2, n_wc, self.seg), np.uint64)
        if cfg.width_rule:
            small, large = by_width([SMALL]), by_width([LARGE])
            rel[:, RESTRICTED, :, RESTRICTED] = small
            rel[:, FREE, :, RESTRICTED] = small | large
            rel[:, FREE, :, FREE] = by_width([MEDIUM])
        else:
            rel[:, 0, :, 0] = by_width([SMALL, MEDIUM, LARGE])
        self.rel = rel.reshape(2 * n_wc * c2, self.words)
        # per system node (flat index s = ((c * 2 + f) * n_wc + wc) * RQ + rq): its row of
        # rel, its column of a packed env set, and the word of its last found successor
        cc, ff, ww, rr = np.unravel_index(np.arange(self.ns), (c2, 2, n_wc, self.rq))
        self.node_row = (ff * n_wc + ww) * c2 + cc
        self.node_col = (1 - ff) * self.rq + rr
        self.node_foot, self.node_rq = ff, rr
        self.node_base, self.node_cbase = self.node_row * self.words, self.node_col * self.words
        self.witness = np.zeros(self.ns, np.int64)
        self._env_tables()

    # -- environment side ----------------------------------------------------------------------
    def _env_tables(self):
        cfg = self.cfg
        ss = steady_cells(cfg).reshape(-1)  # (c2,)
        self.ss_cell = ss
        r = np.arange(cfg.recovery_steps + 1)
        q = np.arange(cfg.q_max + 1)
        # no push: r' = 0 if ss(t) else r + 1; q' = min(q + 1, q_max)
        self.r_nopush = np.where(ss[:, None], 0, r[None, :] + 1)  # (c2, R)
        self.q_nopush = np.minimum(q + 1, cfg.q_max)
        pushed = 1 if cfg.restart_on_push else r[None, :] + 1
        self.r_push = np.where(ss[:, None], 0, np.broadcast_to(pushed, (self.c2, r.size)))
        self.can_push = q >= cfg.push_gap - 1

    def _sys_index(self, k, wc, r, q):
        """Flat sys node index; r beyond recovery_steps -> dead node."""
        k, wc, r, q = np.broadcast_arrays(k, wc, r, q)
        ok = r <= self.cfg.recovery_steps
        idx = np.ravel_multi_index((k, wc, np.minimum(r, self.cfg.recovery_steps), q), self.shape)
        return np.where(ok, idx, self.dead)

    def env_successors(self):
        """(no-push successor (Ne,), push successor per pushed cell (2, wc, R, c2) for q' = 0).

        The push successor depends on the target keyframe only through its foot.
        """
        kk, wc, rr, qq = np.meshgrid(*[np.arange(s) for s in self.shape], indexing="ij")
        cell = kk // 2
        nopush = self._sys_index(kk, wc, self.r_nopush[cell, rr], self.q_nopush[qq])
        f, w2, r2, p = np.meshgrid(
            np.arange(2),
            np.arange(self.shape[1]),
            np.arange(self.shape[2]),
            np.arange(self.c2),
            indexing="ij",
        )
        push = self._sys_index(p * 2 + f, w2, self.r_push[p, r2], 0)
        return nopush.reshape(-1), push

    # -- AbstractArena ---------------------------------------------------------------------------
    def _split(self, z):
        return (
            z[: self.ns].reshape(self.shape),
            z[self.ns : 2 * self.ns].reshape(self.shape),
            bool(z[self.dead]),
        )

    def cpre(self, z, rows=None):
        zs, ze, zd = self._split(np.asarray(z, bool))
        out = np.zeros(self.n, bool)
        rs = None if rows is None else self._split(rows)
        out[: self.ns] = self._cpre_sys(ze, None if rs is None else rs[0]).reshape(-1)
        out[self.ns : 2 * self.ns] = self._cpre_env(zs, zd).reshape(-1)
        if rows is not None:
            out &= rows
        out[self.dead] = False
        return out

    def _cpre_env(self, zs, zd):
        """Env nodes all of whose successors (no push; every push if allowed) are in z."""
        nopush, push = self._succ_cache()
        if not hasattr(self, "_succ_s"):  # the same, as indices into [sys nodes, dead]
            dead_to = lambda a: np.where(a == self.dead, self.ns, a)
            self._succ_s = dead_to(nopush), dead_to(push)
        nopush, push = self._succ_s
        zx = np.empty(self.ns + 1, bool)
        zx[: self.ns] = zs.reshape(-1)
        zx[self.ns] = zd
        ok = zx[nopush].reshape(self.c2, 2, *self.shape[1:])
        pushok = zx[push].all(-1)[..., None] | ~self.can_push  # (2 feet, wc, R, Q)
        return ok & pushok

    def _succ_cache(self):
        if not hasattr(self, "_succ"):
            self._succ = self.env_successors()
        return self._succ

    def _pack_env(self, ze):
        """Pack an env node set (shape `self.shape`) as (2 * RQ, words): row foot * RQ + rq."""
        n_wc = self.shape[1]
        m = ze.reshape(self.c2, 2, n_wc, self.rq).transpose(1, 3, 2, 0)  # (foot, rq, w2, n)
        return _pack(m).reshape(2 * self.rq, self.words)

    def _meet(self, nodes, zp, use_witness):
        """For system nodes, a word of `rel[row] & zp[col]` that is not zero (a successor in z).

        One cheap probe first, one gathered word per node: the node's witness word (the word
        of its last found successor) for cpre, the first word that is nonzero in some column
        of zp for argmin. Only the nodes it misses (early exit per node) are scanned over
        whole rows, in blocks of `_BLOCK_WORDS` words (contiguous row copies, AND, any; a block
        that fits in cache measured 3x faster here than one large temporary).

        Args:
          nodes: (m,) int system node indices.
          zp: (2 * RQ, words) uint64 packed env set (`_pack_env`).
          use_witness: probe the witness words first (cpre); False scans in word order, so the
            word found is the first nonzero one (least successor index, argmin).

        Returns:
          (word (m,) int64, -1 where no successor is in z; val (m,) uint64 that word).
        """
        live = np.flatnonzero(zp.any(0))
        if not live.size:
            return np.full(nodes.size, -1, np.int64), np.zeros(nodes.size, np.uint64)
        rel_flat, zp_flat = self.rel.reshape(-1), zp.reshape(-1)
        base, cbase = self.node_base[nodes], self.node_cbase[nodes]
        w = self.witness[nodes] if use_witness else np.full(nodes.size, live[0])
        val = rel_flat[base + w] & zp_flat[cbase + w]
        todo = np.flatnonzero(val == 0)
        word = w.copy()
        word[todo] = -1
        row, col = self.node_row[nodes], self.node_col[nodes]
        sub_words = live if live.size < self.words // 2 else None
        step = max(256, _BLOCK_WORDS // self.words)
        for b in range(0, todo.size, step):
            t = todo[b : b + step]
            r, z = np.take(self.rel, row[t], axis=0), np.take(zp, col[t], axis=0)
            if sub_words is not None:
                r, z = r[:, sub_words], z[:, sub_words]
            sub = np.bitwise_and(r, z, out=r)
            nz = sub != 0
            h = np.flatnonzero(nz.any(1))
            first = nz[h].argmax(1)
            word[t[h]] = first if sub_words is None else sub_words[first]
            val[t[h]] = sub[h, first]
        if use_witness and todo.size:
            found = todo[word[todo] >= 0]
            self.witness[nodes[found]] = word[found]
        return word, val

    def _cpre_sys(self, ze, rows):
        """(ns,) bool: system nodes with a successor in the env set ze (shape `self.shape`)."""
        nodes = np.arange(self.ns) if rows is None else np.flatnonzero(rows.reshape(-1))
        out = np.zeros(self.ns, bool)
        if nodes.size and ze.any():
            word, _ = self._meet(nodes, self._pack_env(ze), use_witness=True)
            out[nodes[word >= 0]] = True
        return out

    def relation_rows(self, f: int, wc: int, w2: int, cells) -> np.ndarray:
        """Rows of the relation (f, wc) -> width class w2 for the given current cells.

        Returns:
          (len(cells), C^2) bool over next cells n.
        """
        r = (f * self.shape[1] + wc) * self.c2 + np.asarray(cells)
        b = self.rel[r, w2 * self.seg : (w2 + 1) * self.seg].view(np.uint8)
        return np.unpackbits(b, axis=-1, bitorder="little")[..., : self.c2].astype(bool)

    def argmin_successor(self, key, sys, rows=None):
        return self._argmin_sys(key, rows) if sys else self._argmin_env(key)

    def _argmin_env(self, key):
        nopush, push = self._succ_cache()
        out = np.full(self.n, -1, dtype=np.int64)
        kn = key[nopush].reshape(self.shape)
        kp = key[push]  # (2, wc, R, c2)
        pbest = push[*np.indices(kp.shape[:-1]), np.argmin(kp, -1)]  # (2, wc, R)
        pkey = kp.min(-1)
        foot = np.arange(self.shape[0]) % 2
        pk = np.where(self.can_push[None, None, None, :], pkey[foot][..., None], BIG)
        pn = np.broadcast_to(pbest[foot][..., None], self.shape)
        best = np.where(pk < kn, pn, nopush.reshape(self.shape))
        bkey = np.minimum(pk, kn)
        out[self.ns : 2 * self.ns] = np.where(bkey < BIG, best, -1).reshape(-1)
        return out

    def _argmin_sys(self, key, rows):
        """Least-key env successor of sys nodes: for each key level (ascending), the nodes
        still open that have a successor of key <= level take their first such one."""
        n_wc = self.shape[1]
        ke = key[self.ns : 2 * self.ns]
        out = np.full(self.n, -1, dtype=np.int64)
        todo = np.arange(self.ns) if rows is None else np.flatnonzero(rows[: self.ns])
        for lv in np.unique(ke[ke < BIG]):
            if not todo.size:
                break
            word, val = self._meet(todo, self._pack_env(ke <= lv), use_witness=False)
            hit = word >= 0
            nodes = todo[hit]
            w2, cell = np.divmod(word[hit] * 64 + _low_bit(val[hit]), 64 * self.seg)
            t = cell * 2 + (1 - self.node_foot[nodes])
            out[nodes] = self.ns + (t * n_wc + w2) * self.rq + self.node_rq[nodes]
            todo = todo[~hit]
        return out

    def csr(self):
        nopush, push = self._succ_cache()
        rows, cols = [], []
        k_all = np.arange(self.ns)
        kk, wc, rr, qq = np.unravel_index(k_all, self.shape)
        cell, f = kk // 2, kk % 2
        for w2 in range(self.shape[1]):
            # sys -> env: all next cells allowed by relation_rows(f, wc, w2)
            src_l, n_l = [], []
            for ff in range(2):
                for w1 in range(self.shape[1]):
                    sel = np.flatnonzero((f == ff) & (wc == w1))
                    s_, n_ = np.nonzero(self.relation_rows(ff, w1, w2, cell[sel]))
                    src_l.append(sel[s_])
                    n_l.append(n_)
            src, ncell = np.concatenate(src_l), np.concatenate(n_l)
            t = ncell * 2 + (1 - f[src])
            rows.append(src)
            cols.append(
                self.ns
                + np.ravel_multi_index((t, np.full_like(t, w2), rr[src], qq[src]), self.shape)
            )
        e_idx = np.arange(self.ns)
        rows.append(self.ns + e_idx)
        cols.append(nopush)
        ek, ew, er, eq = np.unravel_index(e_idx, self.shape)
        can = self.can_push[eq]
        src = np.repeat(e_idx[can], self.c2)
        rows.append(self.ns + src)
        cols.append(push[ek[can] % 2, ew[can], er[can]].reshape(-1))
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        order = np.lexsort((cols, rows))
        rows, cols = rows[order], cols[order]
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=self.n))])
        return indptr, cols

    # -- goals -----------------------------------------------------------------------------------
    def goals(self) -> tuple[np.ndarray, np.ndarray]:
        """(env_goals (I, n), sys_goals (G, n)) of the configured spec."""
        if not self.cfg.liveness:
            return np.zeros((0, self.n), bool), np.zeros((0, self.n), bool)
        kk, _, _, qq = np.indices(self.shape).reshape(4, -1)
        ss = self.ss_cell[kk // 2]
        pad = lambda a: np.concatenate([a, np.zeros(self.n - self.ns, bool)])
        sys_goals = np.stack([pad(ss & (kk % 2 == f)) for f in (0, 1)])
        env_goals = pad(qq >= self.cfg.quiet_steps)[None]
        return env_goals, sys_goals


def _low_bit(words: np.ndarray) -> np.ndarray:
    """Index (0..63) of the lowest set bit of each nonzero uint64 word."""
    low = words & (~words + np.uint64(1))
    return np.log2(low.astype(np.float64)).astype(np.int64)


def _first_length(feasible: np.ndarray) -> np.ndarray:
    """Preferred feasible length class per (cs, cl, f, ns, nl, w): medium, then small, large."""
    out = np.full(feasible.shape[:5] + (3,), -1, dtype=np.int8)
    for length in (LARGE, SMALL, MEDIUM):
        out = np.where(feasible[..., length, :], np.int8(length), out)
    return out


def keyframe_spec(cfg: KeyframeGameConfig, feasible) -> Spec:
    """The keyframe game as a GR(1) `Spec` in the structured-slugs style (module docstring).

    Inputs: p (0 no push, 1 + ps * C + pl a push to cell pair (ps, pl)), q (push clock).
    Outputs: ks, kl, f (current keyframe after the push), ts, tl, len, w (the action chosen at
    this keyframe: next cells, step length and width classes), r (recovery counter).
    Its plays are those of `KeyframeArena` (tests compare both solvers); this encoding is what
    slugs and omega are given.
    """
    feasible = _check_table(cfg, feasible)
    c, qm, rs = cfg.cells, cfg.q_max, cfg.recovery_steps
    s = Spec()
    p, q = s.env("p", 0, c * c), s.env("q", 0, qm)
    ks, kl, f = s.sys("ks", 0, c - 1), s.sys("kl", 0, c - 1), s.sys("f", 0, 1)
    ts, tl = s.sys("ts", 0, c - 1), s.sys("tl", 0, c - 1)
    ln, w, r = s.sys("len", 0, 2), s.sys("w", 0, 2), s.sys("r", 0, rs)
    nx = lambda v: v.next
    push_tab = np.zeros((c * c + 1, c, c), bool)
    push_tab[0] = True
    push_tab[1 + np.arange(c * c), np.arange(c * c) // c, np.arange(c * c) % c] = True
    feas = lambda a, b, fo, x, y, le, wi: Table((a, b, fo, x, y, le, wi), feasible)
    vel = lambda a, b: Table((a, b), velocity_rule(cfg))
    ss = lambda a, b: Table((a, b), steady_cells(cfg))
    k0 = cfg.init_keyframe
    cs0, cl0 = divmod(k0 // 2, c)
    s.add("env_init", (p == 0) & (q == qm))
    s.add("env_trans", (nx(p) != 0).implies(q >= cfg.push_gap - 1))
    s.add("env_trans", (nx(p) != 0).implies(nx(q) == 0))
    s.add("env_trans", ((nx(p) == 0) & (q < qm)).implies(nx(q) == q + 1))
    s.add("env_trans", ((nx(p) == 0) & (q == qm)).implies(nx(q) == qm))
    s.add("sys_init", (ks == cs0) & (kl == cl0) & (f == 1) & (r == 0))
    s.add("sys_init", feas(ks, kl, f, ts, tl, ln, w) & vel(kl, tl))
    s.add("sys_trans", (nx(p) == 0).implies((nx(ks) == ts) & (nx(kl) == tl)))
    s.add("sys_trans", Table((nx(p), nx(ks), nx(kl)), push_tab))
    s.add("sys_trans", nx(f) != f)
    s.add("sys_trans", feas(nx(ks), nx(kl), nx(f), nx(ts), nx(tl), nx(ln), nx(w)))
    s.add("sys_trans", vel(nx(kl), nx(tl)))
    if cfg.width_rule:
        s.add("sys_trans", ((w == SMALL) | (w == LARGE)).implies(nx(w) == SMALL))
    s.add("sys_trans", ss(nx(ks), nx(kl)).implies(nx(r) == 0))
    if cfg.restart_on_push:
        s.add("sys_trans", (~ss(nx(ks), nx(kl)) & (nx(p) != 0)).implies(nx(r) == 1))
        s.add("sys_trans", (~ss(nx(ks), nx(kl)) & (nx(p) == 0)).implies(nx(r) == r + 1))
    else:
        s.add("sys_trans", (~ss(nx(ks), nx(kl))).implies(nx(r) == r + 1))
    if cfg.liveness:
        s.add("env_liveness", q >= cfg.quiet_steps)
        s.add("sys_liveness", ss(ks, kl) & (f == 0))
        s.add("sys_liveness", ss(ks, kl) & (f == 1))
    return s
