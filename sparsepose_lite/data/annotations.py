"""CO3D v2's annotation schema: frame and sequence annotations, made and parsed (validated).

A frame annotation (the schema of ``co3d/dataset/data_types.py``)::

    {"sequence_name": str, "frame_number": int, "frame_timestamp": float,
     "image": {"path": str, "size": [H, W]},
     "depth": {"path": str, "scale_adjustment": float, "mask_path": str | None} | None,
     "mask": {"path": str, "mass": float | None} | None,
     "viewpoint": {"R": 3x3, "T": [3], "focal_length": [2], "principal_point": [2],
                   "intrinsics_format": "ndc_isotropic" | "ndc_norm_image_bounds"} | None,
     "meta": dict | None}

Paths are relative to the dataset root. The viewpoint is PyTorch3D's: row vectors,
``X_cam = X_world @ R + T``, +X left, +Y up, focal length and principal point in NDC
(:mod:`sparsepose_lite.camera_conversions` converts it; this module only stores and checks it).
A parse error names the file, the frame and the field.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "INTRINSICS_FORMATS",
    "make_frame_annotation",
    "make_sequence_annotation",
    "FrameRecord",
    "parse_frame_annotation",
]

INTRINSICS_FORMATS = ("ndc_isotropic", "ndc_norm_image_bounds")

# How far a stored rotation may be from orthonormal before it is rejected (JSON of float32).
_ROTATION_TOL = 1e-3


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


def _parse_viewpoint(vp: Any, where: str) -> tuple[np.ndarray, ...] | None:
    """``R, T, focal_length, principal_point`` of a frame's viewpoint and its format, validated;
    ``None`` (with a warning) if there is none."""
    if vp is None:
        warnings.warn(
            f"{where}: no viewpoint (field viewpoint is null); frame skipped", stacklevel=3
        )
        return None
    fmt = vp.get("intrinsics_format", "ndc_norm_image_bounds") if isinstance(vp, dict) else None
    if fmt not in INTRINSICS_FORMATS:
        raise ValueError(
            f"{where}: unknown viewpoint.intrinsics_format {fmt!r}; "
            f"expected one of {INTRINSICS_FORMATS}"
        )
    fields = [("R", (3, 3)), ("T", (3,)), ("focal_length", (2,)), ("principal_point", (2,))]
    R, T, f, p = (
        _array(_get(vp, key, where, f"viewpoint.{key}"), shape, where, f"viewpoint.{key}")
        for key, shape in fields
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
    return R, T, f, p, fmt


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
    viewpoint = _parse_viewpoint(entry.get("viewpoint"), where)
    if viewpoint is None:
        return None
    R, T, f, p, fmt = viewpoint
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
