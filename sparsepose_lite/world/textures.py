"""Texture banks: scikit-image's offline photographs plus procedural patterns, split train/test.

A *bank* is a stack of ``L`` square RGB layers (photos first, then patterns), stored for the
renderer as one atlas tensor ``(1, 3, L * S, S)`` (layers stacked vertically) at a few
resolutions ``S`` (a mip pyramid, box-filtered), so one ``grid_sample`` call textures any set of
surface points. Grayscale photographs are colourized with a per-photo palette; every layer is
normalized to a similar mean and contrast so that no object comes out black.

The photographs and the pattern families are split between :data:`TRAIN` and :data:`TEST`
banks, so held-out objects are new in look as well as in shape. Patterns are non-periodic
(fractal noise, Voronoi cells, ...), drawn once from a fixed seed: no tiny repeated tiles,
which gave COLMAP false wide-baseline matches in an earlier prototype.

>>> bank = texture_bank("train", 64)
>>> bank.shape[:2], bank.shape[2] == n_layers("train") * 64
(torch.Size([1, 3]), True)
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import skimage.data
import torch
import torch.nn.functional as F
from skimage.transform import resize

__all__ = [
    "TRAIN_PHOTOS",
    "TEST_PHOTOS",
    "TRAIN_PATTERNS",
    "TEST_PATTERNS",
    "LEVELS",
    "layer_names",
    "n_layers",
    "texture_bank",
    "pick_level",
    "sample_bank",
]

# skimage.data images that ship with scikit-image (no download). `cat` is `chelsea`, left out.
TRAIN_PHOTOS = (
    "astronaut",
    "coffee",
    "rocket",
    "brick",
    "grass",
    "camera",
    "coins",
    "hubble_deep_field",
    "page",
)
TEST_PHOTOS = (
    "chelsea",
    "gravel",
    "immunohistochemistry",
    "moon",
    "retina",
    "stereo_motorcycle",
    "text",
    "cell",
)
TRAIN_PATTERNS = ("fbm", "voronoi", "woodgrain", "blobs")
TEST_PATTERNS = ("marble", "rectangles", "cracks")
BASE = 512  # resolution of the finest level
LEVELS = (512, 256, 128, 64, 32)


def layer_names(split: str) -> tuple[str, ...]:
    """Names of the bank's layers, in order: photos, then patterns."""
    if split == "train":
        return TRAIN_PHOTOS + TRAIN_PATTERNS
    if split == "test":
        return TEST_PHOTOS + TEST_PATTERNS
    raise ValueError(f"unknown texture split {split!r}; expected 'train' or 'test'")


def n_layers(split: str) -> int:
    return len(layer_names(split))


# ----------------------------------------------------------------------------- sources


def _palette(
    rng: np.random.Generator, n: int = 3, saturation=(0.35, 0.9), ramp: bool = False
) -> np.ndarray:
    """``(n, 3)`` random colours (HSV); ``ramp``: a dark-to-light ramp of related hues."""
    if ramp:
        h = (rng.uniform() + np.linspace(0, rng.uniform(-0.3, 0.3), n)) % 1.0
        v = np.linspace(rng.uniform(0.05, 0.25), rng.uniform(0.85, 1.0), n)
    else:
        h = (rng.uniform() + np.arange(n) / n + rng.uniform(-0.08, 0.08, n)) % 1.0
        v = rng.uniform(0.35, 1.0, n)
    s = rng.uniform(*saturation, n)
    i = np.floor(h * 6).astype(int) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    table = np.stack(
        [
            np.stack(x, 1)
            for x in ((v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q))
        ],
        0,
    )
    return table[i, np.arange(n)]


