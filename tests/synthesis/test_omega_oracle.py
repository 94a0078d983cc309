"""Random small specs: realizability and winning sets against omega (BDD-based GR(1))."""

import numpy as np
import pytest

from bttamp.synthesis import (
    Spec,
    Table,
    Var,
    check_counterstrategy,
    check_spec_strategy,
    check_strategy,
    compile_spec,
    solve,
)

omega = pytest.importorskip("omega")
from bttamp.synthesis._omega import omega_solve  # noqa: E402


def random_spec(rng):
    s = Spec()
    nx, ny = int(rng.integers(2, 4)), int(rng.integers(2, 4))
    s.env("x", 0, nx - 1)
    s.sys("y", 1, ny)  # a nonzero lower bound exercises the offsets
    x, y, xp, yp = Var("x"), Var("y"), Var("x", True), Var("y", True)
    s.env_trans.append(Table((x, y, xp), rng.random((nx, ny, nx)) < 0.8))
    s.sys_trans.append(Table((x, y, xp, yp), rng.random((nx, ny, nx, ny)) < 0.5))
    if rng.random() < 0.5:
        s.sys_trans.append((yp - y <= 1) & (y - yp <= 1))
    s.env_init.append(Table((x,), rng.random(nx) < 0.7))
    s.sys_init.append(Table((x, y), rng.random((nx, ny)) < 0.7))
    for _ in range(int(rng.integers(0, 3))):
        s.env_liveness.append(Table((x, y), rng.random((nx, ny)) < 0.5))
    for _ in range(int(rng.integers(0, 3))):
        s.sys_liveness.append(Table((x, y), rng.random((nx, ny)) < 0.4))
    return s


@pytest.mark.timeout(120)
def test_random_specs_match_omega():
    rng = np.random.default_rng(5)
    verdicts = []
    for _ in range(24):
        spec = random_spec(rng)
        c = compile_spec(spec)
        sol = solve(c.arena, c.env_goals, c.sys_goals)
        ours = {tuple(c.decode(s).values()) for s in np.flatnonzero(sol.win[: c.n_states])}
        ref = omega_solve(spec)
        assert sol.realizable == ref["realizable"]
        assert ours == ref["win"]
        if sol.realizable:
            check_strategy(c.arena, c.env_goals, c.sys_goals, sol.strategy)
            check_spec_strategy(c, sol.strategy)
        else:
            check_counterstrategy(c.arena, c.env_goals, c.sys_goals, sol.counter)
        verdicts.append(sol.realizable)
    # the sample must exercise both answers
    assert 4 <= sum(verdicts) <= 20, verdicts
