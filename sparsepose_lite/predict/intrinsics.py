"""The intrinsics of each photo: from an option, or from its EXIF, or refused.

Every ``K`` here is in pixels of the photo *as stored*, on OpenCV's grid (the centre of the
top-left pixel is ``(0, 0)``; ``docs/conventions.md``, "Pixel grid"), with no skew. Where it
comes from, in order:

1. ``--intrinsics FILE`` (JSON): one ``K`` for every photo (a 3 x 3 list, or ``{"K": ...}``),
   or one per photo by file name, ``{"cameras": [{"file": "a.jpg", "K": ...}, ...]}`` (the
   ``cameras.json`` of an earlier ``predict`` reads as such a file).
2. ``--focal-px F``: ``fx = fy = F`` for every photo.
3. ``--fov DEG``: the horizontal field of view (across the photo's width):
   ``fx = fy = (W / 2) / tan(DEG / 2)``.
4. The photo's EXIF: ``FocalLengthIn35mmFilm``, the focal length of the lens that gives the
   same angle of view on a 36 x 24 mm frame, which this package takes over the diagonal
   (``f = f35 * sqrt(W^2 + H^2) / sqrt(36^2 + 24^2)``); or else ``FocalLength`` in mm with the
   sensor's pixel pitch (``FocalPlaneXResolution`` and its unit, scaled by
   ``W / PixelXDimension`` when the photo was resized since).

An option wins over EXIF. Without one, a photo with no usable EXIF is refused (the message
names it and suggests ``--fov``). Except with ``--intrinsics``, the principal point is the
photo's centre, ``((W - 1) / 2, (H - 1) / 2)``.

>>> K, where = photo_intrinsics((480, 640), {}, fov=90.0)
>>> round(K[0, 0].item(), 9), K[0, 2].item(), K[1, 2].item(), where
(320.0, 319.5, 239.5, '--fov 90')
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from numbers import Real
from pathlib import Path
from typing import Any

import torch

from ..cameras import intrinsics_matrix
from ..files import read_json

__all__ = [
    "DIAGONAL_35MM",
    "exif_focal_px",
    "focal_from_fov",
    "photo_intrinsics",
    "read_intrinsics_file",
    "check_intrinsics",
]

#: The diagonal of a 36 x 24 mm frame, over which ``FocalLengthIn35mmFilm`` is taken (mm).
DIAGONAL_35MM = math.hypot(36.0, 24.0)

_FOCAL_35MM, _FOCAL_MM = 0xA405, 0x920A
_PLANE_X_RES, _PLANE_UNIT, _PIXEL_X = 0xA20E, 0xA210, 0xA002
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}  # FocalPlaneResolutionUnit -> mm per unit


def _positive(value: Any) -> float | None:
    """An EXIF number (int, or a rational that may be 0/0) as a positive float, else None."""
    try:
        x = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return x if math.isfinite(x) and x > 0 else None


def exif_focal_px(exif: Mapping[int, Any], size: tuple[int, int]) -> tuple[float, str] | None:
    """The focal length in pixels from EXIF tags, and which tags gave it, or ``None``.

    Args:
        exif: ``{tag number: value}`` (IFD0 and the Exif sub-IFD).
        size: ``(H, W)`` of the photo as stored.

    >>> f, where = exif_focal_px({0xA405: 36}, (2000, 3000))  # 36 mm equivalent: W = 36 mm
    >>> round(f, 6), where
    (3000.0, 'EXIF FocalLengthIn35mmFilm 36 mm')
    >>> exif_focal_px({0x920A: 4.2}, (3000, 4000)) is None  # no sensor size: unknown
    True
    """
    H, W = size
    f35 = _positive(exif.get(_FOCAL_35MM))
    if f35 is not None:
        return f35 * math.hypot(W, H) / DIAGONAL_35MM, f"EXIF FocalLengthIn35mmFilm {f35:g} mm"
    f_mm = _positive(exif.get(_FOCAL_MM))
    res = _positive(exif.get(_PLANE_X_RES))
    unit = _UNIT_MM.get(int(exif.get(_PLANE_UNIT, 2) or 2)) if res else None
    if f_mm is None or res is None or unit is None:
        return None
    pixels_per_mm = res / unit
    stored_w = _positive(exif.get(_PIXEL_X))
    if stored_w is not None:
        pixels_per_mm *= W / stored_w  # resized since the shot: the pitch scales with it
    return f_mm * pixels_per_mm, f"EXIF FocalLength {f_mm:g} mm and FocalPlaneXResolution"


def focal_from_fov(fov_deg: float, width: int) -> float:
    """``fx`` of a horizontal field of view ``fov_deg`` across ``width`` pixels.

    >>> round(focal_from_fov(90.0, 640), 6)
    320.0
    """
    if not (isinstance(fov_deg, Real) and 0 < fov_deg < 180):
        raise ValueError(f"--fov: expected degrees between 0 and 180, got {fov_deg!r}")
    return (width / 2) / math.tan(math.radians(fov_deg) / 2)


def check_intrinsics(K: Any, where: str, size: tuple[int, int]) -> torch.Tensor:
    """``K`` as a float64 ``(3, 3)`` tensor, checked: finite, positive focal lengths, no skew,
    last row ``(0, 0, 1)``, the principal point inside the image of ``size (H, W)``.

    Raises:
        ValueError: naming ``where`` the matrix came from and what is wrong with it.
    """
    try:
        K = torch.as_tensor(K, dtype=torch.float64)
    except (TypeError, ValueError, RuntimeError):
        raise ValueError(f"{where}: K is not a 3 x 3 matrix of numbers") from None
    if K.shape != (3, 3):
        raise ValueError(f"{where}: K: expected shape (3, 3), got {tuple(K.shape)}")
    if not torch.isfinite(K).all():
        raise ValueError(f"{where}: K holds non-finite values")
    if not torch.equal(K[2], torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)):
        raise ValueError(f"{where}: K's last row must be 0 0 1, got {K[2].tolist()}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"{where}: K's focal lengths must be positive, got {K[0, 0]}, {K[1, 1]}")
    if K[0, 1] != 0 or K[1, 0] != 0:
        raise ValueError(f"{where}: K has skew, which COLMAP's PINHOLE camera cannot hold")
    H, W = size
    cx, cy = float(K[0, 2]), float(K[1, 2])
    if not (-0.5 <= cx <= W - 0.5 and -0.5 <= cy <= H - 0.5):
        raise ValueError(
            f"{where}: principal point ({cx:g}, {cy:g}) is outside the {W}x{H} image (K is in "
            "pixels of the photo as stored, top-left pixel centre (0, 0))"
        )
    return K


def read_intrinsics_file(path: str | os.PathLike) -> dict[str | None, Any]:
    """An ``--intrinsics`` file (see the module docstring) as ``{file name: K}``, where the key
    ``None`` holds the one ``K`` of every photo.

    Raises:
        FileNotFoundError: no such file.
        ValueError: not JSON, or none of the accepted forms.
    """
    path = Path(path)
    data = read_json(path)
    if isinstance(data, list):
        return {None: data}
    if isinstance(data, dict) and "K" in data:
        return {None: data["K"]}
    if isinstance(data, dict) and isinstance(data.get("cameras"), list):
        out: dict[str | None, Any] = {}
        for i, cam in enumerate(data["cameras"]):
            if not (isinstance(cam, dict) and "file" in cam and "K" in cam):
                raise ValueError(f"--intrinsics {path}: cameras[{i}] needs the keys file and K")
            out[Path(str(cam["file"])).name] = cam["K"]
        return out
    raise ValueError(
        f'--intrinsics {path}: expected a 3 x 3 K, {{"K": ...}} or '
        '{"cameras": [{"file": ..., "K": ...}, ...]}'
    )


def photo_intrinsics(
    size: tuple[int, int],
    exif: Mapping[int, Any],
    name: str = "photo",
    fov: float | None = None,
    focal_px: float | None = None,
    intrinsics: Mapping[str | None, Any] | None = None,
    intrinsics_file: str = "FILE",
) -> tuple[torch.Tensor, str]:
    """The ``K (3, 3)`` float64 of one photo of ``size (H, W)``, and where it came from.

    Args:
        size: ``(H, W)`` as stored.
        exif: its EXIF tags.
        name: its file name (the key into ``intrinsics``; for messages).
        fov, focal_px: the options (see the module docstring); at most one of them, or
            ``intrinsics``, may be given.
        intrinsics: :func:`read_intrinsics_file`'s dict.
        intrinsics_file: the path ``intrinsics`` was read from, for messages.

    Raises:
        ValueError: no option and no usable EXIF; a photo the intrinsics file does not name;
            a bad ``K`` or option.
    """
    H, W = size
    given = [o for o in (fov, focal_px, intrinsics) if o is not None]
    if len(given) > 1:
        raise ValueError("give at most one of --fov, --focal-px and --intrinsics")
    if intrinsics is not None:
        if name not in intrinsics and None not in intrinsics:
            raise ValueError(f"--intrinsics {intrinsics_file}: no K for the photo {name}")
        where = f"--intrinsics {intrinsics_file}"
        K = intrinsics.get(name, intrinsics.get(None))
        return check_intrinsics(K, f"{where} ({name})", size), where
    if focal_px is not None:
        if not (isinstance(focal_px, Real) and math.isfinite(focal_px) and focal_px > 0):
            raise ValueError(f"--focal-px: expected a positive number of pixels, got {focal_px!r}")
        f, where = float(focal_px), f"--focal-px {focal_px:g}"
    elif fov is not None:
        f, where = focal_from_fov(fov, W), f"--fov {fov:g}"
    else:
        found = exif_focal_px(exif, size)
        if found is None:
            raise ValueError(
                f"{name}: no focal length in its EXIF, so its intrinsics are unknown; give the "
                "horizontal field of view, --fov DEG (about 67 for a phone's main camera), "
                "--focal-px F or --intrinsics FILE"
            )
        f, where = found
    K = intrinsics_matrix(f, f, (W - 1) / 2, (H - 1) / 2).to(torch.float64)
    return check_intrinsics(K, f"{name} ({where})", size), where
