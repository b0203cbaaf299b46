"""Hand-held fly-around orbits: the cameras of one synthetic "video".

Like a CO3D capture, an orbit circles the object once, partly: the arc is drawn uniformly in
180-360 degrees and walked at an uneven speed, the elevation wanders within 5-45 degrees,
the distance breathes, the look-at target is jittered off the object's centre, the camera
rolls a little, and the start azimuth and direction are random. So the index of a frame, or the
spacing between two indices, says little about their poses. The field of view is drawn per
sequence (40-60 degrees across the shorter image side); distances are set so the object
(size ~1) fills a good part of the frame.

Cameras are OpenCV world-to-camera (``x_cam = R x + t``), world +z up. ``K`` belongs to one
image size; :meth:`Orbit.at_size` gives the same cameras for another size (same field of view),
with OpenCV's pixel centres at integers (principal point ``((W - 1) / 2, (H - 1) / 2)``).

>>> orbit = sample_orbit(seed=0, n_frames=100, image_size=128)
>>> orbit.K.shape, orbit.R.shape, orbit.t.shape
(torch.Size([100, 3, 3]), torch.Size([100, 3, 3]), torch.Size([100, 3]))
>>> K, R, t = orbit  # unpacks like a tuple
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np
import torch

from ..cameras import crop_resize_intrinsics, look_at

__all__ = ["Orbit", "sample_orbit", "image_hw", "OBJECT_RADIUS"]

OBJECT_RADIUS = 0.62  # typical bounding radius of a normalized object (largest side 1)


def image_hw(image_size) -> tuple[int, int]:
    """``(H, W)`` from an int or a pair; raises ``ValueError`` for non-positive sizes."""
    if isinstance(image_size, (int, np.integer)):
        hw = (int(image_size), int(image_size))
    else:
        hw = tuple(int(x) for x in image_size)
    if len(hw) != 2 or min(hw) <= 0:
        raise ValueError(f"image_size must be a positive int or (H, W), got {image_size!r}")
    return hw  # type: ignore[return-value]


@dataclass
class Orbit:
    """Cameras of one sequence.

    Attributes:
        K: ``(F, 3, 3)`` intrinsics in pixels for ``image_size``.
        R: ``(F, 3, 3)``, t: ``(F, 3)`` OpenCV world-to-camera poses.
        image_size: ``(H, W)`` that ``K`` belongs to.
        fov_deg: field of view across the shorter side.
    """

    K: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor
    image_size: tuple[int, int]
    fov_deg: float

    def __iter__(self):
        return iter((self.K, self.R, self.t))

    def __len__(self) -> int:
        return self.R.shape[0]

    def at_size(self, image_size) -> Orbit:
        """The same cameras with ``K`` for another ``image_size`` (same field of view)."""
        H, W = image_hw(image_size)
        h0, w0 = self.image_size
        if (H, W) == (h0, w0):
            return self
        box = torch.tensor([0.0, 0.0, w0, h0], dtype=self.K.dtype)
        K = crop_resize_intrinsics(self.K, box.expand(len(self), 4), (H, W))
        return Orbit(K, self.R, self.t, (H, W), self.fov_deg)

    def subset(self, frames) -> Orbit:
        """The orbit restricted to ``frames`` (indices or a boolean mask)."""
        idx = torch.as_tensor(frames, dtype=torch.long) if not isinstance(frames, slice) else frames
        return Orbit(self.K[idx], self.R[idx], self.t[idx], self.image_size, self.fov_deg)


def _smooth_noise(
    rng: np.random.Generator, tau: np.ndarray, n_waves: int = 3, max_cycles: float = 3.0
) -> np.ndarray:
    """A smooth random curve over ``tau`` in [0, 1], roughly in [-1, 1]."""
    out = np.zeros_like(tau)
    for _ in range(n_waves):
        f = rng.uniform(0.3, max_cycles)
        out += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * f * tau + rng.uniform(0, 2 * np.pi))
    return out / n_waves * 1.6


def sample_orbit(seed: int, n_frames: int = 100, image_size=128) -> Orbit:
    """Draw a hand-held orbit of ``n_frames`` cameras around an object at the origin.

    Args:
        seed: any integer; the same arguments give the same orbit (frames are a function of
            the seed and their position in time, so a longer orbit is a denser video).
        n_frames: number of frames (>= 1).
        image_size: ``int`` or ``(H, W)`` that the returned ``K`` is for.

    Returns:
        An :class:`Orbit` (``K, R, t = orbit`` unpacks it).
    """
    if int(n_frames) < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    H, W = image_hw(image_size)
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(b"orbit")])
    tau = np.linspace(0.0, 1.0, int(n_frames))
    fov = rng.uniform(40.0, 60.0)
    arc = np.deg2rad(rng.uniform(180.0, 360.0)) * rng.choice([-1.0, 1.0])
    # Uneven speed: azimuth is the normalized integral of a positive, wavy speed.
    fine = np.linspace(0.0, 1.0, 1001)
    speed = np.clip(1.0 + 0.6 * _smooth_noise(rng, fine), 0.25, None)
    progress = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2)])
    azimuth = rng.uniform(0, 2 * np.pi) + arc * np.interp(tau, fine, progress / progress[-1])
    el_mid, el_amp = rng.uniform(12.0, 38.0), rng.uniform(4.0, 12.0)
    elevation = np.deg2rad(np.clip(el_mid + el_amp * _smooth_noise(rng, tau), 5.0, 45.0))
    fill = rng.uniform(0.55, 0.8)  # bounding circle radius over half the shorter side
    base = OBJECT_RADIUS / (fill * math.tan(math.radians(fov) / 2))
    radius = base * (1.0 + 0.12 * _smooth_noise(rng, tau))
    target = 0.06 * np.stack([_smooth_noise(rng, tau) for _ in range(3)], 1)
    target[:, 2] *= 0.5
    roll = np.deg2rad(4.0) * _smooth_noise(rng, tau)

    eye = radius[:, None] * np.stack(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ],
        1,
    )
    R, _ = look_at(torch.tensor(eye), torch.tensor(target))
    c, s = np.cos(roll), np.sin(roll)
    z, o = np.zeros_like(roll), np.ones_like(roll)
    R_roll = torch.tensor(
        np.stack([np.stack([c, -s, z], 1), np.stack([s, c, z], 1), np.stack([z, z, o], 1)], 1)
    )
    R = R_roll @ R  # roll about the optical axis
    t = -(R @ torch.tensor(eye)[:, :, None])[:, :, 0]
    f = (min(H, W) / 2) / math.tan(math.radians(fov) / 2)
    K = torch.zeros(len(tau), 3, 3, dtype=torch.float64)
    K[:, 0, 0], K[:, 1, 1] = f, f
    K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = (W - 1) / 2, (H - 1) / 2, 1.0
    return Orbit(K.float(), R.float(), t.float(), (H, W), float(fov))
