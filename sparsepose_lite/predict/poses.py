"""What ``predict`` returns: :class:`PredictedPoses`, one :class:`PhotoCamera` per photo
(made by :func:`~.run.predict_folder`, written by :mod:`~.exports` and :mod:`~.picture`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["PhotoCamera", "PredictedPoses"]


@dataclass(frozen=True)
class PhotoCamera:
    """One photo's camera.

    Attributes:
        file: the photo.
        size: ``(H, W)`` of the photo as stored.
        K: ``(3, 3)`` float64 pixel intrinsics of the photo as stored (OpenCV's grid).
        R: ``(3, 3)`` float64 world-to-camera rotation (OpenCV: ``x_cam = R @ x_world + t``).
        t: ``(3,)`` float64 translation.
        registered: ``False`` when the method could not place this camera (``R``, ``t`` then
            hold ``I`` and ``0`` and mean nothing).
        intrinsics_from: where ``K`` came from (``"--fov 50"``, ``"EXIF ..."``).
        warning: why this camera's pose is a guess though placed (``""``: none), e.g. the
            ground search matched nothing in its photo.
        confidence: how sure a learned method is of this camera, in [0, 1]
            (:mod:`sparsepose_lite.model.confidence`); ``None`` for the other methods.
        flagged: ``True`` when ``confidence`` is below the method's threshold: the pose is
            kept, but on synthetic sequences most such cameras were wrong.
    """

    file: Path
    size: tuple[int, int]
    K: torch.Tensor
    R: torch.Tensor
    t: torch.Tensor
    registered: bool = True
    intrinsics_from: str = ""
    warning: str = ""
    confidence: float | None = None
    flagged: bool = False


@dataclass
class PredictedPoses:
    """The poses of C photos of one object, in one world frame of the method's choosing (the
    learned methods: the canonical frame, photo 0 at ``R = I, t = 0``; ``docs/conventions.md``,
    "Canonical frame").

    Attributes:
        cameras: one :class:`PhotoCamera` per photo, in the order given.
        method: the registry name of the method.
        guesses: one line per guess made (no masks, ...).
        notes: one line per other thing done to the input (downscaled, padded, ...).
        checkpoint: ``{"path", "sha256", "shipped"}`` of a learned method's weights, or None.
        seconds: the method's wall-clock time.
        info: the method's diagnostics.
        thumbnails: one small ``(h, w, 3)`` uint8 image per photo, for ``cameras.png``.
        confidence_threshold: the confidence below which a camera is flagged (``None``: the
            method gives no confidence).
    """

    cameras: list[PhotoCamera]
    method: str
    guesses: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    checkpoint: dict[str, Any] | None = None
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    thumbnails: list[np.ndarray] = field(default_factory=list, repr=False)
    confidence_threshold: float | None = None

    @property
    def K(self) -> torch.Tensor:
        """``(C, 3, 3)``."""
        return torch.stack([c.K for c in self.cameras])

    @property
    def R(self) -> torch.Tensor:
        """``(C, 3, 3)``."""
        return torch.stack([c.R for c in self.cameras])

    @property
    def t(self) -> torch.Tensor:
        """``(C, 3)``."""
        return torch.stack([c.t for c in self.cameras])

    @property
    def flagged(self) -> list[PhotoCamera]:
        """The cameras below the confidence threshold, in order."""
        return [c for c in self.cameras if c.flagged]

    @property
    def registered(self) -> torch.Tensor:
        """``(C,)`` bool."""
        return torch.tensor([c.registered for c in self.cameras], dtype=torch.bool)
