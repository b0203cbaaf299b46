"""CO3D's file encodings: gzip JSON (``.jgz``), RGB images, masks and depth maps, and the
decoding of an image of any mode to RGB (:func:`rgb_float`).

* RGB as JPEG or PNG; masks as uint8 PNG of ``P(foreground) * 255``; depth as a 16-bit PNG
  whose uint16 values are the bits of float16 ``depth / scale_adjustment``; annotations as
  gzip-compressed JSON.
* The same object always gives the same bytes: gzip ``mtime = 0`` over
  :func:`sparsepose_lite.files.dumps_json` (sorted keys), PNG (which carries no timestamp).
  Files are written atomically (:func:`sparsepose_lite.files.atomic_write_bytes`).
* Readers raise ``FileNotFoundError`` / ``ValueError`` naming the file and the annotation
  field it came from, never a bare PIL error.
"""

from __future__ import annotations

import gzip
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_write_bytes, dumps_json

# PIL loads inside the functions: this module is read by --help (sparsepose_lite.cli), which answers
# without PIL.

# ----------------------------------------------------------------------------- .jgz


def gzip_bytes(data: bytes) -> bytes:
    """Gzip ``data`` deterministically (no file name, ``mtime = 0`` in the header)."""
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0, compresslevel=6) as f:
        f.write(data)
    return buf.getvalue()


