"""The exported TO-feasibility table follows the independent MuJoCo re-check, and per-candidate
CPU time comes from the chunk records (also for a resumed run)."""

import textwrap

import numpy as np
from test_library import FAKE, _candidates

from bttamp.experiments.gait_library import CHECKS, _nanmean
from bttamp.trajopt import (
    RECHECKS,
    Candidate,
    GaitLibrary,
    OWSConfig,
    feasibility_table,
    recheck_library,
    solve_library,
)
from bttamp.trajopt._cassie_functions import N_CONTACT

CELLS = 5


def _library_of(sols, index):
    """A GaitLibrary holding the raw NLP vectors ``sols`` (all solver-feasible)."""
    n = len(sols)
    x = np.stack(sols)
    nan = np.full((n, 2, 1, 1), np.nan)
    return GaitLibrary(
        index=np.array(index, int), family=np.array(["crossed"] * n), params=np.zeros((n, 10)),
        stance=np.zeros(n, int), feasible=np.ones(n, bool), reason=np.array([""] * n),
        status=np.array(["ok"] * n), solve_time=np.zeros(n), iterations=np.zeros(n, int),
        warm=np.zeros(n, bool), cost=np.zeros(n), durations=np.zeros((n, 2)), q=nan, v=nan,
        u=nan, lam=np.full((n, 2, N_CONTACT, 1), np.nan), x=x, n_intervals=3,
        table="hermite_simpson", cpu_time=np.zeros(n),
    )  # fmt: skip


def test_table_exports_only_candidates_that_pass_the_recheck(ows_problem, nominal_solved, nominal):
    """Two solver-feasible entries: the true solution, and the same vector with one stage
    point's configuration moved (dynamics and stance foot no longer hold). The re-check fails
    the second, so only the first is in the exported table; the solver's table has both."""
    sol, _ = nominal_solved
    assert sol.feasible, sol.reason
    nlp = ows_problem.solver("left")[1]
    blocks = nlp.unpack(sol.x)
    blocks["q0"] = blocks["q0"].copy()
    blocks["q0"][6:, 3] += 0.05  # rad, every leg joint at the middle stage point of domain 1
    bad = nlp.pack(blocks)
    index = [(1, 1, 0, 1, 1, 1, 0), (2, 2, 0, 2, 2, 1, 0)]
    lib = _library_of([sol.x, bad], index)
    cands = [Candidate("crossed", tuple(i), nominal, "") for i in index]
    passed, checks = recheck_library(lib, cands, ows_problem, dense=8)
    assert passed.tolist() == [True, False]
    assert checks["dynamics"][1] > 1.0 and checks["dynamics"][0] <= 1e-3  # N m
    assert set(RECHECKS) == set(CHECKS)  # the experiment gates the same keys
    solver = feasibility_table(lib, CELLS, mirror=True)
    table = feasibility_table(lib, CELLS, mirror=True, passed=passed)
    assert solver["feasible"][index[0]] and solver["feasible"][index[1]]
    assert table["feasible"][index[0]] and not table["feasible"][index[1]]
    assert table["feasible"].sum() == solver["feasible"].sum() - 2  # mirror entry gone too
    np.testing.assert_array_equal(table["candidates"], solver["candidates"])


BURN = textwrap.dedent(
    """
    class BurnProblem(FakeProblem):
        def solve(self, tr, **kw):
            t0 = time.process_time()
            while time.process_time() - t0 < 0.02 * (1 + (self.calls % 3)):
                pass  # CPU, not sleep: the chunk record is CPU time
            return super().solve(tr, **kw)
    """
)


def test_resumed_run_cpu_time_is_the_chunk_records(tmp_path):
    """Solve, drop one chunk file, resume: loaded chunks keep their recorded CPU times, the
    re-solved chunk gets new ones, and the per-candidate CPU time is the mean over chunks."""
    ns = {}
    exec(FAKE + BURN, ns)
    prob = ns["BurnProblem"](OWSConfig(n_intervals=3))
    cands = _candidates()
    kw = dict(workers=1, chunk_size=3, problem=prob, progress=False, warm_start=False)
    first = solve_library(cands, prob.config, tmp_path, **kw)
    assert np.all(first.cpu_time >= 0.02)  # s, at least the burn of each candidate
    (tmp_path / "chunk_00001.npz").unlink()
    records = [np.load(tmp_path / f"chunk_{k:05d}.npz")["cpu_time"] for k in (0, 2)]
    prob.calls = 0
    res = solve_library(cands, prob.config, tmp_path, **kw)
    assert prob.calls == 3  # only chunk 1 was solved again
    np.testing.assert_array_equal(res.cpu_time[:3], records[0])
    np.testing.assert_array_equal(res.cpu_time[6:], records[1])
    chunk1 = np.load(tmp_path / "chunk_00001.npz")["cpu_time"]
    np.testing.assert_array_equal(res.cpu_time[3:6], chunk1)
    every = np.concatenate([records[0], chunk1, records[1]])
    assert _nanmean(res.cpu_time) == np.mean(every)
    # a chunk written before cpu_time was recorded (version 2) loads as NaN, left out of the mean
    z = dict(np.load(tmp_path / "chunk_00002.npz"))
    del z["cpu_time"]
    np.savez(tmp_path / "chunk_00002.npz", **z)
    old = solve_library(cands, prob.config, tmp_path, **kw)
    assert np.isnan(old.cpu_time[6:]).all()
    assert _nanmean(old.cpu_time) == np.mean(every[:6])
