"""Fixtures of the viz tests: a synthetic run (built in :mod:`viz_synthetic`)."""

from __future__ import annotations

import pytest
from viz_synthetic import SyntheticRun, make_run


@pytest.fixture(scope="session")
def synthetic_run() -> SyntheticRun:
    """A plausible 40 s run, N = 4001."""
    return make_run()
