"""Single full frames of the synthetic world with their cameras and masks, for per-view heads.

The ground yaw search's view head (:mod:`sparsepose_lite.search.view_head`) learns each frame's
own geometry (the up direction, the object's foot, its mask) from free labels. A batch is
``n_sequences`` new world sequences, ``views`` random frames of each, rendered at
``image_size``: everything random comes from ``(seed, step)``, so step ``k`` always gives the
same batch (a resumed run sees the batches an uninterrupted one would).

Real photos reach a model downsampled, and often compressed. With ``render_scales`` each
sequence is rendered at ``image_size`` times one of the scales (drawn per sequence) and
downsampled to ``image_size`` by :func:`~sparsepose_lite.data.crops.resize_frames`
(antialiased; ``K`` follows exactly); with ``photo`` that fraction of the sequences is also
blurred and saved as JPEG (:func:`photo_frames`). These draws come from a stream of their own,
so the default batch (scale 1, no photo effects) is the same as without them.

>>> b = view_batch(("mug",), 64, n_sequences=2, views=3, seed=0, step=0)
>>> tuple(b["images"].shape), tuple(b["masks"].shape), len(b["ground_z"])
((6, 3, 64, 64), (6, 64, 64), 6)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ..world import make_sequence
from .crops import resize_frames
from .encodings import jpeg_roundtrip

__all__ = ["view_batch", "photo_frames", "JPEG_QUALITY", "BLUR_SIGMA"]

JPEG_QUALITY = (60, 95)
"""The range of :func:`photo_frames`'s JPEG quality (drawn uniformly, integers)."""
BLUR_SIGMA = (0.0, 1.0)
"""The range of :func:`photo_frames`'s Gaussian blur, in output pixels (drawn uniformly)."""


def photo_frames(images: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """Frames as a camera file might hold them: each blurred by a Gaussian of sigma drawn from
    :data:`BLUR_SIGMA` (pixels), then saved as JPEG at a quality drawn from :data:`JPEG_QUALITY`
    and read back.

    Args:
        images: ``(N, 3, H, W)`` float in [0, 1].
        rng: the draws' generator.

    Returns:
        ``(N, 3, H, W)`` float32 in [0, 1].
    """
    out = []
    for img in images.float():
        sigma = float(rng.uniform(*BLUR_SIGMA))
        quality = int(rng.integers(JPEG_QUALITY[0], JPEG_QUALITY[1] + 1))
        radius = int(np.ceil(3 * sigma))
        if radius > 0:
            x = torch.arange(-radius, radius + 1, dtype=torch.float32)
            g = torch.exp(-0.5 * (x / sigma) ** 2)
            g = (g / g.sum()).expand(3, 1, -1)
            img = F.pad(img[None], (radius, radius, radius, radius), mode="replicate")
            img = F.conv2d(F.conv2d(img, g[..., None, :], groups=3), g[..., None], groups=3)[0]
        rgb = (img.clamp(0, 1).permute(1, 2, 0) * 255 + 0.5).to(torch.uint8).numpy()
        out.append(torch.from_numpy(jpeg_roundtrip(rgb, quality).copy()).permute(2, 0, 1))
    return torch.stack(out).float() / 255


def view_batch(
    categories: Sequence[str],
    image_size: int,
    n_sequences: int,
    views: int,
    seed: int,
    step: int,
    n_frames: int = 100,
    render_scales: Sequence[int] = (1,),
    photo: float = 0.0,
) -> dict[str, Any]:
    """``n_sequences * views`` full frames of new world sequences (module docstring).

    Args:
        render_scales: each sequence is rendered at ``image_size`` times one of these (drawn
            per sequence), then downsampled to ``image_size``.
        photo: the fraction of the sequences (drawn per sequence) whose frames go through
            :func:`photo_frames`.

    Returns:
        ``images (N, 3, S, S)`` float in [0, 1], ``masks (N, S, S)`` (the object's cover of
        each pixel: 0/1 rendered at ``S``, fractions where downsampled), ``K``,
        ``R (N, 3, 3)``, ``t (N, 3)`` (OpenCV world-to-camera), ``ground_z (N,)`` (the ground's
        height under each frame's object; world +z up, object centred on the z axis).
    """
    rng = np.random.default_rng([int(seed), int(step), 7919])
    looks = np.random.default_rng([int(seed), int(step), 7919, 1])
    parts: dict[str, list] = {k: [] for k in ("images", "masks", "K", "R", "t", "ground_z")}
    for _ in range(n_sequences):
        cat = categories[int(rng.integers(len(categories)))]
        seq = make_sequence(
            cat, int(rng.integers(2**31 - 1)), n_frames=n_frames, image_size=image_size
        )
        frames = sorted(rng.choice(n_frames, size=views, replace=False).tolist())
        scale = int(render_scales[int(looks.integers(len(render_scales)))])
        with torch.no_grad():
            r = seq.render(frames, image_size=image_size * scale)
        images, K = resize_frames(r["rgb"].float(), r["K"], (image_size, image_size))
        masks = resize_frames(r["mask"].float(), r["K"], (image_size, image_size))[0]
        if looks.uniform() < photo:
            images = photo_frames(images, looks)
        parts["images"].append(images.float())
        parts["masks"].append(masks[:, 0])
        parts["K"].append(K.float())
        parts["R"].append(r["R"].float())
        parts["t"].append(r["t"].float())
        parts["ground_z"].append(torch.full((views,), float(seq.scene.surroundings.ground_z)))
    return {k: torch.cat(v) for k, v in parts.items()}
