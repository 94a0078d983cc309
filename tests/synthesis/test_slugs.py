"""Structured slugs: parse -> write -> parse round trips and line-numbered errors."""

import jax
import numpy as np
import pytest

from bttamp.synthesis import (
    KeyframeGameConfig,
    SlugsSyntaxError,
    compile_spec,
    keyframe_spec,
    parse_slugs,
    random_feasibility,
    solve,
    write_slugs,
)
from bttamp.synthesis._check import eval_scalar

TEXT = """# a traffic-light style example
[INPUT]
car
x:0...3

[OUTPUT]
green
y:1...4

[ENV_INIT]
!car
[SYS_INIT]
!green & y = 1
[ENV_TRANS]
x' <= x + 1
[SYS_TRANS]
car' -> green'
green & !car -> !green'
y' = x' + 1 | y' = y
!(y' - 1 = x) | green' ^ car'
[ENV_LIVENESS]
!car
[SYS_LIVENESS]
green <-> (y = 2)
!green
"""


def _answer(spec):
    c = compile_spec(spec)
    sol = solve(c.arena, c.env_goals, c.sys_goals)
    return sol.realizable, sol.win[: c.n_states].copy()


def test_round_trip_text_and_semantics():
    a = parse_slugs(TEXT, "light.slugs")
    out = write_slugs(a)
    b = parse_slugs(out, "written.slugs")
    assert write_slugs(b) == out
    assert [v.name for v in b.env_vars] == ["car", "x"] and b.sys_vars[1].lo == 1
    ra, wa = _answer(a)
    rb, wb = _answer(b)
    assert ra == rb and (wa == wb).all()


def test_keyframe_spec_round_trip():
    # Tables are expanded into one line per current assignment; every section must keep its
    # truth value (scalar semantics) on random assignments of current and next values.
    cfg = KeyframeGameConfig.variant("a", n_pos=1, n_vel=2, liveness=True)
    spec = keyframe_spec(cfg, random_feasibility(jax.random.key(3), cfg))
    again = parse_slugs(write_slugs(spec), "kf.slugs")
    lows = {v.name: v.lo for v in spec.env_vars + spec.sys_vars}
    rng = np.random.default_rng(0)
    vs = spec.env_vars + spec.sys_vars
    for _ in range(60):
        val = {(v.name, p): int(rng.integers(v.lo, v.hi + 1)) for v in vs for p in (False, True)}
        for sec in ("env_init", "sys_init", "env_trans", "sys_trans"):
            want = all(eval_scalar(f, val, lows) for f in getattr(spec, sec))
            got = all(eval_scalar(f, val, lows) for f in getattr(again, sec))
            assert want == got, sec
        for sec in ("env_liveness", "sys_liveness"):
            for f, g in zip(getattr(spec, sec), getattr(again, sec), strict=True):
                assert bool(eval_scalar(f, val, lows)) == bool(eval_scalar(g, val, lows))


@pytest.mark.parametrize(
    "text, where, what",
    [
        ("[INPUT]\nx\n[SYS_TRANS]\nx' & (x\n", "f.slugs:4", "expected \\)"),
        ("[INPUT]\nx\n[OUTPUT]\ny\n[SYS_TRANS]\n\ny' & z\n", "f.slugs:7", "undeclared"),
        ("[INPUT]\nx:0..3\n", "f.slugs:2", "name:lo...hi"),
        ("[FOO]\n", "f.slugs:1", "unknown section"),
        ("x\n", "f.slugs:1", "before the first"),
        ("[INPUT]\nx\n[SYS_INIT]\nx'\n", "f.slugs:4", "may not read"),
        ("[INPUT]\nx\n[ENV_TRANS]\nx' $ x\n", "f.slugs:4", "unexpected character"),
        ("[INPUT]\nx\nx\n", "f.slugs:3", "declared twice"),
    ],
)
def test_errors_name_the_line(text, where, what):
    with pytest.raises(SlugsSyntaxError, match=f"{where}.*{what}"):
        parse_slugs(text, "f.slugs")
