"""One OWS problem and one cold-start solve shared by the trajopt test modules (the NLP build
and the cold solve are the expensive parts of this suite)."""

import pytest

from bttamp.trajopt import Keyframe, OWSConfig, OWSProblem, Transition, verify_solution

NOMINAL = Transition(
    start=Keyframe(com_pos=(0.0, -0.05), com_vel=(0.5, 0.0)),
    end=Keyframe(com_pos=(0.0, 0.05), com_vel=(0.5, 0.0)),
    step=(0.3, -0.27),
    stance="left",
)
N_INTERVALS = 3  # coarse mesh: the checks are about the formulation, not resolution
DENSE = 40  # re-check points per interval; not a multiple of the 8 constrained per interval


@pytest.fixture(scope="session")
def nominal():
    return NOMINAL


@pytest.fixture(scope="session")
def ows_problem():
    # the gait library's termination (a feasible point, not a converged cost): fewer iterations;
    # the Hessian from per-stage blocks (same matrix, 3x cheaper to build, not compiled)
    config = OWSConfig(n_intervals=N_INTERVALS, termination="feasible", max_iter=300,
                       stage_hessian="blocks")  # fmt: skip
    return OWSProblem(config)


@pytest.fixture(scope="session")
def nominal_solved(ows_problem):
    sol = ows_problem.solve(NOMINAL)
    return sol, verify_solution(ows_problem, NOMINAL, sol, dense=DENSE)
