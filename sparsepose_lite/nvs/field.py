"""A dense voxel radiance field and its volume renderer (the novel-view harness's scene model).

Why a dense grid: on a laptop CPU a field must be fit in about a minute from 3-9 images of
64 x 64 pixels. A grid of density and RGB read by trilinear interpolation
(``torch.nn.functional.grid_sample``, as DVGO and Plenoxels do without their sparse
structures) needs no network evaluation per sample, so a step over 4096 rays costs a few tens
of milliseconds, and its gradient with respect to the sample positions -- what pose refinement
needs -- comes with ``grid_sample``. NeRFormer and BARF's MLP with positional encoding are the
paper's choices; a tiny MLP with hash or Fourier features fits far slower here.

Rays follow ``docs/conventions.md``: the pixel ``(u, v)``'s ray passes through its centre,
integer coordinates, ``d_cam = K^-1 (u, v, 1)``, in the world ``d = R^T d_cam`` from the centre
``c = -R^T t``. The field lives in the cube ``[-bound, bound]^3``; a ray is sampled where it
crosses the cube, and what it does not absorb is white (the background of the masked images).

>>> import torch
>>> field = VoxelField(resolution=8, bound=1.0)
>>> K = torch.tensor([[32.0, 0, 7.5], [0, 32.0, 7.5], [0, 0, 1]])
>>> R, t = torch.eye(3), torch.tensor([0.0, 0.0, 3.0])
>>> rgb, opacity = field.render_image(K, R, t, (16, 16))
>>> tuple(rgb.shape), tuple(opacity.shape)
((3, 16, 16), (16, 16))
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from .._checks import check_shape
from ..cameras import camera_centers

__all__ = ["VoxelField", "pixel_grid", "pixel_rays", "unproject_pixels", "ray_box", "composite"]

#: ``softplus(raw + DENSITY_SHIFT)`` is the density: a fresh grid (raw = 0) is almost empty.
DENSITY_SHIFT = -4.0


def pixel_grid(H: int, W: int, dtype=None, device=None) -> torch.Tensor:
    """The integer coordinates ``(u, v)`` of an ``H x W`` image's pixel centres, ``(H * W, 2)``
    in row-major order."""
    v, u = torch.meshgrid(
        torch.arange(H, dtype=dtype, device=device),
        torch.arange(W, dtype=dtype, device=device),
        indexing="ij",
    )
    return torch.stack([u, v], -1).reshape(-1, 2)


def unproject_pixels(
    K: torch.Tensor, R: torch.Tensor, t: torch.Tensor, uv: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """World-frame rays through the pixels ``uv`` of ``(..., )`` cameras (module docstring).

    Args:
        K: ``(..., 3, 3)`` pixel intrinsics.
        R: ``(..., 3, 3)`` world-to-camera rotations (OpenCV).
        t: ``(..., 3)`` translations.
        uv: ``(..., P, 2)`` pixel coordinates ``(u, v)`` (leading dimensions broadcast with
            the cameras').

    Returns:
        ``origins (..., P, 3)`` (the camera centres) and directions ``(..., P, 3)`` (not
        normalised: a point at camera depth ``z`` is ``origin + z * direction``).
    """
    check_shape(K, "K", (3, 3))
    check_shape(uv, "uv", (2,))
    uv1 = torch.cat([uv.to(K.dtype), torch.ones_like(uv[..., :1], dtype=K.dtype)], -1)
    d_cam = uv1 @ torch.linalg.inv(K).transpose(-1, -2)  # (..., P, 3)
    d_world = d_cam @ R  # (R^T d)^T = d^T R
    origin = camera_centers(R, t)
    return origin[..., None, :].expand_as(d_world), d_world


def pixel_rays(
    K: torch.Tensor, R: torch.Tensor, t: torch.Tensor, hw: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """World-frame rays through the pixel centres of ``(..., )`` cameras.

    Args:
        K: ``(..., 3, 3)`` pixel intrinsics.
        R: ``(..., 3, 3)`` world-to-camera rotations (OpenCV).
        t: ``(..., 3)`` translations.
        hw: ``(H, W)``.

    Returns:
        ``origins (..., H * W, 3)`` and directions ``(..., H * W, 3)`` (not normalised: a
        point at camera depth ``z`` is ``origin + z * direction``), row-major pixel order.

    >>> import torch
    >>> K = torch.tensor([[10.0, 0, 1.5], [0, 10.0, 1.5], [0, 0, 1]])
    >>> o, d = pixel_rays(K, torch.eye(3), torch.zeros(3), (4, 4))
    >>> [round(x, 3) for x in d[0].tolist()], [round(x, 3) for x in d[5].tolist()]
    ([-0.15, -0.15, 1.0], [-0.05, -0.05, 1.0])
    """
    uv = pixel_grid(int(hw[0]), int(hw[1]), dtype=K.dtype, device=K.device)
    return unproject_pixels(K, R, t, uv)


def ray_box(
    origins: torch.Tensor, directions: torch.Tensor, bound: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Where rays enter and leave the cube ``[-bound, bound]^3`` (slab method).

    Returns:
        ``near, far (...,)`` in units of ``directions``; ``far <= near`` for a ray that misses
        (``near`` is clamped at 0: the cube's part behind the camera is not sampled).

    >>> import torch
    >>> near, far = ray_box(torch.tensor([[0.0, 0, -3]]), torch.tensor([[0.0, 0, 1]]), 1.0)
    >>> near.tolist(), far.tolist()
    ([2.0], [4.0])
    """
    safe = torch.where(directions.abs() < 1e-9, torch.full_like(directions, 1e-9), directions)
    a = (-bound - origins) / safe
    b = (bound - origins) / safe
    near = torch.minimum(a, b).amax(-1).clamp_min(0.0)
    far = torch.maximum(a, b).amin(-1)
    return near, far


def composite(
    sigma: torch.Tensor, rgb: torch.Tensor, deltas: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Volume rendering (NeRF's quadrature) over a white background.

    Args:
        sigma: ``(N, S)`` densities at the S samples of N rays.
        rgb: ``(N, S, 3)`` colours.
        deltas: ``(N, S)`` lengths of the samples' intervals (world units).

    Returns:
        ``colour (N, 3)`` and ``opacity (N,)``: ``sum_k w_k c_k + (1 - sum_k w_k)`` white, with
        ``w_k = T_k (1 - exp(-sigma_k delta_k))`` and ``T_k = prod_{j < k} exp(-sigma_j delta_j)``.

    >>> import torch
    >>> c, a = composite(torch.tensor([[1e9]]), torch.zeros(1, 1, 3), torch.ones(1, 1))
    >>> c.tolist(), a.tolist()  # an opaque black sample
    ([[0.0, 0.0, 0.0]], [1.0])
    """
    tau = sigma * deltas
    alpha = 1.0 - torch.exp(-tau)
    trans = torch.exp(-torch.cumsum(tau, -1) + tau)  # exclusive: T_k
    w = alpha * trans
    opacity = w.sum(-1)
    colour = (w[..., None] * rgb).sum(-2) + (1.0 - opacity)[..., None]
    return colour, opacity


class VoxelField(torch.nn.Module):
    """Density and RGB on a dense ``resolution^3`` grid over ``[-bound, bound]^3``.

    Args:
        resolution: voxels per side.
        bound: half the side of the cube, in world units.
        samples: samples per ray across the cube (stratified in training).

    Attributes:
        density: ``(1, 1, G, G, G)`` raw density (``softplus(raw + DENSITY_SHIFT)``).
        colour: ``(1, 3, G, G, G)`` raw colour (``sigmoid``).
    """

    def __init__(self, resolution: int = 32, bound: float = 0.8, samples: int = 64) -> None:
        super().__init__()
        G = int(resolution)
        self.bound = float(bound)
        self.samples = int(samples)
        self.density = torch.nn.Parameter(torch.zeros(1, 1, G, G, G))
        self.colour = torch.nn.Parameter(torch.zeros(1, 3, G, G, G))

    @property
    def resolution(self) -> int:
        return int(self.density.shape[-1])

    @torch.no_grad()
    def upsample(self, resolution: int) -> None:
        """Grow the grid to ``resolution^3`` by trilinear interpolation (coarse to fine)."""
        size = (int(resolution),) * 3
        for name in ("density", "colour"):
            grid = getattr(self, name)
            new = F.interpolate(grid.data, size=size, mode="trilinear", align_corners=True)
            setattr(self, name, torch.nn.Parameter(new))

    def query(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Density ``(...,)`` and colour ``(..., 3)`` at world points ``(..., 3)`` (zero
        density outside the cube)."""
        shape = points.shape[:-1]
        g = (points / self.bound).reshape(1, -1, 1, 1, 3)  # grid_sample's (x, y, z) = (W, H, D)
        grids = torch.cat([self.density, self.colour], 1)
        out = F.grid_sample(grids, g, mode="bilinear", padding_mode="zeros", align_corners=True)
        out = out.reshape(4, -1).T.reshape(*shape, 4)
        inside = (points.abs() <= self.bound).all(-1)
        sigma = F.softplus(out[..., 0] + DENSITY_SHIFT) * inside
        return sigma, torch.sigmoid(out[..., 1:])

    def render_rays(
        self, origins: torch.Tensor, directions: torch.Tensor, jitter: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Colour ``(N, 3)`` and opacity ``(N,)`` of rays ``origins, directions (N, 3)``.

        The ``samples`` samples split each ray's stretch inside the cube evenly, at the
        midpoints of the intervals (``jitter``: uniformly within each, for training).
        """
        near, far = ray_box(origins, directions, self.bound)
        hit = far > near
        far = torch.where(hit, far, near)
        S = self.samples
        u = torch.arange(S, dtype=origins.dtype, device=origins.device)
        u = u + (torch.rand(len(near), S, device=origins.device) if jitter else 0.5)
        step = (far - near) / S  # (N,)
        z = near[:, None] + step[:, None] * u  # (N, S)
        points = origins[:, None] + z[..., None] * directions[:, None]
        sigma, rgb = self.query(points)
        deltas = (step * directions.norm(dim=-1))[:, None].expand(-1, S)
        return composite(sigma, rgb, deltas)

    def render_image(
        self,
        K: torch.Tensor,
        R: torch.Tensor,
        t: torch.Tensor,
        hw: tuple[int, int],
        chunk: int = 8192,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Render one camera: ``rgb (3, H, W)`` and ``opacity (H, W)``."""
        o, d = pixel_rays(K, R, t, hw)
        parts = [
            self.render_rays(o[i : i + chunk], d[i : i + chunk]) for i in range(0, len(o), chunk)
        ]
        rgb = torch.cat([p[0] for p in parts]).T.reshape(3, *hw)
        return rgb, torch.cat([p[1] for p in parts]).reshape(*hw)

    def total_variation(self) -> torch.Tensor:
        """Mean squared difference of neighbouring raw densities (a smoothness prior)."""
        g = self.density[0, 0]
        return sum(
            ((g.narrow(a, 1, g.shape[a] - 1) - g.narrow(a, 0, g.shape[a] - 1)) ** 2).mean()
            for a in range(3)
        )
