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
