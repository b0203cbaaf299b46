"""A synthetic sequence: one scene and one orbit, rendered lazily, a few frames at a time.

>>> seq = make_sequence("chair", seed=3, n_frames=100, image_size=128)
>>> out = seq.render([0, 50, 99], image_size=32)  # only 3 of the 100 frames, at 32 x 32
>>> out["rgb"].shape, out["K"].shape
(torch.Size([3, 3, 32, 32]), torch.Size([3, 3, 3]))
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .orbits import Orbit, image_hw, sample_orbit
from .render import render
from .scene import Scene, sample_scene

__all__ = ["Sequence", "make_sequence"]


@dataclass
class Sequence:
    """A scene and the orbit around it; images are rendered only when asked for.

    Attributes:
        category, seed: what it was drawn from.
        scene: the object, its textures and surroundings.
        orbit: the cameras (``K`` for ``orbit.image_size``).
    """

    category: str
    seed: int
    scene: Scene
    orbit: Orbit

    @property
    def n_frames(self) -> int:
        return len(self.orbit)

    @property
    def image_size(self) -> tuple[int, int]:
        return self.orbit.image_size

    def cameras(self, frame_indices=None, image_size=None) -> Orbit:
        """The cameras of some frames (default all), with ``K`` for ``image_size``."""
        orbit = self.orbit if image_size is None else self.orbit.at_size(image_size)
        if frame_indices is None:
            return orbit
        idx = torch.as_tensor(frame_indices, dtype=torch.long).reshape(-1)
        if idx.numel() and (idx.min() < 0 or idx.max() >= self.n_frames):
            raise ValueError(f"frame indices must be in [0, {self.n_frames}), got {idx.tolist()}")
        return orbit.subset(idx)

    def render(
        self,
        frame_indices=None,
        image_size=None,
        supersample: int = 1,
        device: str | torch.device = "cpu",
    ) -> dict[str, torch.Tensor]:
        """Render some frames.

        Args:
            frame_indices: ``(C,)`` indices into the orbit (default all frames).
            image_size: ``int`` or ``(H, W)``; default the orbit's. ``K`` scales with it
                (same field of view at any resolution).
            supersample: see :func:`~.render.render`.
            device: where to render.

        Returns:
            :func:`~.render.render`'s dict plus ``"K" (C, 3, 3)``, ``"R" (C, 3, 3)``,
            ``"t" (C, 3)`` and ``"frame_indices" (C,)``.
        """
        size = self.image_size if image_size is None else image_hw(image_size)
        cams = self.cameras(frame_indices, size)
        idx = (
            torch.arange(self.n_frames)
            if frame_indices is None
            else torch.as_tensor(frame_indices, dtype=torch.long).reshape(-1)
        )
        out = render(
            self.scene, cams.K.to(device), cams.R, cams.t, size, supersample, frame_ids=idx
        )
        out.update(K=cams.K, R=cams.R, t=cams.t, frame_indices=idx)
        return out


def make_sequence(
    category: str, seed: int, n_frames: int = 100, image_size=128, background: str = "world"
) -> Sequence:
    """Draw the scene and orbit of one sequence (nothing is rendered yet).

    Args:
        category: one of ``CATEGORIES``.
        seed: any integer; same arguments, same sequence.
        n_frames: frames in the orbit.
        image_size: ``int`` or ``(H, W)`` of the orbit's ``K``.
        background: ``"world"``, ``"plain"`` or ``"random"``.
    """
    scene = sample_scene(category, seed, background)
    return Sequence(category, int(seed), scene, sample_orbit(seed, n_frames, image_size))
