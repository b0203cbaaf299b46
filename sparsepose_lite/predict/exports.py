"""The files ``predict`` writes: ``cameras.json``, a COLMAP text model, a nerfstudio
``transforms.json`` and the picture ``cameras.png``.

* ``cameras.json``: per photo its file (relative to the output folder), size, ``K``, ``R``,
  ``t`` (OpenCV world-to-camera, ``K`` in pixels of the photo as stored; ``docs/conventions.md``,
  "Cameras" and "Pixel grid"; ``R`` and ``t`` are ``null`` for a camera the method could not
  place), where its ``K`` came from and, for a pose that is a guess, its ``warning``; for a
  learned method also its ``confidence`` in [0, 1] and ``flagged`` (below the threshold: the
  pose is kept, here and in the other files, but is probably wrong), with the ``threshold`` and
  what the number is at the top (``confidence``; ``null`` for the other methods); the method,
  its checkpoint, the guesses and notes.
* ``cameras.txt``, ``images.txt``, ``points3D.txt``: a COLMAP text model
  (``pycolmap.Reconstruction(folder)`` reads it): one ``PINHOLE`` camera per photo, the
  placed photos under their file names (point COLMAP's image path at the photos' folder), no
  points. Converted by :func:`sparsepose_lite.camera_conversions.colmap_from_opencv`
  (COLMAP's pixel grid is half a pixel off OpenCV's).
* ``transforms.json``: nerfstudio's format, ``camera_model: OPENCV`` with zero distortion,
  each placed photo's OpenGL camera-to-world ``transform_matrix``
  (:func:`~sparsepose_lite.camera_conversions.opengl_c2w_from_opencv`) and its ``file_path``
  relative to the output folder. The intrinsics ``fl_x, fl_y, cx, cy`` are COLMAP's (nerfstudio
  casts rays through pixel centres at ``(i + 0.5, j + 0.5)``, the grid of COLMAP, whose models it
  imports as they are); they and ``w, h`` are shared at the top when every photo has the same,
  else given per frame.
* ``cameras.png``: :mod:`~.picture`.

Each file is written atomically (:func:`sparsepose_lite.files.atomic_write_bytes`), after all
of them are made: an error leaves the folder's earlier files whole.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .. import __version__
from ..camera_conversions import colmap_from_opencv, opengl_c2w_from_opencv
from ..files import atomic_write_bytes, dumps_json
from ..folders import writable_folder
from ..model.confidence import CONFIDENCE_MEANING
from .picture import cameras_png
from .poses import PredictedPoses

__all__ = [
    "EXPORTS",
    "CONVENTION",
    "relative_file",
    "cameras_json",
    "colmap_model",
    "nerfstudio_transforms",
    "write_exports",
]

#: The files :func:`write_exports` writes, in order.
EXPORTS = (
    "cameras.json",
    "cameras.txt",
    "images.txt",
    "points3D.txt",
    "transforms.json",
    "cameras.png",
)

CONVENTION = (
    "OpenCV world-to-camera, x_cam = R @ x_world + t, camera +x right, +y down, +z forward; "
    "K in pixels of the photo as stored, the centre of the top-left pixel at (0, 0)"
)


def relative_file(path: Path, out: Path) -> str:
    """``path`` relative to the folder ``out`` (absolute where no relative path exists)."""
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(out).resolve())).as_posix()
    except ValueError:  # another drive
        return Path(path).resolve().as_posix()


def cameras_json(poses: PredictedPoses, out: Path) -> dict[str, Any]:
    """The content of ``cameras.json`` (see the module docstring)."""
    cams = []
    for c in poses.cameras:
        cams.append(
            {
                "file": relative_file(c.file, out),
                "width": c.size[1],
                "height": c.size[0],
                "K": c.K.tolist(),
                "R": c.R.tolist() if c.registered else None,
                "t": c.t.tolist() if c.registered else None,
                "registered": c.registered,
                "intrinsics_from": c.intrinsics_from,
                **({"warning": c.warning} if c.warning else {}),
                **(
                    {"confidence": c.confidence, "flagged": c.flagged}
                    if c.confidence is not None
                    else {}
                ),
            }
        )
    return {
        "convention": CONVENTION,
        "method": poses.method,
        "checkpoint": poses.checkpoint,
        "guesses": list(poses.guesses),
        "notes": list(poses.notes),
        "confidence": _confidence_header(poses),
        "seconds": poses.seconds,
        "info": poses.info,
        "package_version": __version__,
        "cameras": cams,
    }


def _confidence_header(poses: PredictedPoses) -> dict[str, Any] | None:
    """``cameras.json``'s ``confidence``: the threshold and what the number is."""
    if poses.confidence_threshold is None:
        return None
    return {
        "threshold": poses.confidence_threshold,
        "meaning": CONFIDENCE_MEANING.get(poses.method, ""),
        "flagged": "a camera whose confidence is below the threshold: its pose is kept but is "
        "probably wrong (calibrated on synthetic sequences only)",
    }


