"""CO3D v2's on-disk format: the annotation schema and the image, mask and depth encodings.

One CO3D-format root holds one folder per category::

    <root>/<category>/frame_annotations.jgz        gzip JSON list, one entry per frame
    <root>/<category>/sequence_annotations.jgz     gzip JSON list, one entry per sequence
    <root>/<category>/set_lists/set_lists_<subset>.json
          {"train": [[sequence_name, frame_number, image_path], ...], "val": ..., "test": ...}
    <root>/<category>/<sequence>/images/frame000001.jpg   (or .png)
    <root>/<category>/<sequence>/masks/frame000001.png    uint8, P(foreground) * 255
    <root>/<category>/<sequence>/depths/frame000001.jpg.geometric.png
    <root>/<category>/<sequence>/depth_masks/frame000001.png

A frame annotation (the schema of ``co3d/dataset/data_types.py``)::

    {"sequence_name": str, "frame_number": int, "frame_timestamp": float,
     "image": {"path": str, "size": [H, W]},
     "depth": {"path": str, "scale_adjustment": float, "mask_path": str | None} | None,
     "mask": {"path": str, "mass": float | None} | None,
     "viewpoint": {"R": 3x3, "T": [3], "focal_length": [2], "principal_point": [2],
                   "intrinsics_format": "ndc_isotropic" | "ndc_norm_image_bounds"} | None,
     "meta": dict | None}

Paths are relative to the root. The viewpoint is PyTorch3D's: row vectors,
``X_cam = X_world @ R + T``, +X left, +Y up, focal length and principal point in NDC. This
module converts it to the package's OpenCV convention with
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

from .files import (  # re-exported: the format's file readers and writers
    atomic_write_bytes,
    dumps_json,
    encode_depth,
    encode_image,
    encode_mask,
    encode_png,
    gzip_bytes,
    load_depth,
    load_image,
    load_mask,
    read_jgz,
    read_json,
    write_jgz,
    write_json,
)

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
INTRINSICS_FORMATS = ("ndc_isotropic", "ndc_norm_image_bounds")
SPLITS = ("train", "val", "test")

# How far a stored rotation may be from orthonormal before it is rejected (JSON of float32).
_ROTATION_TOL = 1e-3


# ----------------------------------------------------------------------------- schema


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


def _floats(x: Any) -> Any:
    """Nested lists of Python floats (JSON-ready, exact float64 repr) from arrays/tensors."""
    return np.asarray(x, dtype=np.float64).tolist()


def make_frame_annotation(
    sequence_name: str,
    frame_number: int,
    frame_timestamp: float,
    image_path: str,
    image_size_hw: tuple[int, int],
    R: Any,
    T: Any,
    focal_length: Any,
    principal_point: Any,
    intrinsics_format: str = "ndc_isotropic",
    mask_path: str | None = None,
    mask_mass: float | None = None,
    depth_path: str | None = None,
    depth_scale_adjustment: float = 1.0,
    depth_mask_path: str | None = None,
    meta: dict | None = None,
) -> dict:
    """One CO3D frame annotation (a JSON-ready dict) from a PyTorch3D viewpoint.

    ``R (3, 3)``, ``T (3,)``, ``focal_length (2,)``, ``principal_point (2,)`` are PyTorch3D's
    (see :func:`sparsepose_lite.camera_conversions.pytorch3d_from_opencv`).
    """
    if intrinsics_format not in INTRINSICS_FORMATS:
        raise ValueError(
            f"unknown intrinsics_format {intrinsics_format!r}; use one of {INTRINSICS_FORMATS}"
        )
    return {
        "sequence_name": sequence_name,
        "frame_number": int(frame_number),
        "frame_timestamp": float(frame_timestamp),
        "image": {"path": image_path, "size": [int(image_size_hw[0]), int(image_size_hw[1])]},
        "depth": None
        if depth_path is None
        else {
            "path": depth_path,
            "scale_adjustment": float(depth_scale_adjustment),
            "mask_path": depth_mask_path,
        },
        "mask": None
        if mask_path is None
        else {"path": mask_path, "mass": None if mask_mass is None else float(mask_mass)},
        "viewpoint": {
            "R": _floats(R),
            "T": _floats(T),
            "focal_length": _floats(focal_length),
            "principal_point": _floats(principal_point),
            "intrinsics_format": intrinsics_format,
        },
        "meta": meta,
    }


def make_sequence_annotation(
    sequence_name: str, category: str, viewpoint_quality_score: float | None = None
) -> dict:
    """One CO3D sequence annotation (no video, no point cloud)."""
    return {
        "sequence_name": sequence_name,
        "category": category,
        "video": None,
        "point_cloud": None,
        "viewpoint_quality_score": viewpoint_quality_score,
    }


@dataclass
class FrameRecord:
    """One parsed, validated frame (paths relative to the root; viewpoint still PyTorch3D's)."""

    sequence_name: str
    frame_number: int
    image_path: str
    image_size_hw: tuple[int, int]
    R: np.ndarray  # (3, 3) PyTorch3D
    T: np.ndarray  # (3,)
    focal_length: np.ndarray  # (2,)
    principal_point: np.ndarray  # (2,)
    intrinsics_format: str
    frame_timestamp: float = 0.0
    mask_path: str | None = None
    mask_mass: float | None = None
    depth_path: str | None = None
    depth_scale_adjustment: float = 1.0
    depth_mask_path: str | None = None


def _get(d: Any, key: str, where: str, field_name: str) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise ValueError(f"{where}: missing field {field_name}")
    return d[key]


def _array(x: Any, shape: tuple[int, ...], where: str, field_name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: field {field_name} is not numeric: {x!r}") from None
    if a.shape != shape:
        raise ValueError(f"{where}: field {field_name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{where}: field {field_name} holds non-finite values: {a.tolist()}")
    return a


def parse_frame_annotation(entry: Any, source: str) -> FrameRecord | None:
    """Validate one frame annotation; ``None`` (with a warning) for a frame without a viewpoint.

    Args:
        entry: one element of ``frame_annotations.jgz``.
        source: the annotation file's path, used in messages.

    Raises:
        ValueError: a missing or malformed field, an unknown ``intrinsics_format``, a rotation
            that is not a rotation, a non-positive focal length. The message names the file,
            the frame and the field.
    """
    if not isinstance(entry, dict):
        raise ValueError(
            f"{source}: a frame annotation must be a JSON object, got {type(entry).__name__}"
        )
    seq = _get(entry, "sequence_name", source, "sequence_name")
    num = _get(entry, "frame_number", source, "frame_number")
    where = f"{source} (sequence {seq!r}, frame {num})"
    image = _get(entry, "image", where, "image")
    image_path = _get(image, "path", where, "image.path")
    size = _array(_get(image, "size", where, "image.size"), (2,), where, "image.size")
    if (size <= 0).any() or (size != np.round(size)).any():
        raise ValueError(
            f"{where}: field image.size must be two positive integers [H, W], got {size.tolist()}"
        )
    vp = entry.get("viewpoint")
    if vp is None:
        warnings.warn(
            f"{where}: no viewpoint (field viewpoint is null); frame skipped", stacklevel=2
        )
        return None
    fmt = vp.get("intrinsics_format", "ndc_norm_image_bounds") if isinstance(vp, dict) else None
    if fmt not in INTRINSICS_FORMATS:
        raise ValueError(
            f"{where}: unknown viewpoint.intrinsics_format {fmt!r}; "
            f"expected one of {INTRINSICS_FORMATS}"
        )
    R = _array(_get(vp, "R", where, "viewpoint.R"), (3, 3), where, "viewpoint.R")
    T = _array(_get(vp, "T", where, "viewpoint.T"), (3,), where, "viewpoint.T")
    f = _array(
        _get(vp, "focal_length", where, "viewpoint.focal_length"),
        (2,),
        where,
        "viewpoint.focal_length",
    )
    p = _array(
        _get(vp, "principal_point", where, "viewpoint.principal_point"),
        (2,),
        where,
        "viewpoint.principal_point",
    )
    ortho = np.abs(R.T @ R - np.eye(3)).max()
    if ortho > _ROTATION_TOL or np.linalg.det(R) < 0:
        raise ValueError(
            f"{where}: field viewpoint.R is not a rotation "
            f"(|R^T R - I| = {ortho:.2g}, det = {np.linalg.det(R):.3g})"
        )
    if (f <= 0).any():
        raise ValueError(
            f"{where}: field viewpoint.focal_length must be positive, got {f.tolist()}"
        )
    mask = entry.get("mask")
    depth = entry.get("depth")
    return FrameRecord(
        sequence_name=str(seq),
        frame_number=int(num),
        image_path=str(image_path),
        image_size_hw=(int(size[0]), int(size[1])),
        R=R,
        T=T,
        focal_length=f,
        principal_point=p,
        intrinsics_format=fmt,
        frame_timestamp=float(entry.get("frame_timestamp") or 0.0),
        mask_path=None if not mask else mask.get("path"),
        mask_mass=None if not mask or mask.get("mass") is None else float(mask["mass"]),
        depth_path=None if not depth else depth.get("path"),
        depth_scale_adjustment=1.0 if not depth else float(depth.get("scale_adjustment", 1.0)),
        depth_mask_path=None if not depth else depth.get("mask_path"),
    )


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
    frames_file = cat_dir / FRAME_ANNOTATIONS
    entries = read_jgz(frames_file)
    if not isinstance(entries, list):
        raise ValueError(f"{frames_file}: expected a JSON list of frame annotations")
    seq_file = cat_dir / SEQUENCE_ANNOTATIONS
    seq_entries = read_jgz(seq_file)
    known_seqs = {s.get("sequence_name") for s in seq_entries if isinstance(s, dict)}

    keep: set[tuple[str, int]] | None = None
    if subset_name is not None:
        lists = load_set_list(root, category, subset_name)
        chosen = splits or tuple(lists)
        keep = {(str(e[0]), int(e[1])) for s in chosen for e in lists.get(s, [])}

    by_seq: dict[str, list[FrameRecord]] = {}
    n_empty = 0
    for entry in entries:
        rec = parse_frame_annotation(entry, str(frames_file))
        if rec is None:
            continue
        if keep is not None and (rec.sequence_name, rec.frame_number) not in keep:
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
            stacklevel=2,
        )

    out = []
    for name in sorted(by_seq):
        frames = sorted(by_seq[name], key=lambda r: r.frame_number)
        nums = [r.frame_number for r in frames]
        if len(set(nums)) != len(nums):
            raise ValueError(f"{frames_file}: sequence {name!r} lists a frame_number twice")
        if check_files:
            for r in frames:
                if not (root / r.image_path).is_file():
                    raise FileNotFoundError(
                        f"{root / r.image_path}: image file not found (field image.path of "
                        f"sequence {name!r}, frame {r.frame_number} in {frames_file})"
                    )
        K, R, t = _opencv_cameras(frames)
        out.append(SequenceIndex(category, name, frames, K, R, t))
    return out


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
