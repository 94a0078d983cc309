"""Sweep runner: grids, chunking with padding, and resume after a hard kill."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from bttamp.sweep import SweepError, grid, run_sweep


def square_plus(points):
    return {"y": points["a"] ** 2 + points["b"], "n": np.full(len(points["a"]), len(points["a"]))}


def test_grid_is_the_cartesian_product():
    g = grid({"a": [1, 2, 3], "b": [10, 20]})
    assert list(zip(g["a"], g["b"], strict=True)) == [
        (1, 10), (1, 20), (2, 10), (2, 20), (3, 10), (3, 20)
    ]  # fmt: skip
    with pytest.raises(ValueError, match="'b' is empty"):
        grid({"a": [1], "b": []})


def test_chunks_are_padded_and_trimmed(tmp_path):
    points = grid({"a": np.arange(7.0), "b": [0.5]})
    calls = []

    def fn(p):
        calls.append(len(p["a"]))
        return square_plus(p)

    table = run_sweep(fn, points, chunk_size=3, folder=tmp_path, progress=False)
    assert calls == [3, 3, 3]  # one shape: one compilation under jit
    np.testing.assert_array_equal(table["y"], np.arange(7.0) ** 2 + 0.5)
    assert len(table["a"]) == 7


def test_changed_sweep_does_not_resume(tmp_path):
    run_sweep(square_plus, grid({"a": [1.0, 2.0], "b": [0.0]}), 1, tmp_path, progress=False)
    with pytest.raises(SweepError, match="different sweep"):
        run_sweep(square_plus, grid({"a": [1.0, 3.0], "b": [0.0]}), 1, tmp_path, progress=False)


SCRIPT = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from bttamp.sweep import grid, run_sweep

    def slow(points):
        time.sleep(0.3)
        return {"y": points["a"] ** 2 + points["b"]}

    run_sweep(slow, grid({"a": np.arange(20.0), "b": [1.0, 2.0]}), 4, sys.argv[1], progress=False)
    """
)


def test_resume_after_kill_is_identical_with_no_repeated_work(tmp_path):
    folder = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(folder)])
    deadline = time.time() + 60
    while len(list(folder.glob("chunk_*.npz"))) < 3 and time.time() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(p.name for p in folder.glob("chunk_*.npz"))
    assert 3 <= len(done) < 10, done

    points = grid({"a": np.arange(20.0), "b": [1.0, 2.0]})
    computed = []

    def counted(p):
        computed.append(p["a"].copy())
        return {"y": p["a"] ** 2 + p["b"]}

    resumed = run_sweep(counted, points, 4, folder, progress=False)
    assert len(computed) == 10 - len(done)  # only the missing chunks ran
    fresh = run_sweep(counted, points, 4, tmp_path / "fresh", progress=False)
    for key in fresh:
        np.testing.assert_array_equal(resumed[key], fresh[key])
    assert len(resumed["y"]) == 40  # no lost rows, no duplicated rows
    assert json.loads((folder / "manifest.json").read_text())["points"] == 40


@pytest.mark.parametrize("k,n", [(0, 7), (3, 10), (54, 60), (60, 60), (1, 1)])
def test_wilson_interval_solves_the_score_equation(k, n):
    """Wilson's interval is {p : |k/n - p| <= z sqrt(p (1 - p) / n)}: its ends are the roots."""
    from scipy.stats import binomtest, norm

    from bttamp.sweep import wilson_interval

    lo, hi = wilson_interval(k, n)
    z, phat = norm.ppf(0.975), k / n
    score = lambda p: (phat - p) ** 2 - z * z * p * (1 - p) / n
    for end in (lo, hi):
        assert abs(score(end)) < 1e-12 or end in (0.0, 1.0)
        assert 0.0 <= lo <= phat <= hi <= 1.0
    inside = np.linspace(lo, hi, 101)[1:-1]
    assert np.all(score(inside) < 0)  # the interval is exactly the score region
    ref = binomtest(k, n).proportion_ci(method="wilson")  # a second implementation
    np.testing.assert_allclose([lo, hi], [ref.low, ref.high], atol=1e-12)


def test_wilson_interval_rejects_impossible_counts():
    from bttamp.sweep import wilson_interval

    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes <= trials"):
        wilson_interval(5, 4)
