"""A dotted ground plane seen from straight above: a scene where a known 3D point's pixel is known.

The world is the plane ``z = 0`` with round dots (centres :data:`DOTS`, radius
:data:`DOT_RADIUS`). Every camera looks straight down at it, so the plane is parallel to the
image plane and the image of a dot is a disc (an axis-aligned ellipse when ``fx != fy``) centred
*exactly* on the pixel its centre projects to: the centroid of the dot's pixels is where the
camera sends that 3D point, with no perspective bias. Each pixel's mask value is the fraction
of ``SUB x SUB`` rays through points of the pixel's square that hit a dot, so the centroid is
exact to about 0.01 px.

Rays come from either convention, each on its own terms: :func:`opencv_rays` (pixel centres at
integers, ``K``) or :func:`pytorch3d_rays` (PyTorch3D's NDC grid, written from PyTorch3D's
rasterizer, not from the package's conversion). The module has the API of
:mod:`sparsepose_lite.world` that ``generate`` uses (OpenCV rays, square images), and
:func:`write_pytorch3d_category` writes PyTorch3D cameras through the schema writer.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from sparsepose_lite.data import co3d

from .fake_world import Orbit

CATEGORIES = ("dots",)
TRAIN_CATEGORIES = ("dots",)
TEST_CATEGORIES = ()
DOTS = torch.tensor(
    [[0.0, 0.0, 0.0], [0.5, 0.1, 0.0], [-0.4, 0.45, 0.0], [0.2, -0.55, 0.0], [-0.5, -0.35, 0.0]],
    dtype=torch.float64,
)
DOT_RADIUS = 0.1
SUB = 16  # sub-pixel rays per pixel side


def cameras_above(n: int, H: int, W: int, seed: int = 0):
    """``n`` OpenCV cameras looking straight down at the plane from heights 2-3, rolled, with
    off-centre principal points and ``fx != fy``; float64 ``K, R, t``."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(n, 6, generator=g, dtype=torch.float64)
    K = torch.zeros(n, 3, 3, dtype=torch.float64)
    K[:, 0, 0] = min(H, W) * (1 + 0.2 * u[:, 0])
    K[:, 1, 1] = K[:, 0, 0] * (0.9 + 0.2 * u[:, 1])
    K[:, 0, 2] = (W - 1) / 2 + 3.0 * (u[:, 2] - 0.5)
    K[:, 1, 2] = (H - 1) / 2 + 3.0 * (u[:, 3] - 0.5)
    K[:, 2, 2] = 1.0
    roll = 2 * math.pi * u[:, 4]
    c, s = torch.cos(roll), torch.sin(roll)
    R = torch.zeros(n, 3, 3, dtype=torch.float64)  # camera +z = world -z: looking down
    R[:, 0, 0], R[:, 0, 1] = c, s
    R[:, 1, 0], R[:, 1, 1] = s, -c
    R[:, 2, 2] = -1.0
    centre = torch.stack([0.05 * (u[:, 5] - 0.5), 0.05 * u[:, 5], 2.0 + u[:, 5]], -1)
    t = -(R @ centre[..., None])[..., 0]
    return K, R, t


def pytorch3d_cameras_above(n: int, H: int, W: int, fmt: str, seed: int = 0):
    """The cameras of :func:`cameras_above` written directly in PyTorch3D's terms, without the
    package's conversion: ``R (n, 3, 3)``, ``T (n, 3)``, NDC ``focal (n, 2)``, ``pp (n, 2)``."""
    K, R_cv, t_cv = cameras_above(n, H, W, seed)
    flip = torch.tensor([-1.0, -1.0, 1.0], dtype=torch.float64)  # X left, Y up, Z forward
    R = (flip[:, None] * R_cv).transpose(-1, -2)  # row vectors: X_cam = X_world @ R + T
    T = flip * t_cv
    g = torch.Generator().manual_seed(seed + 1)
    focal = 2.0 + 0.4 * torch.rand(n, 2, generator=g, dtype=torch.float64)
    pp = 0.08 * (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5)
    return R, T, focal, pp


def _ndc_units(H: int, W: int, fmt: str) -> tuple[float, float]:
    """Pixels spanned by 2 NDC units along x and y: the shorter side, or each side."""
    return (min(H, W), min(H, W)) if fmt == "ndc_isotropic" else (W, H)


def ndc_of_pixels(u: torch.Tensor, v: torch.Tensor, H: int, W: int, fmt: str):
    """PyTorch3D's NDC of pixel coordinates (OpenCV grid: pixel ``(0, 0)``'s centre at ``0``).

    PyTorch3D's rasterizer puts column ``i`` of ``W`` (left to right) at NDC
    ``x = (W - 1 - 2 i) / S`` with ``S`` the shorter side (``ndc_isotropic``) or ``W``
    (``ndc_norm_image_bounds``): the image's outer edges at ``+-W / S``, +X to the left.
    """
    sx, sy = _ndc_units(H, W, fmt)
    return (W - 1 - 2 * u) / sx, (H - 1 - 2 * v) / sy


def pixels_of_ndc(x: torch.Tensor, y: torch.Tensor, H: int, W: int, fmt: str):
    """The inverse of :func:`ndc_of_pixels`."""
    sx, sy = _ndc_units(H, W, fmt)
    return (W - 1 - x * sx) / 2, (H - 1 - y * sy) / 2


