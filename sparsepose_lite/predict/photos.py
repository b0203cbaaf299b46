"""Reading photos: which files, their pixels (RGB, downscaled when very large), their EXIF,
and the masks of ``--masks``.

A photo is read once: its pixels as stored (the EXIF orientation tag is not applied, as COLMAP
and nerfstudio read them too, so that the poses and ``K`` are those of the stored pixel grid),
converted to RGB (grayscale repeated, palette expanded, an alpha channel dropped, 16-bit and
float images scaled to 8 bits: :func:`sparsepose_lite.data.encodings.rgb_float`), and
downscaled by a whole factor when its longer side is past :data:`MAX_SIDE`. The downscale
averages ``f x f`` blocks (``PIL.Image.reduce``) after dropping the last ``W mod f`` columns
and ``H mod f`` rows, so the intrinsics follow exactly:
:func:`sparsepose_lite.cameras.crop_resize_intrinsics` with the box of the kept pixels
(``docs/conventions.md``, "Pixel grid").

>>> import tempfile, pathlib
>>> from PIL import Image
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> for name in ("b.png", "a.jpg", "notes.txt"):
...     _ = (folder / name).write_bytes(b"")
>>> [p.name for p in list_photos([folder])]  # a folder: its images, sorted by name
['a.jpg', 'b.png']
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..command_options import check_image_side
from ..data.encodings import rgb_uint8

__all__ = [
    "IMAGE_SUFFIXES",
    "MAX_PHOTOS",
    "MAX_SIDE",
    "Photo",
    "downscale_factor",
    "find_mask",
    "list_photos",
    "read_mask",
    "read_photo",
]

#: The file endings taken from a folder (case-insensitive); a file named on its own may be any
#: image Pillow reads.
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")

#: The most photos of one object a prediction takes (the learned model's ``max_views``).
MAX_PHOTOS = 16

#: Photos whose longer side is past this many pixels are downscaled before anything else: no
#: method here reads more (the classical ones read 512-pixel frames, the model its crops).
MAX_SIDE = 2048

_EXIF_IFD = 0x8769  # the Exif sub-IFD of IFD0, where the focal-length tags live
_ORIENTATION = 0x0112


@dataclass
class Photo:
    """One photo as read.

    Attributes:
        path: the file.
        size: ``(H, W)`` of the photo as stored (the size its ``K`` is for).
        pixels: ``(h, w, 3)`` uint8 RGB: the photo, downscaled by ``factor``.
        factor: the whole downscale factor (1: as stored).
        exif: the EXIF tags of IFD0 and the Exif sub-IFD, ``{tag number: value}``.
    """

    path: Path
    size: tuple[int, int]
    pixels: np.ndarray = field(repr=False)
    factor: int = 1
    exif: dict[int, object] = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def kept_box(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)``, pixel edges: the part of the stored photo that ``pixels``
        covers (all of it, but for the rows and columns a downscale drops)."""
        h, w = self.pixels.shape[:2]
        return 0.0, 0.0, float(w * self.factor), float(h * self.factor)

    @property
    def orientation(self) -> int:
        """The EXIF orientation tag (1: upright as stored, or none)."""
        value = self.exif.get(_ORIENTATION, 1)
        return int(value) if isinstance(value, int) else 1


