"""Shared compiled filter: every unbatched test run uses STEPS samples so it compiles once."""

import jax
import pytest

from bttamp.estimation import riekf_run

STEPS = 1200  # samples per unbatched run in the tests


@pytest.fixture(scope="session")
def run_jit():
    return jax.jit(riekf_run)
