"""Shared pytest fixtures and settings for the stereonav Python tests."""
import os

import numpy as np
import pytest

try:  # hypothesis: a deterministic profile so CI runs are reproducible
    from hypothesis import settings

    settings.register_profile("stereonav", derandomize=True, deadline=None, max_examples=200)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "stereonav"))
except ImportError:  # pragma: no cover
    pass


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
