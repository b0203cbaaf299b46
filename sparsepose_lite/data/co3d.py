"""CO3D v2's on-disk format: the layout of a root, reading it, and the file encodings.

One CO3D-format root holds one folder per category::

    <root>/<category>/frame_annotations.jgz        gzip JSON list, one entry per frame
    <root>/<category>/sequence_annotations.jgz     gzip JSON list, one entry per sequence
    <root>/<category>/set_lists/set_lists_<subset>.json
          {"train": [[sequence_name, frame_number, image_path], ...], "val": ..., "test": ...}
    <root>/<category>/<sequence>/images/frame000001.jpg   (or .png)
    <root>/<category>/<sequence>/masks/frame000001.png    uint8, P(foreground) * 255
    <root>/<category>/<sequence>/depths/frame000001.jpg.geometric.png
    <root>/<category>/<sequence>/depth_masks/frame000001.png

The annotations' schema (made and parsed) is :mod:`sparsepose_lite.data.annotations`, the file
encodings :mod:`sparsepose_lite.data.encodings`; both are re-exported here. Paths are relative to
the root. A viewpoint is PyTorch3D's (row vectors, NDC intrinsics); this module converts it to
the package's OpenCV convention with
:func:`sparsepose_lite.camera_conversions.opencv_from_pytorch3d` and never on its own.

Depth maps are 16-bit PNGs whose uint16 bits are float16 values; depth is that value times
``scale_adjustment``. Non-finite values read as 0 (no depth), as CO3D's loader does.

Bad input fails loudly: a missing file, a corrupt image or annotation, an unknown intrinsics
format or a malformed camera raises an error naming the file and the field. Frames that
CO3D's own loaders drop (no viewpoint: no camera to learn from; an empty mask with
``mask.mass <= 1``) are skipped with a warning.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write_bytes, dumps_json, read_json, write_json  # re-exported
from .annotations import (  # re-exported: the annotation schema
    INTRINSICS_FORMATS,
    FrameRecord,
    make_frame_annotation,
    make_sequence_annotation,
    parse_frame_annotation,
)
from .encodings import (  # re-exported: the format's file readers and writers
    encode_depth,
    encode_image,
    encode_mask,
    encode_png,
    gzip_bytes,
    load_depth,
    load_image,
    load_mask,
    read_jgz,
    write_jgz,
)

# torch and camera_conversions (which imports torch) load inside the functions: this module is read
# by --help (sparsepose_lite.cli), which answers without torch.

__all__ = [
    "FRAME_ANNOTATIONS",
    "SEQUENCE_ANNOTATIONS",
    "SET_LISTS_DIR",
    "INTRINSICS_FORMATS",
    "SPLITS",
    "frame_relpaths",
    "make_frame_annotation",
    "make_sequence_annotation",
    "FrameRecord",
    "parse_frame_annotation",
    "SequenceIndex",
    "list_categories",
    "load_set_list",
    "load_category",
    "check_image_size",
    "mask_mass",
    "atomic_write_bytes",
    "dumps_json",
    "gzip_bytes",
    "write_jgz",
    "write_json",
    "read_jgz",
    "read_json",
    "encode_png",
    "encode_image",
    "encode_mask",
    "encode_depth",
    "load_image",
    "load_mask",
    "load_depth",
]

FRAME_ANNOTATIONS = "frame_annotations.jgz"
SEQUENCE_ANNOTATIONS = "sequence_annotations.jgz"
SET_LISTS_DIR = "set_lists"
SPLITS = ("train", "val", "test")


# ----------------------------------------------------------------------------- layout


def frame_relpaths(
    category: str, sequence_name: str, frame_number: int, image_ext: str = "jpg"
) -> dict[str, str]:
    """CO3D's relative paths of one frame's image, mask, depth and depth mask.

    Example:
        >>> frame_relpaths("mug", "seq0", 1)["depth"]
        'mug/seq0/depths/frame000001.jpg.geometric.png'
    """
    stem = f"frame{frame_number:06d}"
    base = f"{category}/{sequence_name}"
    return {
        "image": f"{base}/images/{stem}.{image_ext}",
        "mask": f"{base}/masks/{stem}.png",
        "depth": f"{base}/depths/{stem}.{image_ext}.geometric.png",
        "depth_mask": f"{base}/depth_masks/{stem}.png",
    }


# ----------------------------------------------------------------------------- reading a root


@dataclass
class SequenceIndex:
    """The frames of one sequence, sorted by frame number, with OpenCV cameras.

    ``K (F, 3, 3)``, ``R (F, 3, 3)``, ``t (F, 3)`` in float64, OpenCV world-to-camera, for the
    image size in the annotations.
    """

    category: str
    sequence_name: str
    frames: list[FrameRecord]
    K: Any = field(repr=False, default=None)
    R: Any = field(repr=False, default=None)
    t: Any = field(repr=False, default=None)

    def __len__(self) -> int:
        return len(self.frames)


def list_categories(root: str | os.PathLike) -> list[str]:
    """Categories of a CO3D-format root: folders holding a ``frame_annotations.jgz``, sorted."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: dataset root not found")
    return sorted(p.name for p in root.iterdir() if (p / FRAME_ANNOTATIONS).is_file())


