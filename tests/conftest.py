from __future__ import annotations

import numpy as np
import pytest

from ftc_pin import load_robot


@pytest.fixture(scope="session")
def two_link():
    return load_robot("two_link", gravity=9.8)


@pytest.fixture(scope="session")
def panda():
    return load_robot("panda")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def compiled():
    """Skip unless the law's compiled path exists: numba installed, and not switched off by
    NUMBA_DISABLE_JIT=1 (then every kernel runs as Python: there is nothing to compare)."""
    numba = pytest.importorskip("numba")
    if numba.config.DISABLE_JIT:
        pytest.skip("NUMBA_DISABLE_JIT=1: the kernels run as plain Python")
