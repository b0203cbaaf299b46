"""The world's fixed held-out set: the sequences that training's evaluation scores.

:func:`heldout_dataset` renders, on the fly, ``sequences`` sequences per category of a split
with a fixed seed, so that every score of a model on it (training's ``metrics.csv``,
:func:`sparsepose_lite.evaluation.heldout_metrics`, the notebooks) sees the same views.
"""

from __future__ import annotations

from ..world import TEST_CATEGORIES, TRAIN_CATEGORIES
from .dataset import OnTheFlyDataset


def heldout_dataset(
    C: int,
    sequences: int,
    image_size: int = 64,
    n_frames: int = 100,
    split: str = "test",
    frame_window: int | None = None,
    seed: int | None = None,
    full_frames: bool = False,
):
    """``sequences`` sequences per category of ``split``, C views each, rendered on the fly
    with a fixed seed (``10_000 + C`` unless given).

    Views span the whole orbit (RelPose's uniform protocol; ``frame_window=None``), or, with
    a ``frame_window`` of w frames, are a fixed-seed random subset of w consecutive orbit
    frames. ``full_frames``: the whole rendered frames instead of crops (same sequences and
    views).

    Returns:
        an :class:`~sparsepose_lite.data.dataset.OnTheFlyDataset` in ``"eval"`` mode, its
        samples in category order.
    """
    cats = TEST_CATEGORIES if split == "test" else TRAIN_CATEGORIES
    return OnTheFlyDataset(
        split=split,
        num_views=C,
        image_size=image_size,
        length=sequences * len(cats),
        n_frames=n_frames,
        mode="eval",
        seed=10_000 + C if seed is None else seed,
        frame_window=frame_window,
        protocol="uniform" if frame_window is None else "random",
        full_frames=full_frames,
    )