def _numbers(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def colmap_model(poses: PredictedPoses) -> dict[str, str]:
    """``{"cameras.txt", "images.txt", "points3D.txt": text}``: camera ``i + 1`` and image
    ``i + 1`` are photo ``i``; unplaced photos have a camera but no image."""
    qvec, tvec, params = colmap_from_opencv(poses.K, poses.R, poses.t)
    cameras = [
        "# Camera list with one line of data per camera:",
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
        f"# Number of cameras: {len(poses.cameras)}",
    ]
    images = [
        "# Image list with two lines of data per image:",
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
        "#   POINTS2D[] as (X, Y, POINT3D_ID)",
        f"# Number of images: {int(poses.registered.sum())}",
    ]
    for i, c in enumerate(poses.cameras):
        cameras.append(f"{i + 1} PINHOLE {c.size[1]} {c.size[0]} {_numbers(params[i])}")
        if c.registered:
            images.append(f"{i + 1} {_numbers(qvec[i])} {_numbers(tvec[i])} {i + 1} {c.file.name}")
            images.append("")  # no 2D points
    points = ["# 3D point list (empty: poses only)", "# Number of points: 0"]
    return {
        "cameras.txt": "\n".join(cameras) + "\n",
        "images.txt": "\n".join(images) + "\n",
        "points3D.txt": "\n".join(points) + "\n",
    }


def nerfstudio_transforms(poses: PredictedPoses, out: Path) -> dict[str, Any]:
    """The content of ``transforms.json`` (see the module docstring)."""
    _, _, params = colmap_from_opencv(poses.K, poses.R, poses.t)
    c2w = opengl_c2w_from_opencv(poses.R, poses.t)
    keys = ("fl_x", "fl_y", "cx", "cy")
    per = [
        {**dict(zip(keys, map(float, params[i]), strict=True)), "w": c.size[1], "h": c.size[0]}
        for i, c in enumerate(poses.cameras)
    ]
    shared = all(p == per[0] for p in per)
    frames = []
    for i, c in enumerate(poses.cameras):
        if not c.registered:
            continue
        frame = {"file_path": relative_file(c.file, out), "transform_matrix": c2w[i].tolist()}
        frames.append(frame if shared else {**frame, **per[i]})
    head = {"camera_model": "OPENCV", "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0}
    return {**head, **(per[0] if shared else {}), "frames": frames}


def write_exports(poses: PredictedPoses, out: str | os.PathLike) -> list[Path]:
    """Write every file of :data:`EXPORTS` into ``out`` (created), each atomically, after all
    of them are made.

    Returns:
        the paths written.

    Raises:
        ValueError: ``out`` is not a folder this process can write (checked first).
    """
    out = writable_folder(out)
    contents = {k: v.encode("utf-8") for k, v in colmap_model(poses).items()}
    contents["cameras.json"] = dumps_json(cameras_json(poses, out), indent=1)
    contents["transforms.json"] = dumps_json(nerfstudio_transforms(poses, out), indent=1)
    contents["cameras.png"] = cameras_png(poses)
    for name in EXPORTS:
        atomic_write_bytes(out / name, contents[name])
    return [out / name for name in EXPORTS]