def list_photos(inputs: Sequence[str | os.PathLike] | str | os.PathLike) -> list[Path]:
    """The photo files of files and folders, in order: a file as given, a folder's images
    (:data:`IMAGE_SUFFIXES`, not its subfolders) sorted by name.

    Raises:
        FileNotFoundError: an input that does not exist.
        ValueError: a folder with no images; two photos with the same file name (the exports
            name photos by file name); a file name with white space (COLMAP's text model cannot
            hold it).
    """
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    files: list[Path] = []
    for item in map(Path, inputs):
        if item.is_dir():
            found = sorted(
                (p for p in item.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
                key=lambda p: p.name,
            )
            if not found:
                raise ValueError(
                    f"{item}: no images in this folder (looked for {', '.join(IMAGE_SUFFIXES)})"
                )
            files.extend(found)
        elif item.is_file():
            files.append(item)
        else:
            raise FileNotFoundError(f"{item}: no such file or folder")
    seen: dict[str, Path] = {}
    for p in files:
        if p.name in seen:
            raise ValueError(
                f"two photos named {p.name} ({seen[p.name]} and {p}): the exports name photos "
                "by file name; rename one"
            )
        if any(c.isspace() for c in p.name):
            raise ValueError(
                f"{p}: a file name with spaces, which COLMAP's text model cannot hold; rename it"
            )
        seen[p.name] = p
    return files


def _open(path: Path, what: str) -> Image.Image:
    """``Image.open`` with one-line errors naming the file (decoded now, not lazily)."""
    try:
        with warnings.catch_warnings():  # very large photos: downscaled right after
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(path)
            im.load()
        return im
    except Image.DecompressionBombError:
        raise ValueError(
            f"{path}: more pixels than Pillow opens safely ({Image.MAX_IMAGE_PIXELS * 2} at "
            "most); downscale the file first"
        ) from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as err:
        raise ValueError(f"{path}: not a readable {what} ({err})") from None


def _exif_tags(im: Image.Image) -> dict[int, object]:
    """IFD0 and the Exif sub-IFD as one ``{tag: value}`` dict (empty when there is none)."""
    try:
        exif = im.getexif()
        tags = dict(exif)
        tags.update(exif.get_ifd(_EXIF_IFD))
    except Exception:  # noqa: BLE001 -- a damaged EXIF block is no EXIF, not a bad photo
        return {}
    return tags


def _reduce(im: Image.Image, factor: int) -> Image.Image:
    """Average ``factor x factor`` blocks, after dropping the rows and columns past the last
    whole block (so every output pixel is one exact block)."""
    if factor == 1:
        return im
    W, H = im.size
    return im.crop((0, 0, W - W % factor, H - H % factor)).reduce(factor)


def downscale_factor(size: tuple[int, int], max_side: int = MAX_SIDE) -> int:
    """The least whole factor that brings the longer side of ``size (H, W)`` to ``max_side``
    or less.

    >>> downscale_factor((3000, 4000)), downscale_factor((1000, 2048))
    (2, 1)
    """
    return max(1, -(-max(size) // int(max_side)))


def read_photo(path: str | os.PathLike, max_side: int = MAX_SIDE) -> Photo:
    """Read one photo (see the module docstring).

    Raises:
        FileNotFoundError: no such file.
        ValueError: not a readable image (names the file).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    im = _open(path, "image")
    W, H = im.size
    check_image_side(min(W, H), f"{path}: {W}x{H} pixels")
    exif = _exif_tags(im)
    factor = downscale_factor((H, W), max_side)
    pixels = np.array(_reduce(Image.fromarray(rgb_uint8(im)), factor))
    im.close()
    return Photo(path, (H, W), pixels, factor, exif)


def read_mask(path: str | os.PathLike, photo: Photo) -> np.ndarray:
    """The mask of ``photo``: foreground probability ``(h, w)`` float32 in [0, 1] on the grid of
    ``photo.pixels`` (downscaled as the photo was).

    A mask with an alpha channel is its alpha; otherwise its gray level (white: the object).

    Raises:
        ValueError: not a readable image, or not the size of its photo.
    """
    path = Path(path)
    im = _open(path, "mask image")
    if im.size != (photo.size[1], photo.size[0]):
        raise ValueError(
            f"{path}: the mask is {im.size[0]}x{im.size[1]} pixels, its photo {photo.name} "
            f"{photo.size[1]}x{photo.size[0]}; give masks of the photos' own size"
        )
    alpha = im.mode in ("RGBA", "LA", "PA")
    gray = im.getchannel("A") if alpha else Image.fromarray(rgb_uint8(im)).convert("L")
    im.close()
    return np.asarray(_reduce(gray, photo.factor), dtype=np.float32) / 255.0


def find_mask(folder: str | os.PathLike, photo: Photo) -> Path:
    """The file in ``folder`` with the photo's stem (any image ending; ``.png`` first).

    Raises:
        FileNotFoundError: no such mask (names the stems looked for).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"--masks {folder}: no such folder")
    stem = photo.path.stem
    for suffix in (".png", *IMAGE_SUFFIXES):
        for candidate in (folder / (stem + suffix), folder / (stem + suffix.upper())):
            if candidate.is_file():
                return candidate
    raise FileNotFoundError(
        f"--masks {folder}: no mask for {photo.name} (looked for {stem}.png, .jpg, .jpeg)"
    )
