"""Square crops around the object: the box, the resized image and mask, and their cameras.

A view is cropped to a square box around its mask's foreground (:func:`square_box`), resized
(:func:`crop_resize`, bilinear; :func:`crop_nearest` for depth), and its intrinsics follow the
crop exactly (:func:`sparsepose_lite.cameras.crop_resize_intrinsics`: pixel centres on OpenCV's
grid, ``docs/conventions.md``, "Pixel grid"). :func:`assemble_views` does this for the C views
of a sample and adds their cameras in the canonical frame.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch
import torch.nn.functional as F

from sparsepose_lite.cameras import canonicalize, crop_resize_intrinsics

__all__ = [
    "square_box",
    "crop_resize",
    "crop_nearest",
    "assemble_views",
    "resize_frames",
    "resize_frame",
]


def square_box(
    mask: torch.Tensor,
    margin: float = 0.1,
    threshold: float = 0.4,
    where: str = "",
    jitter: float = 0.0,
    rng: np.random.Generator | None = None,
) -> torch.Tensor:
    """Integer square box ``(x0, y0, x1, y1)`` (pixel edges) around a mask's foreground.

    The side is the larger side of the bounding box of ``mask > threshold`` times ``1 + margin``
    (rounded up), centred on it; the box may extend past the image (those pixels are padded
    with zeros by :func:`crop_resize`). An empty mask gives the whole image's square, with a
    warning (as CO3D's loader does).

    Args:
        mask: ``(H, W)`` foreground probability.
        jitter: training augmentation: the centre moves by up to ``jitter`` times the side
            and the side is scaled by a factor in ``[1 - jitter, 1 + jitter]`` (drawn from
            ``rng``); the intrinsics follow the box, so they stay exact.
    """
    if mask.dim() != 2:
        raise ValueError(f"mask: expected shape (H, W), got {tuple(mask.shape)}")
    H, W = mask.shape
    fg = mask > threshold
    if not fg.any():
        warnings.warn(f"{where}: empty foreground mask; cropping the whole image", stacklevel=2)
        x0, y0, x1, y1 = 0.0, 0.0, float(W), float(H)
    else:
        ys = torch.nonzero(fg.any(1))[:, 0]
        xs = torch.nonzero(fg.any(0))[:, 0]
        x0, x1, y0, y1 = float(xs[0]), float(xs[-1] + 1), float(ys[0]), float(ys[-1] + 1)
        margin_side = max(x1 - x0, y1 - y0) * (1.0 + margin)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        x0, x1, y0, y1 = (
            cx - margin_side / 2,
            cx + margin_side / 2,
            cy - margin_side / 2,
            cy + margin_side / 2,
        )
    side_f, cx, cy = max(x1 - x0, y1 - y0), (x0 + x1) / 2, (y0 + y1) / 2
    if jitter > 0 and rng is not None:
        dx, dy, ds = rng.uniform(-jitter, jitter, size=3)
        cx, cy, side_f = cx + dx * side_f, cy + dy * side_f, side_f * (1.0 + ds)
    side = max(2, int(np.ceil(side_f)))
    bx = int(np.floor(cx - side / 2 + 0.5))
    by = int(np.floor(cy - side / 2 + 0.5))
    return torch.tensor([bx, by, bx + side, by + side], dtype=torch.int64)


def crop_resize(image: torch.Tensor, box: torch.Tensor, size: int) -> torch.Tensor:
    """Crop ``image (..., H, W)`` to the integer ``box`` (zero padding outside), resize to ``size``.

    Bilinear with antialiasing and ``align_corners=False``, so a source pixel centre ``u`` lands
    at ``(u + 0.5 - x0) * size / (x1 - x0) - 0.5``: exactly the mapping of
    :func:`sparsepose_lite.cameras.crop_resize_intrinsics`.
    """
    H, W = image.shape[-2:]
    x0, y0, x1, y1 = (int(v) for v in box)
    if x1 <= x0 or y1 <= y0:
        raise ValueError(f"crop_resize: empty box {box.tolist()}")
    pad = (max(0, -x0), max(0, x1 - W), max(0, -y0), max(0, y1 - H))
    if any(pad):
        image = F.pad(image, pad)
        x0, x1, y0, y1 = x0 + pad[0], x1 + pad[0], y0 + pad[2], y1 + pad[2]
    crop = image[..., y0:y1, x0:x1]
    lead = crop.shape[:-2]
    crop = crop.reshape(-1, *crop.shape[-3:]) if crop.dim() >= 3 else crop[None, None]
    out = F.interpolate(
        crop.float(), size=(size, size), mode="bilinear", align_corners=False, antialias=True
    )
    return out.reshape(*lead, size, size)


def assemble_views(
    images: torch.Tensor,
    masks: torch.Tensor,
    K: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    image_size: int,
    margin: float = 0.1,
    mask_threshold: float = 0.4,
    names: list[str] | None = None,
    jitter: float = 0.0,
    rng: np.random.Generator | None = None,
) -> dict[str, torch.Tensor]:
    """Crop C views around their objects and build the camera entries of a sample.

    Args:
        images: list or tensor of C images ``(3, H_i, W_i)`` float in [0, 1].
        masks: C masks ``(1, H_i, W_i)`` float in [0, 1] (for the crop box).
        K: ``(C, 3, 3)``, R: ``(C, 3, 3)``, t: ``(C, 3)`` source cameras (OpenCV).
        names: per-view names for warnings (file paths).
        jitter, rng: crop augmentation, see :func:`square_box`.
    """
    C = len(images)
    names = names or [""] * C
    boxes = torch.stack(
        [square_box(masks[i][0], margin, mask_threshold, names[i], jitter, rng) for i in range(C)]
    )
    imgs = torch.stack([crop_resize(images[i], boxes[i], image_size) for i in range(C)]).clamp(0, 1)
    msks = torch.stack([crop_resize(masks[i], boxes[i], image_size) for i in range(C)]).clamp(0, 1)
    K = torch.as_tensor(K, dtype=torch.float64)
    Kc = crop_resize_intrinsics(K, boxes.to(torch.float64), (image_size, image_size))
    R64, t64 = torch.as_tensor(R, dtype=torch.float64), torch.as_tensor(t, dtype=torch.float64)
    Rc, tc = canonicalize(R64, t64, degenerate="fallback")
    return {
        "images": imgs.float(),
        "masks": msks.float(),
        "K": Kc.float(),
        "R": R64.float(),
        "t": t64.float(),
        "R_canonical": Rc.float(),
        "t_canonical": tc.float(),
        "boxes": boxes.float(),
    }


def crop_nearest(depth: torch.Tensor, box: torch.Tensor, size: int) -> torch.Tensor:
    """Nearest-neighbour crop/resize (depths must not be blended across edges)."""
    H, W = depth.shape[-2:]
    x0, y0, x1, y1 = (int(v) for v in box)
    centres = (torch.arange(size, dtype=torch.float64) + 0.5) * ((x1 - x0) / size)
    xs = torch.floor(x0 + centres).long()
    ys = torch.floor(
        y0 + (torch.arange(size, dtype=torch.float64) + 0.5) * ((y1 - y0) / size)
    ).long()
    valid = (ys[:, None] >= 0) & (ys[:, None] < H) & (xs[None] >= 0) & (xs[None] < W)
    out = depth[..., ys.clamp(0, H - 1)[:, None], xs.clamp(0, W - 1)[None]]
    return torch.where(valid, out, torch.zeros_like(out))


def resize_frames(
    images: torch.Tensor, K: torch.Tensor, hw: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Whole frames ``(..., 3, H, W)`` (one, or a batch of one size) resized to ``hw`` (antialiased
    bilinear, clamped to [0, 1]) and their intrinsics ``(..., 3, 3)`` to match (float64), no crop.

    >>> img, K = resize_frames(torch.zeros(2, 3, 60, 80), torch.eye(3).expand(2, 3, 3), (30, 40))
    >>> tuple(img.shape), K[1, 0, 0].item()
    ((2, 3, 30, 40), 0.5)
    """
    H, W = images.shape[-2:]
    if (H, W) != tuple(hw):
        batch = images if images.dim() == 4 else images[None]
        batch = F.interpolate(
            batch, size=tuple(hw), mode="bilinear", align_corners=False, antialias=True
        )
        images = batch if images.dim() == 4 else batch[0]
    K = torch.as_tensor(K, dtype=torch.float64)
    box = torch.tensor([0.0, 0.0, float(W), float(H)], dtype=torch.float64)
    K = crop_resize_intrinsics(K, box.expand(*K.shape[:-2], 4), tuple(hw))
    return images.clamp(0, 1), K


def resize_frame(
    image: torch.Tensor, K: torch.Tensor, scale: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """A whole frame ``(3, H, W)`` resized by ``scale`` (each side rounded) and its intrinsics
    ``(3, 3)`` to match (float64): :func:`resize_frames`.

    >>> img, K = resize_frame(torch.zeros(3, 100, 200), torch.eye(3, dtype=torch.float64), 0.5)
    >>> tuple(img.shape), K[0, 0].item()
    ((3, 50, 100), 0.5)
    """
    H, W = image.shape[-2:]
    return resize_frames(image, K, (max(1, round(H * scale)), max(1, round(W * scale))))


def whole_frames(
    images: torch.Tensor, masks: torch.Tensor, K: torch.Tensor, R: torch.Tensor, t: torch.Tensor
) -> dict[str, torch.Tensor]:
    """The sample entries of :func:`assemble_views` for uncropped frames ``(C, 3, H, W)``: the
    frames themselves, their K, the boxes of the whole frames and the canonical poses."""
    C, _, H, W = images.shape
    R64, t64 = torch.as_tensor(R, dtype=torch.float64), torch.as_tensor(t, dtype=torch.float64)
    Rc, tc = canonicalize(R64, t64, degenerate="fallback")
    return {
        "images": images.float().clamp(0, 1),
        "masks": masks.float(),
        "K": torch.as_tensor(K, dtype=torch.float32),
        "R": R64.float(),
        "t": t64.float(),
        "R_canonical": Rc.float(),
        "t_canonical": tc.float(),
        "boxes": torch.tensor([0.0, 0.0, float(W), float(H)]).expand(C, 4).clone(),
    }
