"""Shared, session-scoped data: small collapses solved once for the whole suite."""

import numpy as np
import pytest

from skgranular import simulate_collapse


@pytest.fixture(scope="session")
def small_collapses():
    """Two collapses on a coarse grid (dx = 0.01, outputs every 0.01)."""
    return [simulate_collapse(column_width=w, dx=0.01, output_interval=0.01) for w in (0.3, 0.8)]


@pytest.fixture
def rng():
    """A fresh generator per test, so no test depends on which ran before it."""
    return np.random.default_rng(12345)


try:  # property tests run with a fixed seed and a bounded number of examples
    from hypothesis import HealthCheck, settings

    settings.register_profile(
        "ci",
        derandomize=True,
        max_examples=25,
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    settings.load_profile("ci")
except ImportError:  # pragma: no cover - hypothesis is in the test extra
    pass
