"""Keyframe synthesis end to end: strategy tables, the decision maker P = DM(k^c), the jitted
lookup, and a readable counter-strategy.

`synthesize_keyframe(cfg, feasible)` builds the `KeyframeArena`, solves it and, when
realizable, exports `KeyframeTables`: plain integer arrays indexed by
(goal, keyframe, width class, recovery counter, push clock). `keyframe_step` reads them inside
`jit` (Algorithm 1, the `DM` call at a keyframe instant); `decision_maker` rolls the strategy
out on the host until a steady-state keyframe, giving the action plan {k^c, ..., k^f = k^ss}.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bttamp.synthesis._keyframe import (
    FREE,
    LARGE,
    MEDIUM,
    RESTRICTED,
    SMALL,
    KeyframeArena,
    KeyframeGameConfig,
    cell_classes,
    steady_cells,
)
from bttamp.synthesis._solve import Solution, counter_step, solve


class KeyframeTables(NamedTuple):
    """Winning keyframe strategy as arrays (numpy or jax), shape S = (G, K, n_wc, R, Q).

    Fields:
      next_s, next_l: S int32 next sagittal / lateral cell (-1 where losing).
      length, width: S int32 step length / width class of the action (0 small .. 2 large).
      next_goal: S int32 liveness goal after this keyframe (memory of the FSM).
      steady: (C, C) bool steady-state cells (Definition 3.3.3).
      consts: (4,) int32 [recovery_steps, q_max, restart_on_push, width_rule].
    """

    next_s: np.ndarray
    next_l: np.ndarray
    length: np.ndarray
    width: np.ndarray
    next_goal: np.ndarray
    steady: np.ndarray
    consts: np.ndarray


class KeyframeMemory(NamedTuple):
    """Decision-maker memory between keyframes (int32 scalars or batched arrays).

    Fields: goal (liveness goal pursued), wc (width class of the last step: 0 restricted,
    1 free), r (consecutive non-steady keyframes), q (keyframes since the last push, capped).
    """

    goal: object
    wc: object
    r: object
    q: object


class KeyframeSynthesis(NamedTuple):
    """Result of `synthesize_keyframe`: config, arena, solution and (if realizable) tables."""

    cfg: KeyframeGameConfig
    arena: KeyframeArena
    solution: Solution
    tables: KeyframeTables | None

    @property
    def realizable(self) -> bool:
        return self.solution.realizable


def synthesize_keyframe(cfg: KeyframeGameConfig, feasible, counterstrategy=True):
    """Build, solve and export the keyframe game.

    Args:
      cfg: the game.
      feasible: TO-feasibility table, (C, C, 2, C, C, 3, 3) bool (see `_keyframe`).
      counterstrategy: compute the environment's counter-strategy when unrealizable.

    Returns:
      KeyframeSynthesis.
    """
    arena = KeyframeArena(cfg, feasible)
    env_goals, sys_goals = arena.goals()
    sol = solve(arena, env_goals, sys_goals, counterstrategy=counterstrategy)
    tables = export_tables(arena, sol) if sol.realizable else None
    return KeyframeSynthesis(cfg, arena, sol, tables)


def export_tables(arena: KeyframeArena, sol: Solution) -> KeyframeTables:
    """Turn the arena strategy into KeyframeTables (actions with length and width classes)."""
    cfg, st = arena.cfg, sol.strategy
    g_n, ns_ = st.move.shape[0], arena.ns
    shape = (g_n,) + arena.shape
    n_wc, rq, c2 = arena.shape[1], arena.rq, arena.c2
    mv = st.move[:, :ns_].reshape(-1)
    sel = np.flatnonzero(mv >= 0)  # only the moves of winning system nodes
    env = mv[sel] - ns_  # env node ((t * n_wc + wc2) * R + r) * Q + q
    t, wc2 = env // (n_wc * rq), env // rq % n_wc
    node = sel % ns_  # sys node ((k * n_wc + wc) * R + r) * Q + q
    k, wc = node // (n_wc * rq), node // rq % n_wc
    # feasible (length, width) pairs of each chosen step, 9 bytes: index length * 3 + width
    f9 = arena.feasible.reshape(-1, 9).view(np.uint8)[k * c2 + t // 2]  # (m, 9)
    fw = lambda w: f9[:, w] | f9[:, 3 + w] | f9[:, 6 + w]  # some length has width w
    if cfg.width_rule:
        small_ok = fw(SMALL).astype(bool)
        width = np.where(wc2 == FREE, MEDIUM, np.where((wc == RESTRICTED) | small_ok, SMALL, LARGE))
    else:
        width = np.where(fw(SMALL), SMALL, np.where(fw(MEDIUM), MEDIUM, LARGE))
    lens = lambda length: np.take_along_axis(f9, (length * 3 + width)[:, None], 1)[:, 0]
    length = np.where(lens(MEDIUM), MEDIUM, np.where(lens(SMALL), SMALL, LARGE))

    def scatter(a):
        out = np.full(g_n * ns_, -1, np.int32)
        out[sel] = a
        return out.reshape(shape)

    n = t // 2
    ng = st.next_goal[:, :ns_].reshape(shape).astype(np.int32)
    consts = np.array(
        [cfg.recovery_steps, cfg.q_max, cfg.restart_on_push, cfg.width_rule], np.int32
    )
    return KeyframeTables(
        scatter(n // cfg.cells),
        scatter(n % cfg.cells),
        scatter(length),
        scatter(width),
        ng,
        steady_cells(cfg),
        consts,
    )


def initial_memory(tables: KeyframeTables) -> KeyframeMemory:
    """Memory before the initial keyframe: its first `keyframe_step` (no push) lands on s_init."""
    g = np.int32(0)
    return KeyframeMemory(g, np.int32(FREE if tables.consts[3] else 0), g, tables.consts[1])


def keyframe_step(tables: KeyframeTables, mem: KeyframeMemory, cs, cl, foot, pushed):
    """One decision at a keyframe instant; pure jax.numpy, jittable and vmappable.

    Args:
      tables: KeyframeTables (jax arrays).
      mem: KeyframeMemory after the previous keyframe.
      cs, cl: int32 current sagittal / lateral cell (estimated, after any push).
      foot: int32 current stance foot (0 left, 1 right).
      pushed: bool, a perturbation happened since the previous keyframe.

    Returns:
      ((next_s, next_l, length, width) int32, all -1 if the state is outside the winning
      region, e.g. a recovery deadline was missed; new KeyframeMemory).
    """
    import jax.numpy as jnp

    r_max, q_max, restart, width_rule = (tables.consts[i] for i in range(4))
    ss = tables.steady[cs, cl]
    q = jnp.where(pushed, 0, jnp.minimum(mem.q + 1, q_max))
    r_push = jnp.where(restart.astype(bool), 1, mem.r + 1)
    r = jnp.where(ss, 0, jnp.where(pushed, r_push, mem.r + 1))
    alive = r <= r_max
    rc = jnp.minimum(r, r_max)
    k = (cs * tables.steady.shape[1] + cl) * 2 + foot
    goal = tables.next_goal[mem.goal, k, mem.wc, rc, q]
    idx = (goal, k, mem.wc, rc, q)
    act = tuple(
        jnp.where(alive, a[idx], -1)
        for a in (tables.next_s, tables.next_l, tables.length, tables.width)
    )
    wc = jnp.where(width_rule.astype(bool), jnp.where(act[3] == MEDIUM, FREE, RESTRICTED), 0)
    return act, KeyframeMemory(
        goal, wc.astype(jnp.int32), rc.astype(jnp.int32), q.astype(jnp.int32)
    )


def decision_maker(
    synth: KeyframeSynthesis,
    cs: int,
    cl: int,
    foot: int,
    mem=None,
    pushed: bool = False,
    max_steps: int | None = None,
):
    """P = DM(k^c) of Algorithm 1: the action plan from keyframe k^c to a steady state.

    Rolls the strategy out on the host assuming no further pushes, and stops at the first
    steady-state keyframe reached after at least one step.

    Args:
      synth: a realizable KeyframeSynthesis.
      cs, cl, foot: the current keyframe k^c.
      mem: KeyframeMemory before k^c (None: the initial memory).
      pushed: whether k^c was reached through a push.
      max_steps: bound on the roll-out (default recovery_steps + 1).

    Returns:
      (plan, mem): plan is a list of dicts {"k": (cs, cl, foot), "next": (ns, nl, 1 - foot),
      "length": l, "width": w}; the last "next" is steady state.

    Raises:
      ValueError: if the game is unrealizable or k^c is outside the winning region.
    """
    if synth.tables is None:
        raise ValueError("decision_maker: the keyframe game is unrealizable (no strategy)")
    tb = synth.tables
    mem = initial_memory(tb) if mem is None else mem
    steps = max_steps or synth.cfg.recovery_steps + 1
    plan = []
    for _ in range(steps):
        (ns, nl, ln, wd), mem = _host_step(tb, mem, cs, cl, foot, pushed)
        if ns < 0:
            raise ValueError(
                f"decision_maker: keyframe {(cs, cl, foot)} with memory {mem} is "
                "outside the winning region"
            )
        plan.append({"k": (cs, cl, foot), "next": (ns, nl, 1 - foot), "length": ln, "width": wd})
        cs, cl, foot, pushed = ns, nl, 1 - foot, False
        if tb.steady[cs, cl]:
            break
    return plan, mem


def _host_step(tb, mem, cs, cl, foot, pushed):
    r_max, q_max, restart, width_rule = (int(x) for x in tb.consts)
    ss = bool(tb.steady[cs, cl])
    q = 0 if pushed else min(int(mem.q) + 1, q_max)
    r = 0 if ss else (1 if (pushed and restart) else int(mem.r) + 1)
    if r > r_max:
        return (-1, -1, -1, -1), mem
    k = (cs * tb.steady.shape[1] + cl) * 2 + foot
    goal = int(tb.next_goal[int(mem.goal), k, int(mem.wc), r, q])
    idx = (goal, k, int(mem.wc), r, q)
    act = tuple(int(a[idx]) for a in (tb.next_s, tb.next_l, tb.length, tb.width))
    wc = (FREE if act[3] == MEDIUM else RESTRICTED) if width_rule else 0
    return act, KeyframeMemory(goal, wc, r, q)


def cell_name(cfg: KeyframeGameConfig, cell: int) -> str:
    """Readable name of a cell, e.g. "(z,fast)" (positions n..p, velocities zero..fast)."""
    pos, vel = cell_classes(cfg)
    pz = cfg.n_pos // 2
    p = int(pos[cell]) - pz
    pn = "z" if p == 0 else ("n" if p < 0 else "p") + (str(abs(p)) if cfg.n_pos > 3 else "")
    v = int(vel[cell])
    names4 = ["zero", "slow", "medium", "fast"]
    vn = (
        names4[v]
        if cfg.n_vel == 4
        else ("zero" if v == 0 else "fast" if v == cfg.n_vel - 1 else f"v{v}")
    )
    return f"({pn},{vn})"


def keyframe_name(cfg: KeyframeGameConfig, k: int) -> str:
    c = cfg.cells
    return (
        f"s{cell_name(cfg, k // 2 // c)} l{cell_name(cfg, k // 2 % c)} "
        f"{'right' if k % 2 else 'left'}"
    )


def explain_counterstrategy(synth: KeyframeSynthesis, max_steps: int = 12) -> str:
    """A play of the environment's counter-strategy against a system that resists as long as
    it can (it moves to the successor of highest counter-strategy level, preferring steady
    keyframes), as text (the counter-strategy wins against every system reply; see
    `check_counterstrategy` for the exhaustive proof)."""
    if synth.solution.counter is None:
        raise ValueError("explain_counterstrategy: the game is realizable")
    ar, cfg, counter = synth.arena, synth.cfg, synth.solution.counter
    env_goals, _ = ar.goals()
    ip, ix = ar.csr()
    v, mem = int(ar.init[0]), None
    lines = ["environment counter-strategy (the system loses from the initial keyframe):"]
    for step in range(max_steps):
        succ = ix[ip[v] : ip[v + 1]]
        if v == ar.dead:
            lines.append(f"  step {step}: recovery deadline missed -> system guarantee violated")
            break
        u, mem = counter_step(counter, env_goals, v, succ, mem)
        k, wc, r, q = np.unravel_index(v % ar.ns, ar.shape)
        if ar.is_sys[v]:
            if not succ.size:
                lines.append(f"  step {step}: {keyframe_name(cfg, k)}: no feasible action")
                break
            tk = np.unravel_index(succ - ar.ns, ar.shape)[0]
            score = counter.level_of[succ] * 2 + ar.ss_cell[tk // 2]  # resist, stay steady
            u = int(succ[np.argmax(score)])
            t = np.unravel_index(u - ar.ns, ar.shape)[0]
            lines.append(
                f"  step {step}: at {keyframe_name(cfg, k)} (r={r}, q={q}) system "
                f"steps towards {keyframe_name(cfg, t)}"
            )
        else:
            nk = np.unravel_index(u % ar.ns, ar.shape)[0] if u != ar.dead else None
            push = u != ar._succ_cache()[0][v - ar.ns]
            what = (
                f"pushes to {keyframe_name(cfg, nk)}"
                if push and nk is not None
                else "pushes again (to a non-steady keyframe)"
                if push
                else "does not push"
            )
            lines.append(f"    environment {what}")
        v = u
    return "\n".join(lines)