def opencv_rays(K, R, t):
    """Ray origin ``(3,)`` and directions ``(N, 3)`` of pixel points ``(N, 2)``, OpenCV camera."""

    def rays(uv: torch.Tensor):
        pix = torch.cat([uv, torch.ones_like(uv[:, :1])], -1)
        return -(R.T @ t), pix @ torch.linalg.inv(K).T @ R  # rows: R^T K^-1 (u, v, 1)

    return rays


def pytorch3d_rays(R, T, focal, pp, H: int, W: int, fmt: str):
    """The same for a PyTorch3D camera, through PyTorch3D's own pixel grid in NDC."""

    def rays(uv: torch.Tensor):
        x, y = ndc_of_pixels(uv[:, 0], uv[:, 1], H, W, fmt)
        d_cam = torch.stack(
            [(x - pp[0]) / focal[0], (y - pp[1]) / focal[1], torch.ones_like(x)], -1
        )
        return -T @ R.T, d_cam @ R.T  # X_world = (X_cam - T) R^T

    return rays


def render_dots(rays, H: int, W: int) -> torch.Tensor:
    """Dot coverage ``(H, W)`` float64 in [0, 1] of one camera given by ``rays``, ray-cast
    through ``SUB x SUB`` points of each pixel's square (pixel ``(u, v)`` covers
    ``[u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]``)."""
    offsets = (torch.arange(SUB, dtype=torch.float64) + 0.5) / SUB - 0.5
    v, u = torch.meshgrid(
        torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64), indexing="ij"
    )
    us = (u[..., None, None] + offsets[None, :]).expand(H, W, SUB, SUB)
    vs = (v[..., None, None] + offsets[:, None]).expand(H, W, SUB, SUB)
    o, d = rays(torch.stack([us, vs], -1).reshape(-1, 2))
    X = o + (-o[2] / d[:, 2:3]) * d  # the hit on z = 0
    near = (X[:, None, :2] - DOTS[None, :, :2]).norm(dim=-1).min(dim=1).values
    return (near < DOT_RADIUS).double().reshape(H, W, SUB * SUB).mean(-1)


def centroid_errors(mask: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Distances in pixels from each of the dots' expected pixels ``uv (P, 2)`` to the centroid
    of the mask around it (a window that holds that dot whole and no other)."""
    H, W = mask.shape
    yy, xx = np.mgrid[:H, :W]
    errors = []
    for u, v in uv:
        m = np.where(np.hypot(xx - u, yy - v) < 7.0, mask, 0.0)
        assert m.sum() > 10, f"dot at ({u:.1f}, {v:.1f}) is not in the image"
        errors.append(np.hypot((m * xx).sum() / m.sum() - u, (m * yy).sum() / m.sum() - v))
    return np.array(errors)


def write_pytorch3d_category(root: Path, H: int, W: int, fmt: str, n: int = 3) -> None:
    """Ray-cast :func:`pytorch3d_cameras_above` on PyTorch3D's grid and write them as a
    one-sequence CO3D category ``dots`` through the schema writer (no package conversion)."""
    seq, cat = "dots_0", "dots"
    R, T, focal, pp = pytorch3d_cameras_above(n, H, W, fmt)
    entries = []
    for i in range(n):
        mask = render_dots(pytorch3d_rays(R[i], T[i], focal[i], pp[i], H, W, fmt), H, W).numpy()
        rel = co3d.frame_relpaths(cat, seq, i + 1, "png")
        grey = np.round(255 * np.repeat(mask[..., None], 3, -1)).astype(np.uint8)
        co3d.atomic_write_bytes(root / rel["image"], co3d.encode_image(grey, "png"))
        co3d.atomic_write_bytes(root / rel["mask"], co3d.encode_mask(mask))
        entries.append(
            co3d.make_frame_annotation(
                seq, i + 1, i / 30, rel["image"], (H, W), R[i], T[i], focal[i], pp[i], fmt,
                mask_path=rel["mask"], mask_mass=co3d.mask_mass(mask),
            )
        )  # fmt: skip
    co3d.write_jgz(root / cat / co3d.FRAME_ANNOTATIONS, entries)
    co3d.write_jgz(
        root / cat / co3d.SEQUENCE_ANNOTATIONS, [co3d.make_sequence_annotation(seq, cat)]
    )


# ----------------------------------------------------------------------------- world API


class Sequence:
    def __init__(self, seed: int, n_frames: int, image_size: int) -> None:
        K, R, t = cameras_above(n_frames, image_size, image_size, seed)
        self.orbit = Orbit(K, R, t)
        self.image_size = image_size

    def render(self, frame_indices, image_size=None) -> dict:
        idx = torch.as_tensor(list(frame_indices))
        K, R, t = (x[idx] for x in (self.orbit.K, self.orbit.R, self.orbit.t))
        S = self.image_size
        cover = torch.stack(
            [render_dots(opencv_rays(*c), S, S) for c in zip(K, R, t, strict=True)]
        )[:, None]
        depth = t[:, 2, None, None, None].expand(-1, 1, S, S)  # the plane is parallel to the image
        return {"rgb": cover.expand(-1, 3, -1, -1).float(), "mask": cover.float(),
                "depth": depth.float()}  # fmt: skip


def make_sequence(
    category: str, seed: int, n_frames: int = 100, image_size: int = 128, background: str = "world"
) -> Sequence:
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}")
    return Sequence(seed, n_frames, image_size)
