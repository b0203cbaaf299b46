"""Training data: the dataset of a curriculum stage (:func:`training_dataset`) and the loader of
one epoch (:func:`epoch_loader`), whose order is a function of the step alone, so that a resumed
run sees the same batches as an uninterrupted one."""

from __future__ import annotations

from .config import RunConfig


def training_dataset(cfg: RunConfig, window, rank: int = 0):
    """The training sequences of ``cfg.data`` (the on-the-fly world or a CO3D-format root), C
    views each, drawn from ``window`` (a curriculum stage's frame window); rank ``rank`` of a
    distributed run draws its own."""
    from ..data.dataset import CO3DDataset, OnTheFlyDataset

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
        num_views=cfg.views,
        image_size=cfg.image_size,
        mode="train",
        seed=cfg.seed * 1000 + rank,
        frame_window=window,
    )


def epoch_loader(cfg: RunConfig, ds, step: int, steps_per_epoch: int, rank: int = 0):
    """A ``DataLoader`` over the rest of the epoch that ``step`` falls in.

    The epoch's order is a permutation seeded by ``(cfg.seed, epoch, rank)``; the loader starts
    at the batch of ``step`` within it.
    """
    import torch

    from ..data.dataset import collate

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
    import torch

    torch.set_num_threads(1)