def _opencv_cameras(frames: list[FrameRecord]):
    """OpenCV ``K, R, t`` (float64 tensors) for a list of frames, via the package's conversion."""
    import torch

    from sparsepose_lite.camera_conversions import opencv_from_pytorch3d

    n = len(frames)
    K = torch.zeros(n, 3, 3, dtype=torch.float64)
    R = torch.zeros(n, 3, 3, dtype=torch.float64)
    t = torch.zeros(n, 3, dtype=torch.float64)
    groups: dict[tuple, list[int]] = {}
    for i, fr in enumerate(frames):
        groups.setdefault((fr.image_size_hw, fr.intrinsics_format), []).append(i)
    for (size_hw, fmt), idx in groups.items():
        sel = [frames[i] for i in idx]
        Kg, Rg, tg = opencv_from_pytorch3d(
            torch.as_tensor(np.stack([f.R for f in sel])),
            torch.as_tensor(np.stack([f.T for f in sel])),
            torch.as_tensor(np.stack([f.focal_length for f in sel])),
            torch.as_tensor(np.stack([f.principal_point for f in sel])),
            size_hw,
            fmt,
        )
        ix = torch.as_tensor(idx)
        K[ix], R[ix], t[ix] = Kg.to(torch.float64), Rg.to(torch.float64), tg.to(torch.float64)
    return K, R, t


def load_set_list(root: str | os.PathLike, category: str, subset_name: str) -> dict[str, list]:
    """Read ``<category>/set_lists/set_lists_<subset_name>.json``.

    Returns:
        ``{split: [[sequence_name, frame_number, image_path], ...]}``.
    """
    path = Path(root) / category / SET_LISTS_DIR / f"set_lists_{subset_name}.json"
    data = read_json(path)
    if not isinstance(data, dict):
        raise ValueError(
            f"{path}: expected a JSON object {{split: [[sequence, frame, path], ...]}}"
        )
    for split, entries in data.items():
        if not isinstance(entries, list) or any(
            not isinstance(e, list) or len(e) < 2 for e in entries
        ):
            raise ValueError(
                f"{path}: field {split!r} must be a list of "
                "[sequence_name, frame_number, image_path]"
            )
    return data


