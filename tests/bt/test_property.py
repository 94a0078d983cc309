# ruff: noqa: E402
"""Property test: host interpreter, JAX tick and reference agree on random trees.

For random trees (every control and decorator type, memory nodes included) and random
leaf-status scripts, the executors must give identical per-tick statuses of every node
and identical halt sets; the host's on_halted calls must be exactly the halted actions.
The node-table JAX engine reuses one compiled tick: every random tree is lowered to the
same padded table size. The static (bit-parallel) engine compiles one tick per tree, so
it gets fewer examples, each run on a small batch of robots with their own scripts.
"""

import pytest

hypothesis = pytest.importorskip("hypothesis", reason="hypothesis is not installed")
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from bt_scripted import (
    L_MAX,
    REGISTRY,
    T_MAX,
    A,
    C,
    run_host,
    run_jax,
    run_reference,
)  # noqa: E402
from hypothesis import given, note, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from bttamp import bt  # noqa: E402
from bttamp.bt import render_ascii  # noqa: E402

DEPTH = 7
COND_IDS = range(12, L_MAX)  # conditions read these script columns (SUCCESS/FAILURE only)


@st.composite
def descriptions(draw, max_nodes: int = 22):
    count = [0]

    def leaf():
        kind = draw(st.sampled_from(["A"] * 6 + ["C"] * 2 + ["Sleep"]))
        if kind == "A":
            return A(draw(st.integers(0, 11)))
        if kind == "C":
            return C(draw(st.sampled_from(COND_IDS)))
        return bt.Leaf("Sleep", msec=draw(st.sampled_from([0, 1000, 2500])))

    def node(depth):
        count[0] += 1
        if depth >= DEPTH - 1 or count[0] >= max_nodes:
            return leaf()
        what = draw(st.sampled_from(["leaf"] * 3 + ["control"] * 2 + ["decorator"] * 2))
        if what == "leaf":
            return leaf()
        if what == "control":
            kind = draw(
                st.sampled_from(
                    [
                        "Sequence",
                        "SequenceWithMemory",
                        "ReactiveSequence",
                        "Fallback",
                        "ReactiveFallback",
                        "Parallel",
                    ]
                )
            )
            kids = [node(depth + 1) for _ in range(draw(st.integers(1, 4)))]
            if kind == "Parallel":
                n = len(kids)
                fail = draw(st.one_of(st.none(), st.integers(1, n)))
                return bt.Parallel(*kids, success_count=draw(st.integers(1, n)), failure_count=fail)
            return bt.Node(kind, tuple(kids))
        kind = draw(
            st.sampled_from(
                [
                    "Inverter",
                    "ForceSuccess",
                    "ForceFailure",
                    "KeepRunningUntilFailure",
                    "Repeat",
                    "RetryUntilSuccessful",
                    "Timeout",
                    "RunOnce",
                    "Precondition",
                ]
            )
        )
        child = node(depth + 1)
        if kind == "Repeat":
            return bt.Repeat(child, draw(st.sampled_from([-1, 1, 2, 3])))
        if kind == "RetryUntilSuccessful":
            return bt.RetryUntilSuccessful(child, draw(st.sampled_from([-1, 1, 2, 3])))
        if kind == "Timeout":
            return bt.Timeout(child, draw(st.sampled_from([0.5, 1.5, 2.5])))
        if kind == "RunOnce":
            return bt.RunOnce(child)
        if kind == "Precondition":
            return bt.Precondition(
                child,
                draw(st.sampled_from(["flag", "!flag"])),
                draw(st.sampled_from(["FAILURE", "SUCCESS", "RUNNING"])),
            )
        return bt.Node(kind, (child,))

    return node(0)


@st.composite
def scripts(draw):
    flat = draw(st.lists(st.integers(1, 3), min_size=T_MAX * L_MAX, max_size=T_MAX * L_MAX))
    script = np.array(flat, np.float32).reshape(T_MAX, L_MAX)
    script[:, COND_IDS.start :] = np.where(
        script[:, COND_IDS.start :] == 1, 2, script[:, COND_IDS.start :]
    )
    flags = draw(st.lists(st.booleans(), min_size=T_MAX, max_size=T_MAX))
    return script, flags


