"""Single full frames of the synthetic world with their cameras and masks, for per-view heads.

The ground yaw search's view head (:mod:`sparsepose_lite.search.view_head`) learns each frame's
own geometry (the up direction, the object's foot, its mask) from free labels. A batch is
``n_sequences`` new world sequences, ``views`` random frames of each, rendered at
``image_size``: everything random comes from ``(seed, step)``, so step ``k`` always gives the
same batch (a resumed run sees the batches an uninterrupted one would).

>>> b = view_batch(("mug",), 64, n_sequences=2, views=3, seed=0, step=0)
>>> tuple(b["images"].shape), tuple(b["masks"].shape), len(b["ground_z"])
((6, 3, 64, 64), (6, 64, 64), 6)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from ..world import make_sequence

__all__ = ["view_batch"]


def view_batch(
    categories: Sequence[str],
    image_size: int,
    n_sequences: int,
    views: int,
    seed: int,
    step: int,
    n_frames: int = 100,
) -> dict[str, Any]:
    """``n_sequences * views`` full frames of new world sequences (module docstring).

    Returns:
        ``images (N, 3, S, S)`` float in [0, 1], ``masks (N, S, S)`` (object, 0/1), ``K``,
        ``R (N, 3, 3)``, ``t (N, 3)`` (OpenCV world-to-camera), ``ground_z (N,)`` (the ground's
        height under each frame's object; world +z up, object centred on the z axis).
    """
    rng = np.random.default_rng([int(seed), int(step), 7919])
    parts: dict[str, list] = {k: [] for k in ("images", "masks", "K", "R", "t", "ground_z")}
    for _ in range(n_sequences):
        cat = categories[int(rng.integers(len(categories)))]
        seq = make_sequence(
            cat, int(rng.integers(2**31 - 1)), n_frames=n_frames, image_size=image_size
        )
        frames = sorted(rng.choice(n_frames, size=views, replace=False).tolist())
        with torch.no_grad():
            r = seq.render(frames)
        parts["images"].append(r["rgb"].float())
        parts["masks"].append(r["mask"][:, 0].float())
        parts["K"].append(r["K"].float())
        parts["R"].append(r["R"].float())
        parts["t"].append(r["t"].float())
        parts["ground_z"].append(torch.full((views,), float(seq.scene.surroundings.ground_z)))
    return {k: torch.cat(v) for k, v in parts.items()}