def _colormap(x: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """Map ``x (H, W)`` in [0, 1] through a piecewise-linear ramp of ``colors (n, 3)``."""
    n = len(colors)
    pos = np.clip(x, 0, 1) * (n - 1)
    i = np.minimum(pos.astype(int), n - 2)
    f = (pos - i)[..., None]
    return colors[i] * (1 - f) + colors[i + 1] * f


def _fbm(rng: np.random.Generator, size: int, octaves: int = 6, base: int = 4) -> np.ndarray:
    """Fractal value noise in [0, 1], ``(size, size)``, non-periodic."""
    out = torch.zeros(1, 1, size, size)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        g = base * 2**o
        grid = torch.from_numpy(rng.uniform(-1, 1, (1, 1, g + 3, g + 3)).astype(np.float32))
        up = F.interpolate(grid, scale_factor=size / g, mode="bicubic", align_corners=False)
        off = (up.shape[-1] - size) // 2
        out += amp * up[..., off : off + size, off : off + size]
        total += amp
        amp *= 0.55
    x = (out[0, 0] / total).numpy()
    return (x - x.min()) / (x.max() - x.min() + 1e-8)


def _pattern(name: str, size: int, seed: int) -> np.ndarray:
    """A procedural RGB pattern ``(size, size, 3)`` in [0, 1]."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size] / size
    if name == "fbm":
        return _colormap(_fbm(rng, size), _palette(rng, 4))
    if name == "woodgrain":
        warp = _fbm(rng, size, base=3)
        rings = np.sin(2 * np.pi * (14 * xx + 5 * warp + 0.3 * yy)) * 0.5 + 0.5
        return _colormap(0.7 * rings + 0.3 * _fbm(rng, size, base=32), _palette(rng, 3))
    if name == "marble":
        warp = _fbm(rng, size, base=4)
        veins = np.abs(np.sin(2 * np.pi * (3 * (xx + yy) + 4 * warp))) ** 0.4
        return _colormap(veins * 0.8 + 0.2 * _fbm(rng, size, base=24), _palette(rng, 3))
    if name in ("voronoi", "cracks"):
        n_sites = 160 if name == "voronoi" else 60
        sites = torch.from_numpy(rng.uniform(0, 1, (n_sites, 2)).astype(np.float32))
        pix = torch.from_numpy(np.stack([xx, yy], -1).reshape(-1, 2).astype(np.float32))
        d = torch.cdist(pix, sites)
        d2, idx = d.topk(2, dim=1, largest=False)
        edge = ((d2[:, 1] - d2[:, 0]) * size).clamp(0, 3).numpy().reshape(size, size) / 3
        cols = (
            _palette(rng, n_sites)
            if name == "voronoi"
            else _colormap(rng.uniform(0, 1, (n_sites, 1)), _palette(rng, 2))[:, 0]
        )
        img = cols[idx[:, 0].numpy()].reshape(size, size, 3)
        img = img * (0.75 + 0.25 * _fbm(rng, size, base=16))[..., None]
        return img * (0.3 + 0.7 * edge[..., None])
    if name in ("blobs", "rectangles"):
        img = _colormap(_fbm(rng, size, base=8), _palette(rng, 2))
        cols = _palette(rng, 24)
        for _ in range(260 if name == "blobs" else 140):
            c = cols[rng.integers(len(cols))] * rng.uniform(0.6, 1.1)
            cx, cy = rng.uniform(0, 1, 2)
            if name == "blobs":
                r, e = rng.uniform(0.01, 0.07), rng.uniform(0.5, 2.0)
                sel = ((xx - cx) / r) ** 2 + ((yy - cy) / (r * e)) ** 2 < 1
            else:
                w, h = rng.uniform(0.01, 0.12, 2)
                sel = (np.abs(xx - cx) < w) & (np.abs(yy - cy) < h)
            img[sel] = c
        return img
    raise ValueError(f"unknown pattern {name!r}")


def _square(img: np.ndarray, size: int) -> np.ndarray:
    h, w = img.shape[:2]
    s = min(h, w)
    y0, x0 = (h - s) // 2, (w - s) // 2
    img = img[y0 : y0 + s, x0 : x0 + s]
    return resize(img, (size, size), anti_aliasing=s > size, preserve_range=True)


def _photo(name: str, size: int, seed: int) -> np.ndarray:
    """A scikit-image photograph as ``(size, size, 3)`` in [0, 1], grayscale ones colourized."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        img = getattr(skimage.data, name)()
    if isinstance(img, tuple):  # stereo_motorcycle -> (left, right, disparity)
        img = img[0]
    img = np.asarray(img, dtype=np.float64)
    if img.max() > 1.0:
        img = img / 255.0
    if img.ndim == 3:
        img = img[..., :3]
    img = _square(img, size)
    if img.ndim == 2:  # colourize with a per-photo ramp
        lo, hi = np.percentile(img, [1, 99])
        ramp = _palette(np.random.default_rng(seed), 3, saturation=(0.15, 0.55), ramp=True)
        img = _colormap((img - lo) / (hi - lo + 1e-8), ramp)
    return img


def _normalize(img: np.ndarray) -> np.ndarray:
    """Mean ~0.5 and std ~0.2 of luminance, so every layer is well exposed."""
    lum = img.mean(-1)
    gain = np.clip(0.2 / (lum.std() + 1e-6), 0.7, 2.5)
    out = (img - lum.mean()) * gain + 0.5
    return np.clip(out, 0.02, 1.0)


@functools.lru_cache(maxsize=4)
def _base_layers(split: str) -> torch.Tensor:
    """``(L, 3, BASE, BASE)`` float32 layers of a split (built once per process, ~1 s)."""
    seed0 = 1000 if split == "train" else 2000
    layers = []
    for i, name in enumerate(layer_names(split)):
        if name in TRAIN_PHOTOS + TEST_PHOTOS:
            img = _photo(name, BASE, seed0 + i)
        else:
            img = _pattern(name, BASE, seed0 + i)
        layers.append(_normalize(img))
    arr = np.stack(layers, 0).transpose(0, 3, 1, 2).astype(np.float32)
    return torch.from_numpy(np.ascontiguousarray(arr))


@functools.lru_cache(maxsize=32)
def _atlas(split: str, size: int, device: str) -> torch.Tensor:
    layers = _base_layers(split)
    if size != BASE:
        layers = F.avg_pool2d(layers, BASE // size)
    L = layers.shape[0]
    return layers.permute(1, 0, 2, 3).reshape(1, 3, L * size, size).contiguous().to(device)


def texture_bank(split: str, size: int = BASE, device: str | torch.device = "cpu") -> torch.Tensor:
    """Atlas ``(1, 3, L * size, size)`` of a split's layers at one mip level (cached).

    Args:
        split: ``"train"`` or ``"test"``.
        size: layer resolution, one of :data:`LEVELS`.
        device: where the atlas lives.
    """
    if size not in LEVELS:
        raise ValueError(f"texture level must be one of {LEVELS}, got {size}")
    layer_names(split)  # validates the split
    return _atlas(split, size, str(torch.device(device)))


def pick_level(texels_needed: float) -> int:
    """Smallest level with at least ``texels_needed`` texels across a layer (max ``BASE``)."""
    for s in reversed(LEVELS):
        if s >= texels_needed:
            return s
    return LEVELS[0]


def sample_bank(
    atlas: torch.Tensor, layer: torch.Tensor, u: torch.Tensor, v: torch.Tensor
) -> torch.Tensor:
    """Bilinear texture lookup of ``M`` points.

    Args:
        atlas: ``(1, 3, L * S, S)`` from :func:`texture_bank`.
        layer: ``(M,)`` layer indices (integer-valued, any dtype).
        u, v: ``(M,)`` tile coordinates (``v`` down the image); the tile is ``[0, 1]^2`` and is
            mirrored outside it (a seamless reflection, no visible tile border).

    Returns:
        ``(M, 3)`` RGB.
    """
    S = atlas.shape[-1]
    L = atlas.shape[-2] // S
    u = 1.0 - (u - 2.0 * torch.floor(u * 0.5) - 1.0).abs_()  # mirror-repeat into [0, 1]
    v = 1.0 - (v - 2.0 * torch.floor(v * 0.5) - 1.0).abs_()
    half = 0.5 / S
    v = v.clamp_(half, 1.0 - half)  # never blend with the neighbouring layer
    grid = torch.stack([u * 2.0 - 1.0, (layer.to(u.dtype) + v) * (2.0 / L) - 1.0], -1)
    out = F.grid_sample(
        atlas, grid.view(1, 1, -1, 2), mode="bilinear", padding_mode="border", align_corners=False
    )
    return out[0, :, 0].T
