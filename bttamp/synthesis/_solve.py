"""The GR(1) fixpoint, winning strategies and counter-strategies on an explicit arena.

Winning region (Piterman, Pnueli & Sa'ar 2006, eq. (1); Bloem et al. 2012, JCSS 78(3)):

    Z = nu Z. AND_j mu Y. OR_i nu X. (J^s_j & cpre Z) | cpre Y | (~J^e_i & cpre X)

The engine is written against `AbstractArena` only (cpre / epre / argmin_successor).

Strategy (arrays, memory = index of the system goal pursued). Every node v of Z gets, per goal
j, a key `rank * n_env_goals + layer`: `rank` is the first Y iterate holding v, `layer` the
least i whose X fixpoint of that iterate holds v. A system node moves to its successor of least
key; the goal index advances past every goal the current node satisfies. Along any play the key
never increases while the goal is unchanged, and it can stay constant forever only in X-layer
nodes of one layer i, which all violate J^e_i: so either the goal is reached or the environment
breaks its assumption i (the lexicographic form of the rho_1..rho_3 rules of Bloem et al.).

Counter-strategy (when the initial node is losing), from the negated formula

    ~Z = mu W. OR_j nu Y. AND_i mu X. (~J^s_j | epre W) & epre Y & (J^e_i | epre X)

computed level by level (each level L = one j and the W before it). The environment, with
memory (L, i): drops to a lower level when it can (epre W), otherwise walks down the X ranks
towards J^e_i, and on reaching it moves back into Y_L and targets J^e_{i+1}. It therefore
visits every J^e_i infinitely often, never J^s_j after the last drop, or ends the play in a
system deadlock (a safety violation).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bttamp.synthesis._arena import BIG, AbstractArena


class Strategy(NamedTuple):
    """A winning system strategy as arrays (a finite-state machine with G memory values).

    Fields:
      move: (G, n) int64, for a system node v in the winning region and goal g, the successor
        to take; -1 for environment nodes and losing nodes.
      next_goal: (G, n) int64, the goal after visiting node v with goal g.
      keys: (G, n) int64 progress keys (rank * n_env_goals + layer; BIG outside Z).
    """

    move: np.ndarray
    next_goal: np.ndarray
    keys: np.ndarray


class CounterLevel(NamedTuple):
    """One level of the environment's winning region (see module docstring).

    Fields:
      j: the system goal this level blocks.
      below: (n,) bool, environment-winning nodes of lower levels (W before this level).
      y: (n,) bool, the nu-Y set of this level.
      xrank: (I, n) int64, rank in the mu-X fixpoint for env goal i (BIG if absent).
    """

    j: int
    below: np.ndarray
    y: np.ndarray
    xrank: np.ndarray


class CounterStrategy(NamedTuple):
    """Environment counter-strategy: levels plus the level of each losing node.

    Fields:
      levels: tuple of CounterLevel.
      level_of: (n,) int64 level index of each environment-winning node, -1 elsewhere.
    """

    levels: tuple
    level_of: np.ndarray


class Solution(NamedTuple):
    """The answer of `solve`.

    Fields:
      realizable: all initial nodes are in the winning region.
      win: (n,) bool winning region of the system.
      strategy: Strategy if realizable, else None.
      counter: CounterStrategy if not realizable, else None.
      n_cpre: number of cpre/epre evaluations (work measure).
    """

    realizable: bool
    win: np.ndarray
    strategy: Strategy | None
    counter: CounterStrategy | None
    n_cpre: int


class _Counted:
    def __init__(self, arena: AbstractArena):
        self.a, self.count = arena, 0

    def cpre(self, z, rows=None):
        self.count += 1
        return self.a.cpre(z, rows)

    def epre(self, z):
        self.count += 1
        return self.a.epre(z)


def _goals(goals, n) -> np.ndarray:
    g = np.asarray(goals, dtype=bool).reshape(-1, n) if len(goals) else np.ones((1, n), bool)
    return g


def safe_region(arena: AbstractArena, counter: _Counted | None = None) -> np.ndarray:
    """nu Z. cpre Z: nodes from which the system can keep playing forever."""
    c = counter or _Counted(arena)
    z = np.ones(arena.n, bool)
    while True:
        z1 = c.cpre(z, rows=z)
        if (z1 == z).all():
            return z
        z = z1


def _y_layers(c: _Counted, z, start, je):
    """mu Y for one system goal, restricted to z; returns (Y, keys)."""
    n_i = je.shape[0]
    y = np.zeros_like(z)
    keys = np.full(z.shape, BIG, dtype=np.int64)
    r = 0
    while True:
        r += 1
        unless = start | y | c.cpre(y, rows=z & ~y)
        new_y = y.copy()
        for i in range(n_i):
            x = z.copy()
            while True:
                x1 = unless | (c.cpre(x, rows=x & ~je[i] & ~unless) & ~je[i])
                if (x1 == x).all():
                    break
                x = x1
            fresh = x & ~new_y
            keys[fresh] = r * n_i + i
            new_y |= x
        if (new_y == y).all():
            return y, keys
        y = new_y


def winning_region(arena: AbstractArena, env_goals, sys_goals, counter=None):
    """The GR(1) fixpoint Z and the progress keys of its final iteration.

    Args:
      arena: the game.
      env_goals: (I, n) bool assumptions J^e_i (I may be 0: no assumption).
      sys_goals: (G, n) bool guarantees J^s_j (G may be 0: safety game).

    Returns:
      (Z (n,) bool, keys (G, n) int64).
    """
    c = counter or _Counted(arena)
    je, js = _goals(env_goals, arena.n), _goals(sys_goals, arena.n)
    z = safe_region(arena, c)
    while True:
        cz = c.cpre(z, rows=z)
        keys = np.full((js.shape[0], arena.n), BIG, dtype=np.int64)
        z_in = z.copy()
        for j in range(js.shape[0]):
            y, keys[j] = _y_layers(c, z, js[j] & cz & z, je)
            z = z & y
        if (z == z_in).all():
            return z, keys


def _strategy(arena: AbstractArena, z, keys, js) -> Strategy:
    g_n = keys.shape[0]
    move = np.stack([arena.argmin_successor(np.where(z, k, BIG), sys=True, rows=z) for k in keys])
    move[:, ~z] = -1
    next_goal = np.empty((g_n, arena.n), dtype=np.int64)
    for g in range(g_n):
        cur = np.full(arena.n, g, dtype=np.int64)
        done = np.zeros(arena.n, bool)
        for step in range(g_n):  # skip every goal the node satisfies, at most one round
            gg = (g + step) % g_n
            hit = js[gg] & ~done
            cur[hit] = (gg + 1) % g_n
            done |= ~js[gg]
        next_goal[g] = cur
    return Strategy(move, next_goal, keys)


def counter_levels(arena: AbstractArena, env_goals, sys_goals, counter=None) -> CounterStrategy:
    """Level decomposition of the environment's winning region (module docstring)."""
    c = counter or _Counted(arena)
    je, js = _goals(env_goals, arena.n), _goals(sys_goals, arena.n)
    w = np.zeros(arena.n, bool)
    level_of = np.full(arena.n, -1, dtype=np.int64)
    levels = []
    grown = True
    while grown:
        grown = False
        for j in range(js.shape[0]):
            base = ~js[j] | c.epre(w)
            y = np.ones(arena.n, bool)
            while True:
                xrank = np.full((je.shape[0], arena.n), BIG, dtype=np.int64)
                ey = c.epre(y)
                new_y = np.ones(arena.n, bool)
                for i in range(je.shape[0]):
                    x = np.zeros(arena.n, bool)
                    t = 0
                    while True:
                        t += 1
                        x1 = x | (base & ey & (je[i] | c.epre(x)))
                        xrank[i, x1 & ~x] = t
                        if (x1 == x).all():
                            break
                        x = x1
                    new_y &= x
                if (new_y == y).all():
                    break
                y = new_y
            fresh = y & ~w
            if fresh.any():
                level_of[fresh] = len(levels)
                levels.append(CounterLevel(j, w.copy(), y, xrank))
                w = w | y
                grown = True
    return CounterStrategy(tuple(levels), level_of)


