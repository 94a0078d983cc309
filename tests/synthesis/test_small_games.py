"""Small GR(1) games whose answers are derived by hand in the comments."""

import numpy as np
import pytest

from bttamp.synthesis import (
    GraphArena,
    Spec,
    check_counterstrategy,
    check_spec_strategy,
    check_strategy,
    compile_spec,
    solve,
)


def _solve_checked(spec):
    c = compile_spec(spec)
    sol = solve(c.arena, c.env_goals, c.sys_goals)
    if sol.realizable:
        check_strategy(c.arena, c.env_goals, c.sys_goals, sol.strategy)
        check_spec_strategy(c, sol.strategy)
    else:
        check_counterstrategy(c.arena, c.env_goals, c.sys_goals, sol.counter)
    return c, sol


def _win_states(c, sol):
    return {tuple(c.decode(s).values()) for s in np.flatnonzero(sol.win[: c.n_states])}


def test_follow_input_needs_the_assumption():
    # y' = x' and GF y = 0: the system copies x, so it sees 0 infinitely often iff x does.
    s = Spec()
    x, y = s.env("x", 0, 2), s.sys("y", 0, 2)
    s.sys_trans.append(y.next == x.next)
    s.sys_liveness.append(y == 0)
    s.env_liveness.append(x == 0)
    c, sol = _solve_checked(s)
    assert sol.realizable
    # every state is winning: from any (x, y) the next state copies x'
    assert len(_win_states(c, sol)) == 9
    s.env_liveness.clear()
    c, sol = _solve_checked(s)
    assert not sol.realizable
    # without the assumption the environment never plays x = 0 (then y never becomes 0):
    # the winning set is empty, since the goal must recur from every state
    assert _win_states(c, sol) == set()


def test_safety_only_avoid_the_input():
    # y' != x' with y in 0..1 and x in 0..2: the system always has a value left -> realizable,
    # every state wins. With y in 0..0 the environment plays x' = 0 -> unrealizable.
    s = Spec()
    x, y = s.env("x", 0, 2), s.sys("y", 0, 1)
    s.sys_trans.append(y.next != x.next)
    c, sol = _solve_checked(s)
    assert sol.realizable and len(_win_states(c, sol)) == 6
    s2 = Spec()
    x, y = s2.env("x", 0, 2), s2.sys("y", 0, 0)
    s2.sys_trans.append(y.next != x.next)
    c, sol = _solve_checked(s2)
    assert not sol.realizable and _win_states(c, sol) == set()


def test_env_safety_violation_is_a_system_win():
    # rho_e: x' = x + 1 with x in 0..2: at x = 2 the environment has no move, so states with
    # x = 2 win vacuously even though y' = 5 is impossible for y in 0..1.
    s = Spec()
    x, y = s.env("x", 0, 2), s.sys("y", 0, 1)
    s.env_trans.append(x.next == x + 1)
    s.sys_trans.append(y.next == 5)
    s.env_init.append(x == 2)
    c, sol = _solve_checked(s)
    assert sol.realizable
    assert _win_states(c, sol) == {(2, 0), (2, 1)}


def test_several_goals_and_a_counter():
    # y may advance (y' = y + 1 mod 3) only when the environment grants it (g' = 1), else it
    # stays. Goals GF y = 0, 1, 2 hold iff grants recur: realizable under GF g = 1, not
    # without (the environment never grants).
    s = Spec()
    g, y = s.env_bool("g"), s.sys("y", 0, 2)
    s.sys_trans.append((g.next == 0).implies(y.next == y))
    s.sys_trans.append(
        (g.next == 1).implies((y.next == y) | (y.next == (y + 1)) | ((y == 2) & (y.next == 0)))
    )
    for v in range(3):
        s.sys_liveness.append(y == v)
    s.sys_init.append(y == 0)
    s.env_liveness.append(g == 1)
    c, sol = _solve_checked(s)
    assert sol.realizable and sol.strategy.move.shape[0] == 3
    s.env_liveness.clear()
    c, sol = _solve_checked(s)
    assert not sol.realizable


def test_hand_arena():
    # 0 (env) -> {1, 2}; 1 (sys) -> {0}; 2 (sys) -> {} (deadlock); 3 (sys) -> {0, 2}.
    # The environment can go to the deadlock from 0, so only node 2 ... nothing is winning
    # except none: 0 loses (env picks 2), 1 loses (only to 0), 3 loses. Removing edge 0->2
    # makes {0, 1, 3} winning.
    a = GraphArena([0, 2, 3, 3, 5], [1, 2, 0, 0, 2], [False, True, True, True], [0])
    sol = solve(a)
    assert not sol.realizable and not sol.win.any()
    check_counterstrategy(a, np.zeros((0, 4), bool), np.zeros((0, 4), bool), sol.counter)
    b = GraphArena([0, 1, 2, 2, 4], [1, 0, 0, 2], [False, True, True, True], [0])
    sol = solve(b)
    assert sol.realizable and sol.win.tolist() == [True, True, False, True]
    assert sol.strategy.move[0, 3] == 0  # the only winning move of node 3


def test_validation_names_the_formula():
    s = Spec()
    s.env("x", 0, 1)
    y = s.sys("y", 0, 1)
    s.add("env_trans", y.next == 0, origin="my.slugs:7")
    with pytest.raises(ValueError, match="my.slugs:7.*y'"):
        compile_spec(s)
