"""Poses for a folder of photos: :func:`predict_folder` and the records it returns.

>>> import tempfile, pathlib
>>> import numpy as np
>>> from PIL import Image
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> for n in range(3):
...     Image.fromarray(np.full((48, 64, 3), 40 * n, np.uint8)).save(folder / f"{n}.png")
>>> poses = predict_folder(folder, "identity", fov=90.0)  # the floor: one pose for all
>>> [c.file.name for c in poses.cameras], tuple(poses.R.shape), round(poses.K[0, 0, 0].item(), 9)
(['0.png', '1.png', '2.png'], (3, 3, 3), 32.0)
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from ..baselines import PoseProblem, get_method, method_info
from ..evaluation.run import resolve_checkpoint
from ..folders import output_folder
from ..model.confidence import THRESHOLDS
from ..search.joint import SET_AGREEMENT_FLOOR, VIEW_AGREEMENT_FLOOR
from . import DEFAULT_METHOD
from .exports import EXPORTS, write_exports
from .intrinsics import photo_intrinsics, read_intrinsics_file
from .photos import MAX_PHOTOS, MAX_SIDE, Photo, find_mask, list_photos, read_mask, read_photo
from .poses import PhotoCamera, PredictedPoses
from .views import method_views

__all__ = [
    "PhotoCamera",
    "PredictedPoses",
    "check_out_is_not_a_photo_folder",
    "confidence_threshold",
    "predict_folder",
    "search_warnings",
    "THUMBNAIL_SIDE",
]

#: The longer side of the thumbnails kept for ``cameras.png``, in pixels.
THUMBNAIL_SIDE = 48


def _thumbnail(photo: Photo) -> np.ndarray:
    im = Image.fromarray(photo.pixels)
    im.thumbnail((THUMBNAIL_SIDE, THUMBNAIL_SIDE), Image.Resampling.BILINEAR)
    return np.asarray(im)


def _read_inputs(images, masks, max_side: int) -> tuple[list[Photo], list[np.ndarray] | None]:
    files = list_photos(images)
    if len(files) < 2:
        raise ValueError(
            f"got {len(files)} photo{'s' * (len(files) != 1)}; poses need at least 2 photos of "
            "the object"
        )
    if len(files) > MAX_PHOTOS:
        raise ValueError(f"got {len(files)} photos; give at most {MAX_PHOTOS} of one object")
    photos = [read_photo(f, max_side) for f in files]
    mask_arrays = None
    if masks is not None:
        mask_arrays = [read_mask(find_mask(masks, p), p) for p in photos]
    return photos, mask_arrays


def _input_notes(photos: Sequence[Photo], max_side: int) -> list[str]:
    notes = []
    big = [p for p in photos if p.factor > 1]
    if big:
        notes.append(
            f"{len(big)} photo(s) longer than {max_side} px downscaled before anything else "
            f"({big[0].name} by {big[0].factor}); K follows exactly"
        )
    if len({p.size for p in photos}) > 1:
        notes.append("photos of different sizes: each has its own K")
    turned = [p.name for p in photos if p.orientation != 1]
    if turned:
        notes.append(
            f"EXIF orientation not applied ({', '.join(turned[:3])}): the poses and K are for the "
            "pixels as stored, as COLMAP and nerfstudio read them"
        )
    return notes


def search_warnings(info: dict, photos: Sequence[Photo]) -> tuple[str | None, list[str]]:
    """What the ground search's own scores say of its poses (``info["agreement"]``, one per
    photo: :func:`~sparsepose_lite.search.joint.view_agreement`; a method without it: nothing).

    Returns:
        ``(line, per_photo)``: one line for the photo set when the search found no ground to
        match (mean below :data:`~sparsepose_lite.search.joint.SET_AGREEMENT_FLOOR`) or some
        photos matched none (below :data:`~sparsepose_lite.search.joint.VIEW_AGREEMENT_FLOOR`),
        else ``None``; and each photo's warning (``""``: none).
    """
    agreement = info.get("agreement")
    if agreement is None:
        return None, [""] * len(photos)
    per_photo = [
        f"the ground search matched no other photo's ground here (agreement {a:.2f})"
        if a < VIEW_AGREEMENT_FLOOR
        else ""
        for a in agreement
    ]
    mean = sum(agreement) / len(agreement)
    if mean < SET_AGREEMENT_FLOOR:
        return (
            f"the ground search found no ground to match (agreement {mean:.2f}, below "
            f"{SET_AGREEMENT_FLOOR}): these poses are a guess; it needs the ground around the "
            "object in view of every photo",
            per_photo,
        )
    lost = [p.name for p, w in zip(photos, per_photo, strict=True) if w]
    if lost:
        return (
            f"the ground search matched no other photo's ground in {', '.join(lost)} (agreement "
            f"below {VIEW_AGREEMENT_FLOOR}): their poses are a guess",
            per_photo,
        )
    return None, per_photo


def check_out_is_not_a_photo_folder(
    images: str | os.PathLike | Sequence[str | os.PathLike], out: str | os.PathLike
) -> None:
    """Refuse an output folder that is one of the photo folders in ``images``: a later run on
    that folder would read the picture ``cameras.png`` as a photo. A subfolder is fine (a
    folder's subfolders are not read).

    Raises:
        ValueError: ``out`` is a folder of ``images`` (one line, with the fix).
    """
    items = [images] if isinstance(images, (str, os.PathLike)) else list(images)
    target = Path(out).resolve()
    for item in map(Path, items):
        if item.is_dir() and item.resolve() == target:
            raise ValueError(
                f"--out {out}: is the photo folder {item}, where a later run would read "
                "cameras.png as a photo; pick another --out (a subfolder of it is fine)"
            )


def _photo_intrinsics(
    photos: list[Photo],
    fov: float | None,
    focal_px: float | None,
    intrinsics: str | os.PathLike | None,
) -> tuple[list, list[str]]:
    """Each photo's ``K`` (3 x 3) and where it came from, as :func:`predict_folder` documents
    ``fov``, ``focal_px`` and ``intrinsics``."""
    table = None if intrinsics is None else read_intrinsics_file(intrinsics)
    found = [
        photo_intrinsics(p.size, p.exif, p.name, fov, focal_px, table, str(intrinsics))
        for p in photos
    ]
    return [K for K, _ in found], [source for _, source in found]


def _unused_option_notes(method, info, pose_method, checkpoint, masks) -> list[str]:
    """A note for ``--checkpoint`` or ``--masks`` given to a method that does not use it."""
    notes = []
    if checkpoint is not None and not info.needs_checkpoint:
        notes.append(f"--checkpoint is not used by the method {method}")
    if masks is not None and not (pose_method.crop and pose_method.needs_images):
        notes.append(f"--masks is not used by the method {method}: it reads whole photos")
    return notes


def confidence_threshold(method: str, info: dict) -> float | None:
    """The confidence below which ``method``'s cameras are flagged
    (:data:`~sparsepose_lite.model.confidence.THRESHOLDS`); ``None`` where its ``info`` holds
    no ``confidence`` (the classical methods and the floors)."""
    return THRESHOLDS.get(method) if info.get("confidence") is not None else None


def _photo_cameras(
    photos: list[Photo], Ks: list, sources: list[str], result, warnings: list, threshold
) -> list[PhotoCamera]:
    """One :class:`PhotoCamera` per photo from the method's ``result`` (``R`` (C, 3, 3),
    ``t`` (C, 3), ``registered`` (C,), any ``info["confidence"]`` (C,)), each with its warning
    (or ``""``), flagged below ``threshold`` (``None``: never)."""
    confidence = result.info.get("confidence") or [None] * len(photos)
    return [
        PhotoCamera(
            p.path, p.size, K, R, t, bool(placed), source, warning, conf,
            threshold is not None and conf is not None and conf < threshold,
        )
        for p, K, R, t, placed, source, warning, conf in zip(
            photos, Ks, result.R, result.t, result.registered, sources, warnings, confidence,
            strict=True,
        )
    ]  # fmt: skip


def predict_folder(
    images: str | os.PathLike | Sequence[str | os.PathLike],
    method: str = DEFAULT_METHOD,
    *,
    fov: float | None = None,
    focal_px: float | None = None,
    intrinsics: str | os.PathLike | None = None,
    masks: str | os.PathLike | None = None,
    checkpoint: str | os.PathLike | None = None,
    out: str | os.PathLike | None = None,
    seed: int = 0,
    max_side: int = MAX_SIDE,
    force: bool = False,
) -> PredictedPoses:
    """The camera poses of 2 to 16 photos of one object, by any registered method.

    Args:
        images: a folder (its ``.jpg``, ``.jpeg`` and ``.png`` files, sorted by name), a photo
            file, or a list of folders and files (in that order). Photo 0 is the reference of
            the learned methods.
        method: a registry name (:func:`sparsepose_lite.baselines.available_methods`).
        fov: the horizontal field of view of every photo, in degrees.
        focal_px: the focal length of every photo, in pixels of the photo as stored.
        intrinsics: a JSON file of ``K`` (:mod:`~.intrinsics`). Without ``fov``, ``focal_px``
            or ``intrinsics``, each photo's EXIF gives its focal length.
        masks: a folder with one mask per photo (same stem, the photo's size; white or opaque
            where the object is), for the crops of the learned methods.
        checkpoint: weights of a learned method (default: the shipped checkpoint).
        out: if given, the folder to write the exports to (:func:`~.exports.write_exports`):
            not a folder of ``images`` (:func:`check_out_is_not_a_photo_folder`), and one
            holding other files than the exports only with ``force``.
        seed: the seed of the method's randomness.
        max_side: photos with a longer side past this are downscaled first.
        force: write into an ``out`` that holds other files.

    Returns:
        the :class:`PredictedPoses`. Each guess and note is also given as a warning.

    Raises:
        ValueError: bad input (fewer than 2 or more than 16 photos, an unreadable file, no way
            to know a focal length, an unknown or unavailable method, ...), one line each.
        FileNotFoundError: a missing photo, mask folder, mask or checkpoint.
    """
    if out is not None:
        check_out_is_not_a_photo_folder(images, out)  # first: --force does not help
        output_folder(out, EXPORTS, force=force)
    info = method_info(method)  # unknown or unavailable: before any reading
    ckpt = resolve_checkpoint([method], checkpoint)
    photos, mask_arrays = _read_inputs(images, masks, max_side)
    Ks, sources = _photo_intrinsics(photos, fov, focal_px, intrinsics)
    pose_method = get_method(method, checkpoint=ckpt["path"] if ckpt else None)
    views = method_views(pose_method, photos, Ks, mask_arrays)
    notes = _input_notes(photos, max_side) + views.notes
    notes += _unused_option_notes(method, info, pose_method, checkpoint, masks)
    problem = PoseProblem(views.images, views.K, seed=seed, name=str(photos[0].path.parent))
    result = pose_method(problem)
    line, warned = search_warnings(result.info, photos)
    notes += [line] if line else []
    threshold = confidence_threshold(method, result.info)
    cameras = _photo_cameras(photos, Ks, sources, result, warned, threshold)
    poses = PredictedPoses(
        cameras,
        method,
        guesses=views.guesses,
        notes=notes,
        checkpoint=ckpt,
        seconds=result.seconds,
        info=dict(result.info),
        thumbnails=[_thumbnail(p) for p in photos],
        confidence_threshold=threshold,
    )
    for line in poses.guesses + poses.notes:
        warnings.warn(line, stacklevel=2)
    if out is not None:
        write_exports(poses, out)
    return poses
