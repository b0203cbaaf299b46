"""Categories: count, split, structure, normalization, per-instance variation."""

import numpy as np
import pytest

from sparsepose_lite.world import CATEGORIES, TEST_CATEGORIES, TRAIN_CATEGORIES, sample_scene
from sparsepose_lite.world.categories import MAX_PARTS, build_object
from sparsepose_lite.world.textures import TEST_PATTERNS, TEST_PHOTOS, TRAIN_PATTERNS, TRAIN_PHOTOS


def test_split():
    assert len(CATEGORIES) >= 20 and len(set(CATEGORIES)) == len(CATEGORIES)
    assert set(TRAIN_CATEGORIES).isdisjoint(TEST_CATEGORIES)
    assert set(TRAIN_CATEGORIES) | set(TEST_CATEGORIES) == set(CATEGORIES)
    assert 1.6 <= len(TRAIN_CATEGORIES) / len(TEST_CATEGORIES) <= 2.4  # about 2:1
    assert set(TRAIN_PHOTOS).isdisjoint(TEST_PHOTOS)
    assert set(TRAIN_PATTERNS).isdisjoint(TEST_PATTERNS)
    assert sample_scene(TRAIN_CATEGORIES[0], 0).split == "train"
    assert sample_scene(TEST_CATEGORIES[0], 0).split == "test"


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_builds_normalized_varied_objects(category):
    sizes = []
    for seed in range(4):
        scene = sample_scene(category, seed)
        assert 2 <= len(scene.prims) <= MAX_PARTS
        lo, hi = scene.prims.lo.numpy(), scene.prims.hi.numpy()
        assert (hi - lo).max() == pytest.approx(1.0, abs=1e-3)  # size ~1
        assert np.abs((lo + hi) / 2).max() < 1e-3  # centred at the origin
        assert scene.surroundings.ground_z == pytest.approx(lo[2] + 1e-4, abs=1e-3)  # standing
        sizes.append(hi - lo)
    # random per-instance proportions
    assert np.ptp(np.array(sizes), axis=0).max() > 0.02


def test_unknown_category():
    with pytest.raises(ValueError, match="unknown category"):
        sample_scene("dragon", 0)
    with pytest.raises(ValueError, match="unknown category"):
        build_object("dragon", np.random.default_rng(0))
