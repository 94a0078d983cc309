"""Template tests run in float64 with rank promotion raising (both scoped to each test)."""

import jax
import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _x64():
    with jax.enable_x64(True), jax.numpy_rank_promotion("raise"):
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(20170601)
