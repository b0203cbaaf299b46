"""Full frames for the methods that read whole images (COLMAP, OpenCV), at the size each asks.

A root written by ``sparsepose-lite generate`` stores its frames at one size (often small).
When a method asks for larger frames, the frames are re-rendered from the synthetic world at
that size (:func:`sparsepose_lite.data.generate.world_sequence`), and the world's cameras are
checked against the root's annotations. Frames of any other root are read as stored and
resized down where they are larger than asked (with a warning, once, where they are smaller).
Intrinsics follow the images (``docs/conventions.md``, "Pixel grid").
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..data.co3d import load_image
from ..data.generate import world_sequence
from ..files import read_json

# torch and data.crops (which imports torch) load inside the functions: this module is read by
# --help (sparsepose_lite.cli), which answers without torch.


class FrameSource:
    """Full frames of a CO3D-format root at a requested size.

    Args:
        root: the root; if it holds a ``generate_<split>.json`` (``generate``'s settings), its
            frames can be re-rendered at any size.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.manifest = None
        for split in ("test", "train"):
            p = self.root / f"generate_{split}.json"
            if p.is_file():
                self.manifest = read_json(p)
                break
        self._warned = False

    def frames(self, seq, positions: Sequence[int], size: int | None) -> tuple[Any, Any]:
        """Frames ``positions`` of ``seq`` with their intrinsics.

        Args:
            seq: a :class:`~sparsepose_lite.data.co3d.SequenceIndex` of the root.
            positions: indices into ``seq.frames``.
            size: the shorter side wanted (``None``: as stored).

        Returns:
            ``images (C, 3, H', W')`` float in [0, 1] and ``K (C, 3, 3)`` float64 pixels.
        """
        recs = [seq.frames[int(i)] for i in positions]
        stored = min(min(r.image_size_hw) for r in recs)
        size = stored if size is None else int(size)
        if stored < size:
            rendered = self._rendered(seq, positions, size)
            if rendered is not None:
                return rendered
            if not self._warned:
                warnings.warn(
                    f"{self.root}: frames are stored at {stored} px, smaller than the {size} px "
                    "a method asked for, and cannot be re-rendered; using them as stored",
                    stacklevel=2,
                )
                self._warned = True
        return self._stored(seq, positions, size if stored >= size else None)

    def _rendered(self, seq, positions: Sequence[int], size: int):
        """The frames re-rendered from the world at ``size``; ``None``: not a generated root."""
        import torch

        if self.manifest is None:
            return None
        world_seq = world_sequence(self.manifest, seq.category, seq.sequence_name, size)
        if world_seq is None:
            return None
        idx = [seq.frames[int(i)].frame_number - 1 for i in positions]  # generate counts from 1
        with torch.no_grad():
            out = world_seq.render(idx, image_size=size)
        R_ann, t_ann = seq.R[list(positions)], seq.t[list(positions)]
        if not (
            torch.allclose(out["R"].double(), R_ann, atol=1e-4)
            and torch.allclose(out["t"].double(), t_ann, atol=1e-3)
        ):
            raise ValueError(
                f"{self.root}/{seq.category}/{seq.sequence_name}: the world's cameras differ "
                "from the annotations, so frames cannot be re-rendered (was the root written by "
                "another version of the world?)"
            )
        return out["rgb"].float().clamp(0, 1), out["K"].double()

    def _stored(self, seq, positions: Sequence[int], size: int | None):
        """The stored frames, the shorter side resized to ``size`` (``None``: as stored)."""
        import torch

        from ..data.crops import resize_frame

        images, Ks = [], []
        for i in positions:
            r = seq.frames[int(i)]
            img = torch.from_numpy(load_image(self.root / r.image_path).copy())
            img = img.permute(2, 0, 1).float() / 255.0
            s = 1.0 if size is None else size / min(img.shape[-2:])
            img, K = resize_frame(img, seq.K[int(i)], s)
            images.append(img)
            Ks.append(K)
        if len({tuple(x.shape) for x in images}) != 1:
            raise ValueError(f"{seq.category}/{seq.sequence_name}: frames of different sizes")
        return torch.stack(images), torch.stack(Ks)
