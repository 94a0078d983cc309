"""Shared fixtures of the tree tests: one JAX engine (one compile) for every scripted tree."""

import numpy as np
import pytest
from bt_scripted import (
    JAX_LEAVES,
    REGISTRY,
    T_MAX,
    A,
    C,
    make_scan,
    run_host,
    run_jax,
    run_reference,
)

from bttamp import bt

N_ROWS, N_EVENTS, DEPTH = 40, 80, 8


@pytest.fixture(scope="session")
def engine():
    """(compiled, jitted tick scan) for any scripted tree of <= 40 nodes and depth <= 8."""
    proto = bt.build(
        bt.Sequence(
            A(0),
            C(12),
            bt.Leaf("Sleep", msec=1),
            bt.Precondition(A(1), "flag"),
            bt.Precondition(A(2), "!flag"),
        ),
        REGISTRY,
    )
    compiled = bt.compile(proto, JAX_LEAVES, num_nodes=N_ROWS, num_events=N_EVENTS, max_depth=DEPTH)
    return compiled, make_scan(compiled)


@pytest.fixture(scope="session")
def run_all(engine):
    """``run_all(desc, script, flags=None, ticks=None)`` -> the (root, statuses, halted)
    trace, after checking that host, JAX and reference give the same one."""
    compiled, tick_scan = engine

    def run(desc, script, flags=None, ticks=None):
        tree = bt.build(desc, REGISTRY)
        ticks = ticks or len(script)
        full = np.full((T_MAX, 16), 2, np.float32)
        full[: len(script), : np.shape(script)[1]] = script
        flags = list(flags or [False] * T_MAX) + [False] * (T_MAX - len(flags or []))
        ref = run_reference(tree, full, flags, ticks)
        host, _ = run_host(tree, full, flags, ticks)
        jx = run_jax(compiled, tick_scan, compiled.lower(tree), full, flags, ticks, len(tree))
        msg = bt.render_ascii(tree)
        assert host == ref, f"host differs from reference\n{msg}\n{host}\n{ref}"
        assert jx == ref, f"JAX differs from reference\n{msg}\n{jx}\n{ref}"
        return ref

    return run
