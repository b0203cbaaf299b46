"""Photos for the ``predict`` tests: the committed sample's frames as plain files, and
photos made here with chosen sizes, modes and EXIF tags."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "data" / "synthetic" / "sample"
ROBOT = SAMPLE / "robot" / "robot_s0_0000"
EXIF_IFD = 0x8769


def write_photo(path: Path, size=(48, 64), mode="RGB", exif: dict | None = None, seed=0) -> Path:
    """A noise photo of ``size (H, W)`` in PIL ``mode``, with EXIF tags (Exif sub-IFD) if given."""
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, size=(*size, 3), dtype=np.uint8)
    im = Image.fromarray(rgb).convert(mode)
    kw = {}
    if exif:
        tags = Image.Exif()
        sub = tags.get_ifd(EXIF_IFD)
        for k, v in exif.items():
            (tags if k == 0x0112 else sub)[k] = v
        kw["exif"] = tags
    path.parent.mkdir(parents=True, exist_ok=True)
    im.save(path, **kw)
    return path


@pytest.fixture
def robot_folder(tmp_path) -> Path:
    """Five frames of the sample's robot sequence, copied as plain JPEGs (no annotations)."""
    folder = tmp_path / "robot"
    folder.mkdir()
    for n in (1, 3, 5, 7, 9):
        shutil.copy(ROBOT / "images" / f"frame{n:06d}.jpg", folder)
    return folder


@pytest.fixture
def photo_folder(tmp_path) -> Path:
    """Three 48 x 64 noise photos without EXIF."""
    folder = tmp_path / "photos"
    for i in range(3):
        write_photo(folder / f"p{i}.png", seed=i)
    return folder