def counter_step(counter: CounterStrategy, env_goals, v: int, succ, mem):
    """One step of the environment's counter-strategy at node v.

    Args:
      counter: the counter-strategy.
      env_goals: (I, n) bool (I may be 0).
      v: current node.
      succ: (k,) int successors of v.
      mem: (L, i), the level committed to and the env goal targeted; None at the start.

    Returns:
      (successor to take if v is an environment node, else -1; the new memory).
    """
    je = _goals(env_goals, counter.level_of.shape[0])
    lv = int(counter.level_of[v])
    if mem is None or 0 <= lv < mem[0]:
        mem = (lv, 0)
    big_l, i = mem
    if big_l < 0:
        raise ValueError(f"node {v} is not in the environment's winning region")
    lev = counter.levels[big_l]
    reached = bool(je[i, v])
    if reached:
        i = (i + 1) % je.shape[0]
    succ = np.asarray(succ, dtype=np.int64)
    if not succ.size:
        return -1, (big_l, i)
    lower = lev.below[succ]
    if lower.any():
        cand = succ[lower]
        return int(cand[np.argmin(counter.level_of[cand])]), (big_l, i)
    rank = lev.xrank[i, succ]
    if reached:
        rank = np.where(lev.y[succ], rank, BIG)
    return int(succ[np.argmin(rank)]), (big_l, i)


def solve(arena: AbstractArena, env_goals=(), sys_goals=(), counterstrategy: bool = True):
    """Solve the GR(1) game `(AND_i GF env_goals[i]) -> (AND_j GF sys_goals[j])` on `arena`.

    Args:
      arena: the game (safety is in its edges: no successor = violation).
      env_goals: (I, n) bool or empty.
      sys_goals: (G, n) bool or empty (then the game is a safety game).
      counterstrategy: compute the environment's levels when unrealizable.

    Returns:
      Solution.
    """
    c = _Counted(arena)
    env_goals = np.asarray(env_goals, dtype=bool).reshape(-1, arena.n)
    sys_goals = np.asarray(sys_goals, dtype=bool).reshape(-1, arena.n)
    z, keys = winning_region(arena, env_goals, sys_goals, c)
    realizable = bool(z[arena.init].all())
    strat = counter = None
    if realizable:
        strat = _strategy(arena, z, keys, _goals(sys_goals, arena.n))
    elif counterstrategy:
        counter = counter_levels(arena, env_goals, sys_goals, c)
    return Solution(realizable, z, strat, counter, c.count)
