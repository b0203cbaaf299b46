"""What a pose method is given for a set of photos: crops or full frames, at its size, with
their exact intrinsics.

A method's class attributes say what it wants (:class:`sparsepose_lite.baselines.PoseMethod`):

* ``crop`` (the learned methods): object-centred square crops at ``image_size``, as the model
  was trained on. The box is :func:`sparsepose_lite.data.crops.square_box` of the photo's mask
  with its defaults, the margin and threshold of the training crops
  (:class:`~sparsepose_lite.data.CO3DDataset`); without a mask, the centred square of the
  shorter side, a guess (the object should fill the middle of each photo).
* full frames (the classical methods): each photo resized so that its shorter side is
  ``image_size`` (never enlarged). Photos of different sizes are padded with black on the
  right and bottom to the largest frame, which leaves their intrinsics as they are.
* ``needs_images = False`` (the floors): small crops, as the evaluation gives them.

Every crop and resize moves ``K`` by :func:`sparsepose_lite.cameras.crop_resize_intrinsics`
(``docs/conventions.md``, "Pixel grid"); the poses a method returns are the cameras'
whatever their ``K``, so they are reported with the photos' own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from ..cameras import crop_resize_intrinsics
from ..data.crops import crop_resize, resize_frame, square_box
from ..evaluation.problems import DEFAULT_CROP_SIZE
from .photos import Photo

__all__ = ["MethodViews", "centred_square", "working_intrinsics", "method_views"]

NO_MASK_GUESS = (
    "no --masks: each photo is cropped to its centred square, on the guess that the object "
    "fills the middle of every photo (give --masks DIR for crops around the object)"
)


@dataclass
class MethodViews:
    """The images and intrinsics one method is given, and what was guessed to make them.

    Attributes:
        images: ``(C, 3, H, W)`` float in [0, 1].
        K: ``(C, 3, 3)`` float64, for ``images``.
        guesses: one line per guess.
        notes: one line per other thing a user should know.
    """

    images: torch.Tensor
    K: torch.Tensor
    guesses: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def working_intrinsics(photo: Photo, K: torch.Tensor) -> torch.Tensor:
    """``K (3, 3)`` of the photo as stored -> the ``K`` of ``photo.pixels`` (downscaled)."""
    h, w = photo.pixels.shape[:2]
    box = torch.tensor(photo.kept_box, dtype=torch.float64)
    return crop_resize_intrinsics(K.to(torch.float64), box, (h, w))


def centred_square(size: tuple[int, int]) -> torch.Tensor:
    """The integer box ``(x0, y0, x1, y1)`` of the centred square of the shorter side.

    >>> centred_square((480, 640)).tolist()
    [80, 0, 560, 480]
    """
    H, W = size
    side = min(H, W)
    x0, y0 = (W - side) // 2, (H - side) // 2
    return torch.tensor([x0, y0, x0 + side, y0 + side], dtype=torch.int64)


def _float_image(photo: Photo) -> torch.Tensor:
    return torch.from_numpy(photo.pixels.copy()).permute(2, 0, 1).float() / 255.0


def _crops(
    photos: Sequence[Photo],
    Ks: Sequence[torch.Tensor],
    size: int,
    masks: Sequence[np.ndarray] | None,
) -> tuple[torch.Tensor, torch.Tensor]:
    images, out_K = [], []
    for i, (photo, K) in enumerate(zip(photos, Ks, strict=True)):
        if masks is None:
            box = centred_square(photo.pixels.shape[:2])
        else:
            box = square_box(torch.from_numpy(masks[i]), where=str(photo.path))
        images.append(crop_resize(_float_image(photo), box, size).clamp(0, 1))
        out_K.append(crop_resize_intrinsics(K, box.to(torch.float64), (size, size)))
    return torch.stack(images), torch.stack(out_K)


def _full_frames(
    photos: Sequence[Photo], Ks: Sequence[torch.Tensor], size: int | None
) -> tuple[torch.Tensor, torch.Tensor, list[str]]:
    images, out_K = [], []
    for photo, K in zip(photos, Ks, strict=True):
        img = _float_image(photo)
        s = 1.0 if size is None else min(1.0, size / min(img.shape[-2:]))
        img, K = resize_frame(img, K, s)
        images.append(img)
        out_K.append(K)
    Hmax = max(x.shape[-2] for x in images)
    Wmax = max(x.shape[-1] for x in images)
    notes = []
    if any(x.shape[-2:] != (Hmax, Wmax) for x in images):
        notes.append(
            f"photos of different sizes: each keeps its own K; the full frames are padded with "
            f"black on the right and bottom to {Wmax}x{Hmax}"
        )
        images = [F.pad(x, (0, Wmax - x.shape[-1], 0, Hmax - x.shape[-2])) for x in images]
    return torch.stack(images), torch.stack(out_K), notes


def method_views(
    method,
    photos: Sequence[Photo],
    K: Sequence[torch.Tensor],
    masks: Sequence[np.ndarray] | None = None,
) -> MethodViews:
    """The images and intrinsics ``method`` is given (see the module docstring).

    Args:
        method: a :class:`~sparsepose_lite.baselines.PoseMethod` (or anything with its
            attributes ``crop``, ``needs_images`` and ``image_size``).
        photos: the photos, as read.
        K: each photo's ``(3, 3)`` intrinsics as stored (before any downscale).
        masks: one foreground mask per photo on the grid of ``photo.pixels``, or ``None``.
    """
    Ks = [working_intrinsics(p, k) for p, k in zip(photos, K, strict=True)]
    if not method.needs_images:
        images, Kc = _crops(photos, Ks, method.image_size or DEFAULT_CROP_SIZE, None)
        return MethodViews(images, Kc)
    if method.crop:
        images, Kc = _crops(photos, Ks, method.image_size or DEFAULT_CROP_SIZE, masks)
        return MethodViews(images, Kc, guesses=[NO_MASK_GUESS] if masks is None else [])
    images, Kf, notes = _full_frames(photos, Ks, method.image_size)
    return MethodViews(images, Kf, notes=notes)
