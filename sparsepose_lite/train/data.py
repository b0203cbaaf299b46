"""Training data: the dataset of a curriculum stage (:func:`training_dataset`) and the loader of
one epoch (:func:`epoch_loader`), whose order is a function of the step alone, so that a resumed
run sees the same batches as an uninterrupted one."""

from __future__ import annotations

from pathlib import Path

import torch

from ..data import co3d
from ..data.dataset import CO3DDataset, OnTheFlyDataset, collate
from .config import RunConfig


def training_dataset(cfg: RunConfig, window, rank: int = 0):
    """The training sequences of ``cfg.data`` (the on-the-fly world's train categories, or the
    train-split sequences of a CO3D-format root), C views each, drawn from ``window`` (a
    curriculum stage's frame window); rank ``rank`` of a distributed run draws its own."""
    if cfg.data == "on-the-fly":
        return OnTheFlyDataset(
            split="train",
            num_views=cfg.views,
            image_size=cfg.image_size,
            length=cfg.train_length,
            n_frames=cfg.n_frames,
            mode="train",
            seed=cfg.seed * 1000 + rank,
            frame_window=window,
        )
    return CO3DDataset(
        cfg.data,
        categories=train_categories(cfg.data, cfg.data_subset),
        num_views=cfg.views,
        image_size=cfg.image_size,
        mode="train",
        seed=cfg.seed * 1000 + rank,
        subset_name=cfg.data_subset,
        splits=("train",),
        frame_window=window,
    )


def train_categories(root: str, subset: str) -> list[str]:
    """The categories of a CO3D-format ``root`` whose set lists ``set_lists_<subset>.json``
    name train-split frames.

    Raises:
        FileNotFoundError: a category has no such set lists (the message names
            ``--data-subset``).
        ValueError: no category has a train split (a root of the test split alone).
    """
    cats = []
    for c in co3d.list_categories(root):
        path = Path(root) / c / co3d.SET_LISTS_DIR / f"set_lists_{subset}.json"
        try:
            lists = co3d.load_set_list(root, c, subset)
        except FileNotFoundError:
            raise FileNotFoundError(
                f"--data {root}: {path} not found; training reads the train split of a root's "
                f"set lists: pass --data-subset NAME for set_lists_NAME.json"
            ) from None
        if lists.get("train"):
            cats.append(c)
    if not cats:
        raise ValueError(
            f"--data {root}: no train-split sequences in its set_lists_{subset}.json (a root "
            "of the test split alone?); add some with sparsepose-lite generate --split train"
        )
    return cats


def describe(cfg: RunConfig, ds) -> str:
    """One line saying what the run trains on (how many sequences, from where).

    Raises:
        ValueError: fewer sequences than a batch (no batch could be drawn).
    """
    if cfg.data == "on-the-fly":
        what = f"{len(ds)} sequences per epoch rendered on the fly from the train categories"
    else:
        cats = len({s.category for s in ds.sequences})
        what = (
            f"the {len(ds)} train-split sequences of {cats} categories of {cfg.data} "
            f"(set_lists_{cfg.data_subset}.json)"
        )
    if len(ds) < cfg.batch_size:
        raise ValueError(
            f"training data: {what}, fewer than a batch of {cfg.batch_size}; pass --batch-size "
            f"{len(ds)} or less, or more data"
        )
    return f"training on {what}"


def epoch_loader(cfg: RunConfig, ds, step: int, steps_per_epoch: int, rank: int = 0):
    """A ``DataLoader`` over the rest of the epoch that ``step`` falls in.

    The epoch's order is a permutation seeded by ``(cfg.seed, epoch, rank)``; the loader starts
    at the batch of ``step`` within it.
    """

    epoch, offset = divmod(step, steps_per_epoch)
    ds.set_epoch(epoch)
    perm = torch.randperm(
        len(ds),
        generator=torch.Generator().manual_seed(cfg.seed * 7919 + epoch * 31 + rank),
    )[: steps_per_epoch * cfg.batch_size]
    return torch.utils.data.DataLoader(
        ds,
        batch_size=cfg.batch_size,
        sampler=perm[offset * cfg.batch_size :].tolist(),
        collate_fn=collate,
        num_workers=cfg.num_workers,
        drop_last=True,
        worker_init_fn=_worker_init,
    )


def _worker_init(worker_id: int) -> None:
    torch.set_num_threads(1)
