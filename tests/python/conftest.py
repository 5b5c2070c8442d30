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


@pytest.fixture(scope="module")
def host_cmd():
    """The host stereonav-fsw command line (the HIL tests, issue 9); skipped when it is not built."""
    from stereonav.hil.targets import TargetUnavailable, find_fsw, fsw_command

    try:
        return fsw_command("host", find_fsw("host"))
    except TargetUnavailable as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def aarch64_cmd():
    """The aarch64 stereonav-fsw under qemu-aarch64 (the HIL tests); skipped when it is not built."""
    from stereonav.hil.targets import TargetUnavailable, find_fsw, fsw_command

    try:
        return fsw_command("aarch64", find_fsw("aarch64"))
    except TargetUnavailable as exc:
        pytest.skip(f"aarch64 build absent ({exc}); `make test` builds it before the Python tests")