@settings(max_examples=100, deadline=None, derandomize=True)
@given(desc=descriptions(), script=scripts())
def test_host_jax_reference_agree(engine, desc, script):
    compiled, tick_scan = engine
    script, flags = script
    tree = bt.build(desc, REGISTRY)
    note(render_ascii(tree))
    ref = run_reference(tree, script, flags, T_MAX)
    host, log = run_host(tree, script, flags, T_MAX)
    jx = run_jax(compiled, tick_scan, compiled.lower(tree), script, flags, T_MAX, len(tree))
    for t in range(T_MAX):
        note(f"tick {t}: ref {ref[t]}\n        host {host[t]}\n        jax {jx[t]}")
    assert host == ref
    assert jx == ref
    halted_actions = [i for (_, _, h) in ref for i in h if tree.nodes[i].type == "A"]
    assert sorted(i for what, i in log if what == "halt") == sorted(halted_actions)


ROBOTS = 3


@settings(max_examples=10, deadline=None, derandomize=True)
@given(
    desc=descriptions(),
    scripts=st.lists(scripts(), min_size=ROBOTS, max_size=ROBOTS),
    straddle=st.sampled_from([None, "ripple", "lookahead"]),
)
def test_static_engine_agrees_with_reference(desc, scripts, straddle):
    """The bit-parallel static tick (``tick_batch``, robots on the last axis) against the
    reference, robot by robot: statuses, halt sets, and the error flags stay clear. With
    ``straddle`` the tree's middle bit sits on the 32-bit word boundary (no word alignment),
    so runs cross it: the carries (rippled, or through the carry-lookahead), word-wide
    broadcasts and cross-word decorator shifts that trees of > 32 nodes use."""
    from bt_scripted import JAX_LEAVES

    from bttamp.bt import _bits

    tree = bt.build(desc, REGISTRY)
    note(render_ascii(tree))
    old = dict(_bits._LAYOUT)
    if straddle:
        ripple = 3 if straddle == "ripple" else 0
        _bits._LAYOUT.update(offset=max(0, 32 - len(tree) // 2), align=False, ripple=ripple)
    try:
        c = bt.compile(tree, JAX_LEAVES, static=True)
    finally:
        _bits._LAYOUT.update(old)
    if straddle:
        L = c._bits.levels
        note(f"crossing: carries {[x['cross'] for x in L]}, wide {[len(x['wide']) for x in L]}")
    bb = c.init_blackboard({"script": scripts[0][0], "step": 0, "flag": False})
    state = c.init_batch(bb, ROBOTS)
    script = jnp.asarray(np.stack([s for s, _ in scripts]))
    flags = jnp.asarray(np.array([f for _, f in scripts]).T)  # (T, robots)

    @jax.jit
    def run(state):
        def body(state, x):
            step, flag, time = x
            bb = {"script": script, "step": jnp.full((ROBOTS,), step), "flag": flag}
            _, state, _ = c.tick_batch(state, bb, time)
            return state, (state.status, state.halted, state.errors)

        xs = (jnp.arange(T_MAX), flags, jnp.arange(T_MAX) * 1.0)
        return jax.lax.scan(body, state, xs)[1]

    statuses, halted, errors = (np.asarray(x) for x in run(state))
    for r, (sc, fl) in enumerate(scripts):
        ref = run_reference(tree, sc, fl, T_MAX)
        got = [
            (
                int(statuses[t, 0, r]),
                statuses[t, :, r].tolist(),
                np.nonzero(halted[t, :, r])[0].tolist(),
            )
            for t in range(T_MAX)
        ]
        for t in range(T_MAX):
            note(f"robot {r} tick {t}: ref {ref[t]}\n        bits {got[t]}")
        assert got == ref
    assert not errors.any()