def write_jgz(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as gzip-compressed JSON (CO3D's ``.jgz``), atomically and reproducibly."""
    atomic_write_bytes(path, gzip_bytes(dumps_json(obj)))


def read_jgz(path: str | os.PathLike) -> Any:
    """Read a gzip JSON file, with an error naming the file when it is missing or corrupt."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: annotation file not found")
    try:
        with gzip.open(path, "rt", encoding="utf8") as f:
            return json.load(f)
    except (OSError, EOFError, ValueError) as err:  # BadGzipFile is an OSError
        raise ValueError(f"{path}: not a readable gzip JSON file ({err})") from None


# ----------------------------------------------------------------------------- encodings


def encode_png(array: np.ndarray, compress_level: int = 1) -> bytes:
    """PNG bytes of a uint8 ``(H, W)`` / ``(H, W, 3)`` or uint16 ``(H, W)`` array.

    PNG has no timestamp, so the same array always gives the same bytes.
    """
    from PIL import Image

    if array.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"encode_png: expected uint8 or uint16, got {array.dtype}")
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(array)).save(
        buf, format="PNG", compress_level=compress_level
    )
    return buf.getvalue()


def encode_image(rgb: np.ndarray, ext: str = "png", jpeg_quality: int = 95) -> bytes:
    """Encode a uint8 ``(H, W, 3)`` image as PNG or JPEG (by ``ext``)."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[-1] != 3:
        raise ValueError(f"encode_image: expected uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")
    if ext == "png":
        return encode_png(rgb)
    if ext in ("jpg", "jpeg"):
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(rgb).save(buf, format="JPEG", quality=jpeg_quality)
        return buf.getvalue()
    raise ValueError(f"encode_image: unknown image format {ext!r} (use 'png' or 'jpg')")


def jpeg_roundtrip(rgb: np.ndarray, quality: int) -> np.ndarray:
    """A uint8 ``(H, W, 3)`` image as it reads back after saving it as JPEG at ``quality``."""
    from PIL import Image

    with Image.open(io.BytesIO(encode_image(rgb, "jpg", int(quality)))) as img:
        return rgb_uint8(img)


def encode_mask(mask: np.ndarray) -> bytes:
    """Encode a foreground probability ``(H, W)`` in [0, 1] (or bool) as CO3D's uint8 PNG."""
    m = np.clip(np.asarray(mask, dtype=np.float32), 0.0, 1.0)
    return encode_png(np.round(m * 255.0).astype(np.uint8))


def encode_depth(depth: np.ndarray, scale_adjustment: float = 1.0) -> bytes:
    """Encode depth ``(H, W)`` as CO3D does: float16 ``depth / scale_adjustment`` as uint16 PNG.

    Non-finite or negative depth is stored as 0 (no depth).
    """
    d = np.asarray(depth, dtype=np.float32) / float(scale_adjustment)
    d = np.where(np.isfinite(d) & (d > 0), d, 0.0)
    if d.ndim != 2:
        raise ValueError(f"encode_depth: expected (H, W), got {d.shape}")
    if d.max(initial=0.0) > np.finfo(np.float16).max:
        raise ValueError(
            f"encode_depth: depth / scale_adjustment reaches {d.max():.4g}, beyond float16; "
            "raise scale_adjustment"
        )
    return encode_png(d.astype(np.float16).view(np.uint16))


# ----------------------------------------------------------------------------- decoding

#: The 16-bit modes of Pillow (16-bit grayscale PNG and TIFF): values divided by 65535.
MODES_16BIT = ("I;16", "I;16L", "I;16B", "I;16N")
#: The modes wider than 8 bits per channel, which Pillow's ``convert("RGB")`` clips at 255.
WIDE_MODES = (*MODES_16BIT, "I", "F")


def rgb_float(img) -> np.ndarray:
    """The pixels of a PIL image as float32 ``(H, W, 3)`` RGB in [0, 1], whatever its mode.

    * 8-bit modes (``1``, ``L``, ``P``, ``RGB``, ``CMYK``, ``YCbCr``, ...) as Pillow converts
      them to RGB, divided by 255: grayscale repeated, a palette expanded, an alpha channel
      (``LA``, ``PA``, ``RGBA``) dropped.
    * 16-bit grayscale (:data:`MODES_16BIT`) divided by 65535.
    * 32-bit integers (``I``) divided by 65535 when they are all within 0..65535 (a 16-bit
      image held as ``I``); otherwise scaled by the image's own range, ``(x - min) / (max -
      min)``.
    * 32-bit floats (``F``) as they are when all within [0, 1]; otherwise scaled by the
      image's own range, as ``I``.

    Pillow's own ``convert("RGB")`` clips the wider modes (:data:`WIDE_MODES`) at 255, which
    makes most 16-bit images all white.

    Raises:
        ValueError: a float image with NaN or infinite values.

    >>> from PIL import Image
    >>> gray16 = Image.fromarray(np.array([[0, 32768, 65535]], dtype=np.uint16))
    >>> gray16.mode, rgb_float(gray16)[0, :, 0].round(3).tolist()
    ('I;16', [0.0, 0.5, 1.0])
    """
    if img.mode not in WIDE_MODES:
        return np.asarray(img.convert("RGB"), dtype=np.float32) / 255.0
    x = np.asarray(img, dtype=np.float64)
    if img.mode == "F" and not np.isfinite(x).all():
        raise ValueError("a float image with NaN or infinite values")
    lo, hi = (float(x.min()), float(x.max())) if x.size else (0.0, 1.0)
    if img.mode in MODES_16BIT or (img.mode == "I" and lo >= 0 and hi <= 65535):
        x = x / 65535.0
    elif not (img.mode == "F" and lo >= 0 and hi <= 1):
        x = (x - lo) / (hi - lo) if hi > lo else np.zeros_like(x)
    return np.repeat(x.astype(np.float32)[..., None], 3, axis=-1)


def rgb_uint8(img) -> np.ndarray:
    """:func:`rgb_float` as uint8 ``(H, W, 3)`` (rounded; 8-bit modes exactly as Pillow
    converts them to RGB)."""
    if img.mode not in WIDE_MODES:
        return np.asarray(img.convert("RGB"))
    return (rgb_float(img) * 255.0 + 0.5).astype(np.uint8)


def _open_image(path: Path, field_name: str):
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found (annotation field {field_name})")
    try:
        img = Image.open(path)
        img.load()
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as err:
        raise ValueError(
            f"{path}: corrupt or unreadable image (annotation field {field_name}): {err}"
        ) from None
    return img


def load_image(path: str | os.PathLike, field_name: str = "image.path") -> np.ndarray:
    """Read an image as uint8 ``(H, W, 3)`` RGB (any mode, :func:`rgb_uint8`); errors name the
    file and the annotation field."""
    with _open_image(Path(path), field_name) as img:
        return rgb_uint8(img)


def load_mask(path: str | os.PathLike, field_name: str = "mask.path") -> np.ndarray:
    """Read a CO3D mask PNG as foreground probability, float32 ``(H, W)`` in [0, 1]."""
    with _open_image(Path(path), field_name) as img:
        return np.asarray(img.convert("L"), dtype=np.float32) / 255.0


def load_depth(
    path: str | os.PathLike, scale_adjustment: float = 1.0, field_name: str = "depth.path"
) -> np.ndarray:
    """Read a CO3D depth PNG as float32 ``(H, W)``: float16 bits times ``scale_adjustment``.

    Example:
        >>> import tempfile, numpy as np
        >>> p = tempfile.mktemp(suffix=".png")
        >>> atomic_write_bytes(p, encode_depth(np.full((2, 3), 2.5)))
        >>> load_depth(p).tolist()
        [[2.5, 2.5, 2.5], [2.5, 2.5, 2.5]]
    """
    path = Path(path)
    with _open_image(path, field_name) as img:
        if img.mode not in ("I;16", "I;16B", "I"):
            raise ValueError(
                f"{path}: depth PNG must be 16-bit, got PIL mode {img.mode} ({field_name})"
            )
        bits = np.array(img, dtype=np.uint16)
    d = bits.view(np.float16).astype(np.float32) * float(scale_adjustment)
    d[~np.isfinite(d)] = 0.0
    return d
