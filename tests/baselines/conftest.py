import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))

import scenes  # noqa: E402

from sparsepose_lite.baselines import registry  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture
def scratch_registry():
    """Names registered inside a test are removed afterwards."""
    before = dict(registry._REGISTRY)
    yield
    registry._REGISTRY.clear()
    registry._REGISTRY.update(before)


@pytest.fixture(scope="session")
def corner5():
    """Five 512 px views of the textured corner over 30 degrees of azimuth (shuffled)."""
    return scenes.corner_problem(n_views=5, spread_deg=30.0, image_size=512, seed=0)
