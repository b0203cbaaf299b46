"""An easy, exactly known scene for the classical baselines: a textured room corner.

Three orthogonal planes (the floor ``z = 0`` and the walls ``x = 0``, ``y = 0``, each a
square of side ``L``) carry multi-octave value noise (rich, never repeating: SIFT's best
case), seen by cameras that look at a point above the floor from a narrow range of
azimuths. Rendered by exact ray casting at any size in well under a second.
"""

from __future__ import annotations

import functools
import math

import skimage.data
import torch
import torch.nn.functional as F

from sparsepose_lite.cameras import intrinsics_matrix, look_at

L = 4.0
TARGET = (1.0, 1.0, 0.6)
PHOTOS = ("astronaut", "coffee", "rocket", "chelsea")


@functools.lru_cache(maxsize=8)
def noise_texture(seed: int, size: int = 1024, octaves: int = 8) -> torch.Tensor:
    """``(3, size, size)`` in [0, 1]: one of scikit-image's photographs (chosen by ``seed``),
    with multi-octave value noise on top for fine detail."""
    g = torch.Generator().manual_seed(seed)
    tex = torch.zeros(1, 3, size, size)
    for o in range(octaves):
        n = 4 * 2**o
        grid = torch.rand(1, 3, n, n, generator=g)
        tex += F.interpolate(grid, size=(size, size), mode="bicubic", align_corners=False) / 1.3**o
    tex = tex - tex.amin(dim=(2, 3), keepdim=True)
    tex = tex / tex.amax(dim=(2, 3), keepdim=True)
    photo = getattr(skimage.data, PHOTOS[seed % len(PHOTOS)])()
    photo = torch.from_numpy(photo).permute(2, 0, 1)[None].float() / 255.0
    photo = F.interpolate(
        photo, size=(size, size), mode="bilinear", align_corners=False, antialias=True
    )
    return (0.7 * photo + 0.3 * tex)[0].clamp(0, 1)  # cached: callers must not modify it


def corner_cameras(
    n_views: int,
    spread_deg: float = 30.0,
    distance: float = 4.0,
    elevation_deg: float = 30.0,
    seed: int = 0,
    shuffle: bool = True,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``R (n, 3, 3)``, ``t (n, 3)``: azimuths evenly over ``45 +- spread/2`` degrees, shuffled
    (with ``seed``) unless ``shuffle=False``."""
    az = torch.deg2rad(
        45.0 + torch.linspace(-spread_deg / 2, spread_deg / 2, n_views, dtype=torch.float64)
    )
    if shuffle:
        az = az[torch.randperm(n_views, generator=torch.Generator().manual_seed(seed))]
    el = math.radians(elevation_deg)
    target = torch.tensor(TARGET, dtype=torch.float64)
    eye = target + distance * torch.stack(
        [
            math.cos(el) * torch.cos(az),
            math.cos(el) * torch.sin(az),
            torch.full_like(az, math.sin(el)),
        ],
        -1,
    )
    return look_at(eye, target.expand_as(eye))


def render_corner(
    R: torch.Tensor, t: torch.Tensor, image_size: int = 512, fov_deg: float = 55.0, seed: int = 0
) -> dict[str, torch.Tensor]:
    """Render the corner: ``images (n, 3, S, S)`` in [0, 1] and ``K (n, 3, 3)``."""
    S = image_size
    f = (S / 2) / math.tan(math.radians(fov_deg) / 2)
    K = intrinsics_matrix(f, f, (S - 1) / 2, (S - 1) / 2).double()
    textures = [noise_texture(seed * 10 + k) for k in range(3)]
    v, u = torch.meshgrid(
        torch.arange(S, dtype=torch.float64), torch.arange(S, dtype=torch.float64), indexing="ij"
    )
    pix = torch.stack([u, v, torch.ones_like(u)], -1).reshape(-1, 3)
    d_cam = pix @ torch.linalg.inv(K).T
    images = []
    for Ri, ti in zip(R.double(), t.double(), strict=True):
        d = d_cam @ Ri  # world directions (rows of R^T d)
        o = -(Ri.T @ ti)
        best = torch.full((len(d),), math.inf, dtype=torch.float64)
        rgb = torch.full((len(d), 3), 0.5, dtype=torch.float64)
        for axis in range(3):  # the plane x_axis = 0
            s = -o[axis] / d[:, axis]
            X = o + s[:, None] * d
            others = [a for a in range(3) if a != axis]
            uv = X[:, others] / L
            ok = (s > 0) & (uv >= 0).all(1) & (uv <= 1).all(1) & (s < best)
            grid = (uv * 2 - 1).float().reshape(1, 1, -1, 2)
            col = F.grid_sample(textures[axis][None], grid, align_corners=False)[0, :, 0].T.double()
            rgb = torch.where(ok[:, None], col, rgb)
            best = torch.where(ok, s, best)
        images.append(rgb.reshape(S, S, 3).permute(2, 0, 1).float())
    return {"images": torch.stack(images), "K": K.float().expand(len(R), 3, 3).clone()}


def corner_problem(
    n_views: int = 5, spread_deg: float = 30.0, image_size: int = 512, seed: int = 0
) -> dict:
    """Images, K and ground-truth ``R``, ``t`` of ``n_views`` cameras around the corner."""
    R, t = corner_cameras(n_views, spread_deg, seed=seed)
    out = render_corner(R, t, image_size, seed=seed)
    out.update(R=R, t=t)
    return out
