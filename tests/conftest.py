import numpy as np
import pytest

import cartpush


@pytest.fixture(scope="session")
def arm() -> cartpush.DualArm:
    return cartpush.load_robot()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
