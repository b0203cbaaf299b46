"""Tiny CO3D-format roots written by ``generate`` from the synthetic world, shared by the
evaluation and figure tests: 12-frame orbits at 32 px, seed 0."""

from pathlib import Path


def tiny_root(root: Path, sequences_per_category: int = 1, split: str = "test", n_categories=2):
    """The first ``n_categories`` categories of ``split``, written into ``root``."""
    from sparsepose_lite.data.generate import generate
    from sparsepose_lite.world import TEST_CATEGORIES, TRAIN_CATEGORIES

    categories = TEST_CATEGORIES if split == "test" else TRAIN_CATEGORIES
    generate(
        root,
        split,
        sequences_per_category=sequences_per_category,
        frames=12,
        image_size=32,
        seed=0,
        categories=list(categories[:n_categories]),
        workers=1,
        progress=False,
    )
    return root