def load_category(
    root: str | os.PathLike,
    category: str,
    subset_name: str | None = None,
    splits: tuple[str, ...] | None = None,
    check_files: bool = True,
    remove_empty_masks: bool = True,
) -> list[SequenceIndex]:
    """Read and validate one category of a CO3D-format root.

    Args:
        root: the dataset root.
        category: folder name under the root.
        subset_name: if given, keep only frames listed in ``set_lists_<subset_name>.json`` ...
        splits: ... under these splits (default: all of them).
        check_files: fail now, naming the first missing image, if any listed image file is
            missing (rather than at the first ``__getitem__`` that needs it).
        remove_empty_masks: skip frames whose ``mask.mass <= 1`` (as CO3D's loader does).

    Returns:
        the sequences (sorted by name), each with frames sorted by frame number and OpenCV
        cameras ``K, R, t``; frames without a viewpoint are skipped with a warning.

    Raises:
        FileNotFoundError: the root, the category's annotation files or an image is missing.
        ValueError: a corrupt annotation file or a malformed frame (see
            :func:`parse_frame_annotation`).
    """
    root = Path(root)
    cat_dir = root / category
    if not cat_dir.is_dir():
        raise FileNotFoundError(f"{cat_dir}: category folder not found under the dataset root")
    keep: set[tuple[str, int]] | None = None
    if subset_name is not None:
        lists = load_set_list(root, category, subset_name)
        chosen = splits or tuple(lists)
        keep = {(str(e[0]), int(e[1])) for s in chosen for e in lists.get(s, [])}
    by_seq = _frames_by_sequence(cat_dir, keep, remove_empty_masks)
    frames_file = cat_dir / FRAME_ANNOTATIONS
    out = []
    for name in sorted(by_seq):
        frames = sorted(by_seq[name], key=lambda r: r.frame_number)
        nums = [r.frame_number for r in frames]
        if len(set(nums)) != len(nums):
            raise ValueError(f"{frames_file}: sequence {name!r} lists a frame_number twice")
        missing = [r for r in frames if check_files and not (root / r.image_path).is_file()]
        if missing:
            raise FileNotFoundError(
                f"{root / missing[0].image_path}: image file not found (field image.path of "
                f"sequence {name!r}, frame {missing[0].frame_number} in {frames_file})"
            )
        K, R, t = _opencv_cameras(frames)
        out.append(SequenceIndex(category, name, frames, K, R, t))
    return out


def _frames_by_sequence(
    cat_dir: Path, keep: set[tuple[str, int]] | None, remove_empty_masks: bool
) -> dict[str, list[FrameRecord]]:
    """The parsed frames of a category's annotations, by sequence name: those in ``keep`` (if
    given), with a viewpoint and (if asked) a non-empty mask, of sequences the category lists."""
    frames_file = cat_dir / FRAME_ANNOTATIONS
    entries = read_jgz(frames_file)
    if not isinstance(entries, list):
        raise ValueError(f"{frames_file}: expected a JSON list of frame annotations")
    seq_file = cat_dir / SEQUENCE_ANNOTATIONS
    known_seqs = {s.get("sequence_name") for s in read_jgz(seq_file) if isinstance(s, dict)}
    by_seq: dict[str, list[FrameRecord]] = {}
    n_empty = 0
    for entry in entries:
        rec = parse_frame_annotation(entry, str(frames_file))
        if rec is None or (keep is not None and (rec.sequence_name, rec.frame_number) not in keep):
            continue
        if remove_empty_masks and rec.mask_mass is not None and rec.mask_mass <= 1:
            n_empty += 1
            continue
        if rec.sequence_name not in known_seqs:
            raise ValueError(
                f"{frames_file}: frame {rec.frame_number} names sequence {rec.sequence_name!r}, "
                f"which {seq_file.name} does not list"
            )
        by_seq.setdefault(rec.sequence_name, []).append(rec)
    if n_empty:
        warnings.warn(
            f"{frames_file}: {n_empty} frame(s) with an empty mask (mask.mass <= 1) skipped",
            stacklevel=3,
        )
    return by_seq


def check_image_size(
    img_hw: tuple[int, int], rec: FrameRecord, path: Path, what: str = "image"
) -> None:
    """Raise ``ValueError`` if a loaded image's size differs from the annotation's ``image.size``.

    The NDC cameras are defined relative to that size, so a mismatch would mean silently wrong
    intrinsics.
    """
    if tuple(img_hw) != tuple(rec.image_size_hw):
        raise ValueError(
            f"{path}: {what} is {img_hw[0]}x{img_hw[1]} (HxW) but field image.size of sequence "
            f"{rec.sequence_name!r}, frame {rec.frame_number} says "
            f"{rec.image_size_hw[0]}x{rec.image_size_hw[1]}"
        )


def mask_mass(mask: np.ndarray) -> float:
    """CO3D's ``mask.mass``: the soft number of foreground pixels (sum of probabilities)."""
    return float(np.asarray(mask, dtype=np.float64).sum())
