"""Torch datasets of C-view samples: one for any CO3D-format root, one rendering on the fly.

Each item is one sequence's C views, as a dict (``S`` = ``image_size``)::

    images       (C, 3, S, S) float32 in [0, 1], a square crop around the object, resized
    masks        (C, 1, S, S) float32 foreground probability, cropped the same way
    K            (C, 3, 3)    intrinsics of the crop (pixels, OpenCV)
    R, t         (C, 3, 3), (C, 3) OpenCV world-to-camera, in the dataset's world frame
    R_canonical, t_canonical   the same cameras in the canonical frame (camera 0 at identity,
                 principal-ray intersection at distance 1;
                 :func:`sparsepose_lite.cameras.canonicalize`)
    boxes        (C, 4) float32 crop boxes (x0, y0, x1, y1) in the source image, pixel edges
    frame_indices (C,) int64 positions in the sequence's frame list (sorted by frame number)
    frame_numbers (C,) int64 CO3D frame numbers
    category, sequence_name   str

The C views come in a shuffled order (fixed per sequence in evaluation) so frame order says
nothing about the poses; camera 0 of the canonical frame is the first view of that order.

Sampling: ``mode="train"`` draws C uniformly in ``num_views = (lo, hi)`` and the frames at
random (``frame_window=w`` limits them to w consecutive frames: short baselines for a
curriculum; ``None``, the whole orbit, is the default); call :meth:`set_epoch` each epoch for
fresh draws. ``mode="eval"`` uses RelPose's "uniform" protocol: C evenly spaced frames with a
start offset and a view order drawn from a fixed per-sequence seed, so every run sees the same
views. :func:`collate` pads a batch of mixed C and adds a ``view_mask (B, C)``.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

import sparsepose_lite.world as world

from . import co3d
from .crops import assemble_views, crop_nearest, whole_frames
from .crops import crop_resize as crop_resize  # re-exported: importable from here as before
from .crops import square_box as square_box
from .windows import check_frame_window

MODES = ("train", "eval")
PROTOCOLS = ("random", "uniform")


def _world():
    return world


def stable_hash(text: str) -> int:
    """A 63-bit hash of ``text`` that is the same in every process (unlike ``hash``)."""
    return int.from_bytes(hashlib.sha1(text.encode()).digest()[:8], "little") >> 1


def sample_frame_indices(
    num_frames: int,
    num_views: int,
    rng: np.random.Generator,
    protocol: str = "uniform",
    frame_window: int | Sequence[int | None] | None = None,
) -> np.ndarray:
    """Sorted indices of ``num_views`` distinct frames out of ``num_frames``.

    ``"uniform"`` (RelPose's evaluation protocol): evenly spaced, ``floor(o + k F / C)`` with
    the offset ``o`` uniform in ``[0, F / C)``. ``"random"``: a uniform random subset, within a
    random window of ``frame_window`` consecutive frames if given (``None``: the whole orbit).
    A sequence of windows is a mix: each draw picks one of them uniformly (``None`` in it = the
    whole orbit; repeat an entry to weight it), so a curriculum can widen the baselines and
    keep the short ones (:func:`sparsepose_lite.data.windows.check_frame_window`).

    >>> sample_frame_indices(100, 4, np.random.default_rng(0)).tolist()
    [15, 40, 65, 90]
    >>> idx = sample_frame_indices(100, 3, np.random.default_rng(0), "random", (6, None))
    >>> len(idx), bool((np.diff(idx) > 0).all())
    (3, True)
    """
    if not 1 <= num_views <= num_frames:
        raise ValueError(
            f"cannot draw {num_views} distinct views from a sequence of {num_frames} frames"
        )
    if protocol == "uniform":
        step = num_frames / num_views
        offset = rng.uniform(0.0, step)
        idx = np.floor(offset + step * np.arange(num_views)).astype(np.int64)
        return np.minimum(idx, num_frames - 1)
    if protocol == "random":
        frame_window = check_frame_window(frame_window)
        if isinstance(frame_window, tuple):  # a mix: one window per draw
            mix = frame_window
            frame_window = mix[int(rng.integers(len(mix)))] if len(mix) > 1 else mix[0]
        w = (
            num_frames
            if frame_window is None
            else min(max(int(frame_window), num_views), num_frames)
        )
        start = int(rng.integers(0, num_frames - w + 1))
        return np.sort(start + rng.choice(w, size=num_views, replace=False)).astype(np.int64)
    raise ValueError(f"unknown protocol {protocol!r}; use one of {PROTOCOLS}")


class _Sampler:
    """Shared sampling logic: number of views, frame indices, view order."""

    def _init_sampling(self, num_views, mode, protocol, seed, frame_window, crop_jitter) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        lo, hi = (num_views, num_views) if isinstance(num_views, int) else tuple(num_views)
        if not 2 <= lo <= hi:
            raise ValueError(
                "num_views must be an int >= 2 or a range (lo, hi) with 2 <= lo <= hi, "
                f"got {num_views}"
            )
        self.num_views = (int(lo), int(hi))
        self.mode = mode
        self.protocol = protocol or ("random" if mode == "train" else "uniform")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
        self.seed = int(seed)
        self.frame_window = check_frame_window(frame_window)
        if not 0.0 <= crop_jitter < 0.5:
            raise ValueError(f"crop_jitter must be in [0, 0.5), got {crop_jitter}")
        self.crop_jitter = float(crop_jitter) if mode == "train" else 0.0  # never in eval
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Training draws depend on (seed, index, epoch): call this each epoch for new draws."""
        self.epoch = int(epoch)

    def _rng(self, index: int, key: str) -> np.random.Generator:
        if self.mode == "eval":  # fixed per sequence: every run sees the same views
            return np.random.default_rng([self.seed, stable_hash(key)])
        return np.random.default_rng([self.seed, int(index), self.epoch])

    def _draw(self, rng: np.random.Generator, num_frames: int) -> np.ndarray:
        lo, hi = self.num_views
        C = int(rng.integers(lo, hi + 1)) if hi > lo else lo
        C = min(C, num_frames)
        idx = sample_frame_indices(num_frames, C, rng, self.protocol, self.frame_window)
        return idx[rng.permutation(C)]


class CO3DDataset(_Sampler, torch.utils.data.Dataset):
    """C views of one sequence per item, from any CO3D-format root (synthetic or real CO3D).

    Args:
        root: the dataset root.
        categories: categories to read (default: every category folder with annotations).
        num_views: C, an int or an inclusive range ``(lo, hi)`` drawn per item.
        image_size: side S of the square crops.
        mode: ``"train"`` (random draws, :meth:`set_epoch`) or ``"eval"`` (fixed per sequence).
        protocol: ``"random"`` or ``"uniform"``; default ``"random"`` for train, ``"uniform"``
            for eval.
        seed: base seed of all draws.
        margin: crop side = mask box side times ``1 + margin``.
        crop_jitter: train-mode crop augmentation (see :func:`square_box`); off in eval.
        subset_name, splits: keep only the frames of ``set_lists_<subset_name>.json`` in these
            splits (e.g. ``"synthetic", ("train",)``).
        frame_window: train draws come from this many consecutive frames (short baselines), or
            from one of several windows per draw (a mix; see :func:`sample_frame_indices`);
            ``None``: the whole orbit.
        load_depth: also return ``depths (C, 1, S, S)`` (nearest-neighbour crops; 0 = none).
        check_files: fail at construction if any image file is missing.

    Sequences with fewer frames than the smallest C are left out (with a warning).

    >>> ds = CO3DDataset("data/synthetic/sample", num_views=5, image_size=64)  # doctest: +SKIP
    >>> ds[0]["images"].shape  # doctest: +SKIP
    torch.Size([5, 3, 64, 64])
    """

    def __init__(
        self,
        root: str | Path,
        categories: list[str] | None = None,
        num_views: int | tuple[int, int] = (3, 9),
        image_size: int = 224,
        mode: str = "train",
        protocol: str | None = None,
        seed: int = 0,
        margin: float = 0.1,
        crop_jitter: float = 0.0,
        subset_name: str | None = None,
        splits: tuple[str, ...] | None = None,
        frame_window: int | Sequence[int | None] | None = None,
        load_depth: bool = False,
        check_files: bool = True,
        mask_threshold: float = 0.4,
    ) -> None:
        self._init_sampling(num_views, mode, protocol, seed, frame_window, crop_jitter)
        self.root = Path(root)
        self.image_size = int(image_size)
        self.margin = float(margin)
        self.mask_threshold = float(mask_threshold)
        self.load_depth = load_depth
        available = co3d.list_categories(self.root)
        cats = list(categories) if categories else available
        missing = [c for c in cats if c not in available]
        if missing:
            raise FileNotFoundError(
                f"{self.root}: no {co3d.FRAME_ANNOTATIONS} for categories {missing} "
                f"(found: {available})"
            )
        if not cats:
            raise FileNotFoundError(
                f"{self.root}: no category folder with a {co3d.FRAME_ANNOTATIONS}"
            )
        self.sequences: list[co3d.SequenceIndex] = []
        short = []
        for c in cats:
            for s in co3d.load_category(self.root, c, subset_name, splits, check_files=check_files):
                (self.sequences if len(s) >= self.num_views[0] else short).append(s)
        if short:
            warnings.warn(
                f"{self.root}: {len(short)} sequence(s) with fewer than {self.num_views[0]} "
                "frames left out "
                f"(e.g. {short[0].category}/{short[0].sequence_name})",
                stacklevel=2,
            )
        if not self.sequences:
            raise ValueError(
                f"{self.root}: no sequence with at least {self.num_views[0]} usable frames"
            )

    def __len__(self) -> int:
        return len(self.sequences)

    def _load_view(
        self, rec: co3d.FrameRecord
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        path = self.root / rec.image_path
        rgb = co3d.load_image(path, "image.path")
        co3d.check_image_size(rgb.shape[:2], rec, path)
        image = torch.from_numpy(rgb.copy()).permute(2, 0, 1).float() / 255.0
        if rec.mask_path:
            mpath = self.root / rec.mask_path
            m = co3d.load_mask(mpath, "mask.path")
            co3d.check_image_size(m.shape, rec, mpath, "mask")
            mask = torch.from_numpy(m)[None]
        else:
            mask = torch.ones(1, *rgb.shape[:2])
        depth = None
        if self.load_depth:
            if not rec.depth_path:
                raise ValueError(
                    f"{path}: load_depth=True but the frame has no depth (field depth is null)"
                )
            dpath = self.root / rec.depth_path
            d = co3d.load_depth(dpath, rec.depth_scale_adjustment, "depth.path")
            co3d.check_image_size(d.shape, rec, dpath, "depth map")
            depth = torch.from_numpy(d)[None]
        return image, mask, depth

    def __getitem__(self, index: int) -> dict[str, Any]:
        seq = self.sequences[index]
        rng = self._rng(index, f"{seq.category}/{seq.sequence_name}")
        return self.views_at(index, self._draw(rng, len(seq)), rng)

    def views_at(
        self, index: int, positions: Sequence[int], rng: np.random.Generator | None = None
    ) -> dict[str, Any]:
        """The sample of sequence ``index`` made of its frames at ``positions`` (in its orbit,
        in that order) rather than drawn: the same keys and crops as an item.

        Args:
            index: the sequence's position in :attr:`sequences`.
            positions: frame positions in the sequence, ``(C,)``.
            rng: the crop jitter's generator (train mode only).
        """
        seq = self.sequences[index]
        idx = np.asarray(positions, dtype=np.int64)
        recs = [seq.frames[i] for i in idx]
        views = [self._load_view(r) for r in recs]
        sample = assemble_views(
            [v[0] for v in views],
            [v[1] for v in views],
            seq.K[idx],
            seq.R[idx],
            seq.t[idx],
            self.image_size,
            self.margin,
            self.mask_threshold,
            jitter=self.crop_jitter,
            rng=rng,
            names=[str(self.root / r.image_path) for r in recs],
        )
        if self.load_depth:
            sample["depths"] = torch.stack(
                [
                    crop_nearest(v[2], b, self.image_size)
                    for v, b in zip(views, sample["boxes"].long(), strict=True)
                ]
            )
        sample.update(
            category=seq.category,
            sequence_name=seq.sequence_name,
            frame_indices=torch.as_tensor(idx, dtype=torch.int64),
            frame_numbers=torch.tensor([r.frame_number for r in recs], dtype=torch.int64),
        )
        return sample


class OnTheFlyDataset(_Sampler, torch.utils.data.Dataset):
    """The same samples as :class:`CO3DDataset`, rendered from the synthetic world (no disk).

    Item ``i`` is a new object of category ``categories[i % len(categories)]`` (world seed from
    ``(seed, category, i)``, and the epoch in train mode), C frames drawn from its orbit as in
    :class:`CO3DDataset`, rendered at ``render_size`` and cropped to ``image_size``.

    Args:
        categories: default: the world's train categories (``split="train"``) or test ones.
        length: items per epoch.
        n_frames: frames of each orbit the views are drawn from.
        render_size: side of the rendered frames (default ``image_size``).
        background: passed to :func:`sparsepose_lite.world.make_sequence`.
        full_frames: the rendered frames themselves (``render_size``), not crops around the
            object: what the ground yaw search reads (:mod:`sparsepose_lite.search`). The same
            index gives the same sequence and frames either way.
        Other arguments as in :class:`CO3DDataset`.
    """

    def __init__(
        self,
        categories: list[str] | None = None,
        split: str = "train",
        num_views: int | tuple[int, int] = (3, 9),
        image_size: int = 64,
        render_size: int | None = None,
        length: int = 1000,
        n_frames: int = 100,
        mode: str = "train",
        protocol: str | None = None,
        seed: int = 0,
        margin: float = 0.1,
        crop_jitter: float = 0.0,
        frame_window: int | Sequence[int | None] | None = None,
        background: str = "world",
        mask_threshold: float = 0.4,
        full_frames: bool = False,
    ) -> None:
        world = _world()
        self._init_sampling(num_views, mode, protocol, seed, frame_window, crop_jitter)
        if categories is None:
            if split not in ("train", "test"):
                raise ValueError(f"split must be 'train' or 'test', got {split!r}")
            categories = list(world.TRAIN_CATEGORIES if split == "train" else world.TEST_CATEGORIES)
        unknown = [c for c in categories if c not in world.CATEGORIES]
        if unknown:
            raise ValueError(f"unknown categories {unknown}; known: {list(world.CATEGORIES)}")
        if n_frames < self.num_views[1]:
            raise ValueError(
                f"n_frames ({n_frames}) must be at least the largest C ({self.num_views[1]})"
            )
        self.categories = list(categories)
        self.image_size = int(image_size)
        self.render_size = int(render_size or image_size)
        self.length = int(length)
        self.n_frames = int(n_frames)
        self.margin = float(margin)
        self.mask_threshold = float(mask_threshold)
        self.background = background
        self.full_frames = bool(full_frames)

    def __len__(self) -> int:
        return self.length

    def world_seed(self, index: int) -> int:
        """The world seed of item ``index`` (and of the current epoch in train mode)."""
        cat = self.categories[index % len(self.categories)]
        epoch = self.epoch if self.mode == "train" else 0
        return stable_hash(f"{self.seed}/{cat}/{index}/{epoch}") & 0x7FFFFFFF

    def __getitem__(self, index: int) -> dict[str, Any]:
        if not 0 <= index < self.length:
            raise IndexError(f"index {index} out of range for length {self.length}")
        cat = self.categories[index % len(self.categories)]
        wseed = self.world_seed(index)
        seq = _world().make_sequence(
            cat,
            wseed,
            n_frames=self.n_frames,
            image_size=self.render_size,
            background=self.background,
        )
        rng = self._rng(index, f"{cat}/{wseed}")
        idx = self._draw(rng, self.n_frames)
        with torch.no_grad():
            r = seq.render(idx.tolist())
        ix = torch.as_tensor(idx)
        if self.full_frames:
            sample = whole_frames(
                r["rgb"], r["mask"], seq.orbit.K[ix], seq.orbit.R[ix], seq.orbit.t[ix]
            )
        else:
            sample = assemble_views(
                r["rgb"].float(),
                r["mask"].float(),
                seq.orbit.K[ix],
                seq.orbit.R[ix],
                seq.orbit.t[ix],
                self.image_size,
                self.margin,
                self.mask_threshold,
                jitter=self.crop_jitter,
                rng=rng,
                names=[f"{cat} seed {wseed} frame {i}" for i in idx.tolist()],
            )
        sample.update(
            category=cat,
            sequence_name=f"{cat}_w{wseed}",
            frame_indices=ix.to(torch.int64),
            frame_numbers=ix.to(torch.int64) + 1,
        )
        return sample


_PAD_IDENTITY = ("K", "R", "R_canonical")  # padded cameras get identity matrices, not zeros


def collate(batch: list[dict[str, Any]]) -> dict[str, Any]:
    """Stack samples of different C into padded ``(B, C_max, ...)`` tensors plus a ``view_mask``.

    Padded views have zero images/masks/translations and identity ``K``/``R``, so geometry on
    them stays finite; strings become lists.

    >>> s = lambda C: {"R": torch.eye(3).expand(C, 3, 3), "category": "mug"}
    >>> b = collate([s(3), s(5)])
    >>> b["R"].shape, b["view_mask"].tolist()
    (torch.Size([2, 5, 3, 3]), [[True, True, True, False, False], [True, True, True, True, True]])
    """
    if not batch:
        raise ValueError("collate: empty batch")
    sizes = []
    for s in batch:
        n = {v.shape[0] for v in s.values() if isinstance(v, torch.Tensor) and v.dim() > 0}
        if len(n) != 1:
            raise ValueError(
                f"collate: a sample's tensors disagree on the number of views: {sorted(n)}"
            )
        sizes.append(n.pop())
    Cmax = max(sizes)
    out: dict[str, Any] = {}
    for key, first in batch[0].items():
        if isinstance(first, torch.Tensor) and first.dim() > 0:
            full = torch.zeros(len(batch), Cmax, *first.shape[1:], dtype=first.dtype)
            if key in _PAD_IDENTITY:
                full[:] = torch.eye(3, dtype=first.dtype)
            for b, s in enumerate(batch):
                full[b, : sizes[b]] = s[key]
            out[key] = full
        else:
            out[key] = [s[key] for s in batch]
    out["view_mask"] = torch.arange(Cmax)[None] < torch.tensor(sizes)[:, None]
    return out


def to_model_batch(batch: dict[str, Any], device) -> dict[str, Any]:
    """A batch from :func:`collate` -> the model's batch dict, on ``device``.

    Returns:
        ``images (B, C, 3, H, W)``, ``K (B, C, 3, 3)``, ``R (B, C, 3, 3)`` and ``t (B, C, 3)``
        in the canonical frame (the training targets), and ``mask (B, C)``.
    """
    return {
        "images": batch["images"].to(device, non_blocking=True),
        "K": batch["K"].to(device),
        "R": batch["R_canonical"].to(device),
        "t": batch["t_canonical"].to(device),
        "mask": batch["view_mask"].to(device),
    }
