"""Every node type against its definition (docs/bt.md), on all three executors.

Each case scripts the leaves (script[tick][leaf id], R=RUNNING, S=SUCCESS, F=FAILURE)
and states the expected statuses by hand from the definition; ``run_all`` also checks
that the host interpreter, the JAX tick and the reference implementation agree.
Statuses in the tables: R, S, F, and "-" for "not ticked" (IDLE).
"""

import itertools

import jax.numpy as jnp
import numpy as np
import pytest
from bt_scripted import HOST_LEAVES, REGISTRY, A, C

from bttamp import bt

R, S, F, _ = 1, 2, 3, 0


def script(*rows):
    return np.array(rows, np.float32)


# Two leaves under one composite, one tick from a fresh state:
# (leaf 0, leaf 1) -> (root, leaf 0, leaf 1). Sequence "->": tick left to right until a
# child returns RUNNING or FAILURE, return it; SUCCESS if all succeed (thesis §2.1.2).
SEQ_TABLE = {
    (S, S): (S, S, S),
    (S, F): (F, S, F),
    (S, R): (R, S, R),
    (F, S): (F, F, _),
    (F, R): (F, F, _),
    (R, S): (R, R, _),
    (R, F): (R, R, _),
}
# Fallback "?": until a child returns RUNNING or SUCCESS; FAILURE if all fail.
FB_TABLE = {
    (F, F): (F, F, F),
    (F, S): (S, F, S),
    (F, R): (R, F, R),
    (S, F): (S, S, _),
    (R, F): (R, R, _),
    (R, S): (R, R, _),
}


@pytest.mark.parametrize("kind", ["Sequence", "SequenceWithMemory", "ReactiveSequence"])
def test_sequence_one_tick(run_all, kind):
    for (a, b), want in SEQ_TABLE.items():
        ((root, st, halted),) = run_all(bt.Node(kind, (A(0), A(1))), script([a, b]))
        assert root == want[0] and tuple(st) == want and halted == [], (kind, a, b)


@pytest.mark.parametrize("kind", ["Fallback", "ReactiveFallback"])
def test_fallback_one_tick(run_all, kind):
    for (a, b), want in FB_TABLE.items():
        ((root, st, halted),) = run_all(bt.Node(kind, (A(0), A(1))), script([a, b]))
        assert root == want[0] and tuple(st) == want and halted == [], (kind, a, b)


def test_memory_sequence_resumes_at_running_child(run_all):
    # tick 0: A0=S, A1=R -> RUNNING. tick 1: A0 would fail, but a memory Sequence
    # resumes at A1 (S) then A2 (S) -> SUCCESS, A0 not ticked.
    s = script([S, R, S], [F, S, S])
    trace = run_all(bt.Sequence(A(0), A(1), A(2)), s)
    assert trace == [(R, [R, S, R, _], []), (S, [S, _, S, S], [])]
    # The classical (reactive) sequence re-ticks A0, fails, and halts the RUNNING A1.
    trace = run_all(bt.ReactiveSequence(A(0), A(1), A(2)), s)
    assert trace == [(R, [R, S, R, _], []), (F, [F, F, _, _], [2])]


def test_sequence_restarts_after_failure_but_with_memory_does_not(run_all):
    # tick 0: A0=S, A1=F -> FAILURE. tick 1: all S.
    s = script([S, F, S], [S, S, S])
    # Sequence (BT.CPP): a failure resets the cursor: A0 is ticked again.
    assert run_all(bt.Sequence(A(0), A(1), A(2)), s)[1] == (S, [S, S, S, S], [])
    # SequenceWithMemory: resumes at the failed child A1; A0 is not ticked.
    assert run_all(bt.SequenceWithMemory(A(0), A(1), A(2)), s)[1] == (S, [S, _, S, S], [])


def test_memory_fallback_resumes_at_running_child(run_all):
    s = script([F, R, S], [S, F, S])
    assert run_all(bt.Fallback(A(0), A(1), A(2)), s) == [
        (R, [R, F, R, _], []),
        (S, [S, _, F, S], []),
    ]
    # ReactiveFallback re-ticks A0 (SUCCESS) and halts A1.
    assert run_all(bt.ReactiveFallback(A(0), A(1), A(2)), s) == [
        (R, [R, F, R, _], []),
        (S, [S, S, _, _], [2]),
    ]


def test_halted_sequence_forgets_its_cursor(run_all):
    # A ReactiveFallback whose condition C12 preempts a memory Sequence at tick 1.
    # tick 0: C12=F, Seq: A0=S, A1=R. tick 1: C12=S -> Seq (and A1) halted.
    # tick 2: C12=F again: the halted Sequence restarts at A0 (its cursor was cleared).
    s = np.full((3, 13), S, np.float32)
    s[:, 12] = [F, S, F]
    s[:, 1] = R
    trace = run_all(bt.ReactiveFallback(C(12), bt.Sequence(A(0), A(1))), s)
    assert trace[1] == (S, [S, S, _, _, _], [2, 4])
    assert trace[2] == (R, [R, F, R, S, R], [])


