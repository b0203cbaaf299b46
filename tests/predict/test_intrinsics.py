import json
import math

import pytest
import torch
from PIL import TiffImagePlugin

from sparsepose_lite.predict.intrinsics import (
    exif_focal_px,
    focal_from_fov,
    photo_intrinsics,
    read_intrinsics_file,
)
from sparsepose_lite.predict.photos import read_photo

from .conftest import write_photo

F35, FMM, XRES, UNIT, PIXEL_X = 0xA405, 0x920A, 0xA20E, 0xA210, 0xA002


def test_35mm_equivalent_focal_length_is_taken_over_the_diagonal():
    # a 4:3 photo of 4000 x 3000 (diagonal 5000 px) with a 26 mm equivalent lens
    f, where = exif_focal_px({F35: 26}, (3000, 4000))
    assert f == pytest.approx(26 * 5000 / math.hypot(36, 24)) and "FocalLengthIn35mmFilm" in where
    # on a 3:2 photo that is the same as 36 mm across the width
    f, _ = exif_focal_px({F35: 50}, (2000, 3000))
    assert f == pytest.approx(50 / 36 * 3000)


def test_focal_length_in_mm_needs_the_sensor_pitch():
    # 4.25 mm lens, 1000 pixels per cm on the focal plane: 425 px
    f, where = exif_focal_px({FMM: 4.25, XRES: 1000, UNIT: 3}, (300, 400))
    assert f == pytest.approx(425.0) and "FocalLength 4.25 mm" in where
    # the same shot saved at half the width: half the focal length in pixels
    f, _ = exif_focal_px({FMM: 4.25, XRES: 1000, UNIT: 3, PIXEL_X: 800}, (300, 400))
    assert f == pytest.approx(212.5)
    assert exif_focal_px({FMM: 4.25}, (300, 400)) is None
    zero = TiffImagePlugin.IFDRational(0, 0)  # cameras write 0/0 for "unknown"
    assert exif_focal_px({F35: zero, FMM: zero, XRES: 1000}, (300, 400)) is None


def test_exif_of_a_real_file_is_read_and_an_option_wins_over_it(tmp_path):
    photo = read_photo(write_photo(tmp_path / "e.jpg", size=(300, 400), exif={F35: 26}))
    K, where = photo_intrinsics(photo.size, photo.exif, photo.name)
    assert K[0, 0].item() == pytest.approx(26 * 500 / math.hypot(36, 24))
    assert (K[0, 2].item(), K[1, 2].item()) == (199.5, 149.5) and where.startswith("EXIF")
    K, where = photo_intrinsics(photo.size, photo.exif, photo.name, fov=90.0)
    assert K[0, 0].item() == pytest.approx(200.0) and where == "--fov 90"
    K, where = photo_intrinsics(photo.size, photo.exif, photo.name, focal_px=123.0)
    assert K[1, 1].item() == 123.0 and where == "--focal-px 123"


def test_no_exif_and_no_option_is_refused_suggesting_fov():
    with pytest.raises(ValueError, match=r"a\.jpg: no focal length in its EXIF.*--fov DEG"):
        photo_intrinsics((30, 40), {}, "a.jpg")


@pytest.mark.parametrize("bad", [0.0, 180.0, -5.0, float("nan")])
def test_fov_outside_0_180_is_refused(bad):
    with pytest.raises(ValueError, match="--fov"):
        focal_from_fov(bad, 100)


def test_the_intrinsics_file_forms(tmp_path):
    K = [[100.0, 0.0, 31.5], [0.0, 101.0, 23.5], [0.0, 0.0, 1.0]]
    for i, content in enumerate(
        [K, {"K": K}, {"cameras": [{"file": "sub/a.png", "K": K, "R": None}]}]
    ):
        path = tmp_path / f"k{i}.json"
        path.write_text(json.dumps(content))
        table = read_intrinsics_file(path)
        got, where = photo_intrinsics((48, 64), {}, "a.png", intrinsics=table, intrinsics_file=path)
        assert torch.equal(got, torch.tensor(K, dtype=torch.float64)) and str(path) in where
    with pytest.raises(ValueError, match="no K for the photo b.png"):
        photo_intrinsics((48, 64), {}, "b.png", intrinsics=table)
    (tmp_path / "bad.json").write_text(json.dumps({"fx": 1}))
    with pytest.raises(ValueError, match="expected a 3 x 3 K"):
        read_intrinsics_file(tmp_path / "bad.json")


@pytest.mark.parametrize(
    "K, message",
    [
        ([[100, 1, 30], [0, 100, 20], [0, 0, 1]], "skew"),
        ([[100, 0, 90], [0, 100, 20], [0, 0, 1]], "outside the 64x48 image"),
        ([[-100, 0, 30], [0, 100, 20], [0, 0, 1]], "must be positive"),
        ([[100, 0, 30], [0, 100, 20], [0, 0, 2]], "last row"),
        ([[100, 0], [0, 100]], r"expected shape \(3, 3\)"),
    ],
)
def test_a_bad_K_is_named(K, message):
    with pytest.raises(ValueError, match=message):
        photo_intrinsics((48, 64), {}, "a.png", intrinsics={None: K}, intrinsics_file="k.json")
