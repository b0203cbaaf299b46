"""A tiny analytic stand-in for :mod:`sparsepose_lite.world` with the same API.

One textured sphere per sequence, seen from an orbit; rendered by exact ray casting, so every
pixel's 3D point and colour are known: ``colour(X) = 0.5 + 0.4 sin(4 X + phase)``. The tests
use it to check the writer, the reader and the crops independently of the real world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from sparsepose_lite.cameras import look_at

CATEGORIES = ("ball", "bead", "globe")
TRAIN_CATEGORIES = ("ball", "bead")
TEST_CATEGORIES = ("globe",)
PHASE = torch.tensor([0.0, 1.0, 2.0])


def colour(X: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` world points -> ``(..., 3)`` RGB."""
    return 0.5 + 0.4 * torch.sin(4.0 * X + PHASE.to(X.dtype))


@dataclass
class Orbit:
    K: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor


class Sequence:
    def __init__(
        self, category: str, seed: int, n_frames: int, image_size: int, background: str
    ) -> None:
        g = torch.Generator().manual_seed(seed)
        u = torch.rand(4, generator=g, dtype=torch.float64)
        self.center = torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64)
        self.radius = 0.4 + 0.2 * float(u[0])
        arc = math.pi * (1.0 + float(u[1]))
        az = float(u[2]) * 2 * math.pi + torch.linspace(0, arc, n_frames, dtype=torch.float64)
        elev = 0.3 + 0.3 * torch.sin(torch.linspace(0, 3.0, n_frames, dtype=torch.float64))
        dist = 2.4 + 0.4 * torch.cos(torch.linspace(0, 2.0, n_frames, dtype=torch.float64))
        eye = torch.stack(
            [
                dist * torch.cos(elev) * torch.cos(az),
                dist * torch.cos(elev) * torch.sin(az),
                dist * torch.sin(elev),
            ],
            -1,
        )
        # look a little off the centre, so crops sometimes run past the image border
        target = torch.stack(
            [0.35 * torch.sin(az * 3), 0.35 * torch.cos(az * 2), torch.zeros_like(az)], -1
        )
        R, t = look_at(
            eye, target, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand_as(eye)
        )
        f = 1.1 * image_size
        c = (image_size - 1) / 2
        K = torch.tensor([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]], dtype=torch.float64).expand(
            n_frames, 3, 3
        )
        self.orbit = Orbit(K.float().clone(), R.float().clone(), t.float().clone())
        self.image_size = image_size
        self.background = background

    def render(self, frame_indices, image_size=None) -> dict:
        if image_size not in (None, self.image_size):
            raise ValueError("the fake world renders only at its own size")
        idx = torch.as_tensor(list(frame_indices))
        K, R, t = (x[idx].double() for x in (self.orbit.K, self.orbit.R, self.orbit.t))
        S = self.image_size
        v, u = torch.meshgrid(
            torch.arange(S, dtype=torch.float64),
            torch.arange(S, dtype=torch.float64),
            indexing="ij",
        )
        pix = torch.stack([u, v, torch.ones_like(u)], -1).reshape(-1, 3)  # pixel centres
        d_cam = pix @ torch.linalg.inv(K).transpose(-1, -2)  # (N, P, 3), z = 1
        d = d_cam @ R  # world directions: R^T d_cam, as rows
        o = -(R.transpose(-1, -2) @ t[..., None])[..., 0]  # centres (N, 3)
        oc = o[:, None, :] - self.center
        a = (d * d).sum(-1)
        b = 2 * (d * oc).sum(-1)
        cc = (oc * oc).sum(-1) - self.radius**2
        disc = b * b - 4 * a * cc
        hit = disc > 0
        s = (-b - torch.sqrt(disc.clamp_min(0))) / (2 * a)  # = camera-frame depth (d_cam z = 1)
        X = o[:, None, :] + s[..., None] * d
        rgb = torch.where(hit[..., None], colour(X), torch.full_like(X, 0.1))
        depth = torch.where(hit, s, torch.zeros_like(s))
        N = len(idx)
        return {
            "rgb": rgb.reshape(N, S, S, 3).permute(0, 3, 1, 2).float(),
            "mask": hit.reshape(N, 1, S, S),
            "depth": depth.reshape(N, 1, S, S).float(),
        }


def make_sequence(
    category: str, seed: int, n_frames: int = 100, image_size: int = 128, background: str = "world"
) -> Sequence:
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}")
    return Sequence(category, seed, n_frames, image_size, background)


def real_world_available() -> bool:
    """Whether :mod:`sparsepose_lite.world` (the real one) can be imported."""
    try:
        import sparsepose_lite.world as w

        return hasattr(w, "make_sequence")
    except ImportError:
        return False