@pytest.mark.parametrize("k,f", [(1, 3), (2, 2), (3, 1), (2, 1), (1, 1), (3, 3)])
def test_parallel_thresholds(run_all, k, f):
    # Parallel "=>" ticks every child; SUCCESS when >= K succeed, else FAILURE when >= F
    # fail, else RUNNING (book: F = N-K+1; BT.CPP: F given). A completing Parallel
    # halts its RUNNING children in the same tick.
    for combo in itertools.product([R, S, F], repeat=3):
        ns, nf = combo.count(S), combo.count(F)
        want = S if ns >= k else F if nf >= f else R
        halted = [i + 1 for i, c in enumerate(combo) if c == R] if want != R else []
        trace = run_all(
            bt.Parallel(A(0), A(1), A(2), success_count=k, failure_count=f), script(list(combo))
        )
        assert trace == [(want, [want, *combo], halted)], (k, f, combo)


def test_parallel_defaults_book_in_python_btcpp_in_xml():
    py = bt.build(
        bt.Parallel(
            bt.Leaf("AlwaysSuccess"),
            bt.Leaf("AlwaysSuccess"),
            bt.Leaf("AlwaysSuccess"),
            success_count=1,
        )
    )
    assert dict(py.nodes[0].params) == {"K": 1, "F": 3}  # N - K + 1
    xml = '<root BTCPP_format="4"><BehaviorTree ID="T"><Parallel><AlwaysSuccess/><AlwaysFailure/></Parallel></BehaviorTree></root>'
    assert dict(bt.build(bt.parse_xml(xml)).nodes[0].params) == {"K": 2, "F": 1}  # BT.CPP: all, 1


# Decorators over one child, one tick from fresh: child status -> decorator status.
DECORATOR_TABLE = {
    "Inverter": {S: F, F: S, R: R},
    "ForceSuccess": {S: S, F: S, R: R},
    "ForceFailure": {S: F, F: F, R: R},
    "KeepRunningUntilFailure": {S: R, F: F, R: R},
}


@pytest.mark.parametrize("kind", list(DECORATOR_TABLE))
def test_simple_decorators(run_all, kind):
    for c, want in DECORATOR_TABLE[kind].items():
        assert run_all(bt.Node(kind, (A(0),)), script([c])) == [(want, [want, c], [])], (kind, c)


def test_repeat(run_all):
    # Repeat(2): SUCCESS after 2 child successes, RUNNING in between (one child tick per
    # tick); a failure fails it and resets the count. Script: S, F, S, R, S, S.
    trace = run_all(bt.Repeat(A(0), 2), script([S], [F], [S], [R], [S], [S]))
    assert [t[0] for t in trace] == [R, F, R, R, S, R]
    assert [t[0] for t in run_all(bt.Repeat(A(0), -1), script([S], [S], [S], [F]))] == [R, R, R, F]


def test_retry(run_all):
    # RetryUntilSuccessful(2) (the thesis's Repeat(M)): FAILURE after 2 child failures.
    trace = run_all(bt.RetryUntilSuccessful(A(0), 2), script([F], [F], [F], [S], [F], [R], [F]))
    assert [t[0] for t in trace] == [R, F, R, S, R, R, F]


def test_timeout_halts_child_on_simulated_time(run_all):
    # Ticks at t = 0, 1, 2, 3 s; Timeout 1.5 s over a RUNNING child. At t=2 the child
    # has run 2 s >= 1.5 s: FAILURE, the child is not ticked and is halted. At t=3 the
    # timer restarts.
    trace = run_all(bt.Timeout(A(0), 1.5), script([R], [R], [R], [R]))
    assert trace == [(R, [R, R], []), (R, [R, R], []), (F, [F, _], [1]), (R, [R, R], [])]


def test_run_once(run_all):
    # Ticks the child until it completes, then returns that status without ticking it.
    trace = run_all(bt.RunOnce(A(0)), script([R], [S], [F], [F]))
    assert trace == [(R, [R, R], []), (S, [S, S], []), (S, [S, _], []), (S, [S, _], [])]


def test_precondition(run_all):
    # flag: T, T, F, T. Child RUNNING throughout. When the test fails the child is
    # halted and the "else" status (RUNNING here) returned.
    trace = run_all(
        bt.Precondition(A(0), "flag", "RUNNING"),
        script([R], [R], [R], [R]),
        flags=[True, True, False, True],
    )
    assert trace == [(R, [R, R], []), (R, [R, R], []), (R, [R, _], [1]), (R, [R, R], [])]
    ((root, st, _h),) = run_all(bt.Precondition(A(0), "!flag"), script([S]), flags=[True])
    assert (root, st) == (F, [F, _])


def test_sleep_counts_simulated_time(run_all):
    trace = run_all(bt.Sequence(bt.Leaf("Sleep", msec=1500), A(0)), script([S], [S], [S]))
    assert [t[0] for t in trace] == [R, R, S]
    assert run_all(bt.Leaf("Sleep", msec=0), script([S]))[0][0] == S


def test_condition_never_runs(engine):
    tree = bt.build(bt.Sequence(C(12)), REGISTRY)
    bad = np.full((10, 16), R, np.float32)
    host = bt.HostTree(tree, HOST_LEAVES, {"script": bad, "step": 0})
    with pytest.raises(bt.TickError, match="condition returned RUNNING"):
        host.tick(0.0)
    with pytest.raises(ValueError, match="condition returned RUNNING"):
        bt.reference_tick(tree, bt.RefMemory(), lambda n, f, e: R, 0.0)
    compiled, tick_scan = engine
    bb = compiled.init_blackboard({"script": bad, "step": 0, "flag": False})
    roots, _, _, errors = tick_scan(
        compiled.init(bb, table=compiled.lower(tree)), bb, jnp.zeros(10, bool), jnp.arange(10) * 1.0
    )
    assert int(roots[0]) == F and int(errors[0]) & 1  # taken as FAILURE, flagged in BTState.errors
