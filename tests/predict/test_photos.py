import numpy as np
import pytest
import torch
from PIL import Image

from sparsepose_lite.cameras import intrinsics_matrix, project
from sparsepose_lite.predict.photos import (
    downscale_factor,
    find_mask,
    list_photos,
    read_mask,
    read_photo,
)
from sparsepose_lite.predict.views import working_intrinsics

from .conftest import write_photo


def test_a_folder_gives_its_images_sorted_and_files_keep_their_order(tmp_path):
    for name in ("b.JPG", "a.png", "c.jpeg"):
        write_photo(tmp_path / "f" / name)
    (tmp_path / "f" / "notes.txt").write_text("not a photo")
    (tmp_path / "f" / "sub").mkdir()
    assert [p.name for p in list_photos(tmp_path / "f")] == ["a.png", "b.JPG", "c.jpeg"]
    files = [tmp_path / "f" / "c.jpeg", tmp_path / "f" / "a.png"]
    assert list_photos(files) == files


def test_listing_refuses_what_the_exports_cannot_name(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.txt").write_text("no photos here")
    with pytest.raises(ValueError, match="no images in this folder"):
        list_photos(tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match="no such file or folder"):
        list_photos(tmp_path / "missing")
    a, b = write_photo(tmp_path / "a" / "x.png"), write_photo(tmp_path / "b" / "x.png")
    with pytest.raises(ValueError, match="two photos named x.png"):
        list_photos([a, b])
    with pytest.raises(ValueError, match="spaces"):
        list_photos([write_photo(tmp_path / "my photo.png")])


@pytest.mark.parametrize("mode", ["L", "RGBA", "P", "RGB"])
def test_every_mode_reads_as_rgb_uint8(tmp_path, mode):
    path = write_photo(tmp_path / "p.png", size=(20, 24), mode=mode)
    photo = read_photo(path)
    with Image.open(path) as im:
        expected = np.asarray(im.convert("RGB"))
    assert photo.pixels.dtype == np.uint8 and photo.pixels.shape == (20, 24, 3)
    assert np.array_equal(photo.pixels, expected) and photo.size == (20, 24)
    if mode == "L":  # gray repeated
        assert np.array_equal(photo.pixels[..., 0], photo.pixels[..., 2])


def test_a_corrupt_or_truncated_file_is_named(tmp_path):
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"not an image at all")
    with pytest.raises(ValueError, match="bad.jpg: not a readable image"):
        read_photo(bad)
    good = write_photo(tmp_path / "good.jpg", size=(64, 64))
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(good.read_bytes()[:300])
    with pytest.raises(ValueError, match="cut.jpg: not a readable image"):
        read_photo(cut)


def test_large_photos_are_block_averaged_and_their_K_follows_exactly(tmp_path):
    H, W, f = 33, 50, 4  # max side 16 -> factor 4; the last 2 columns and 1 row are dropped
    rgb = (np.arange(H * W * 3) % 251).astype(np.uint8).reshape(H, W, 3)
    path = tmp_path / "big.png"
    Image.fromarray(rgb).save(path)
    photo = read_photo(path, max_side=16)
    assert downscale_factor((H, W), 16) == f and photo.factor == f
    assert photo.pixels.shape == (8, 12, 3) and photo.kept_box == (0.0, 0.0, 48.0, 32.0)
    block = rgb[4:8, 8:12].astype(np.float64).mean((0, 1))  # output pixel (1, 2)
    assert np.abs(photo.pixels[1, 2] - block).max() <= 0.5
    # a point seen at pixel u of the photo as stored is at (u + 0.5) / f - 0.5 downscaled
    K = intrinsics_matrix(20.0, 22.0, 6.5, 4.0).double()
    Kw = working_intrinsics(photo, K)
    X = torch.tensor([[0.3, -0.2, 2.0]], dtype=torch.float64)
    u, _ = project(X, K, torch.eye(3), torch.zeros(3))
    uw, _ = project(X, Kw, torch.eye(3), torch.zeros(3))
    assert torch.allclose(uw, (u + 0.5) / f - 0.5, atol=1e-12)


def test_masks_are_their_alpha_or_gray_level_at_the_photos_grid(tmp_path):
    photo = read_photo(write_photo(tmp_path / "p.png", size=(16, 16)))
    gray = np.zeros((16, 16), np.uint8)
    gray[2:5, 3:6] = 255
    (tmp_path / "m").mkdir()
    Image.fromarray(gray).save(tmp_path / "m" / "p.png")
    m = read_mask(find_mask(tmp_path / "m", photo), photo)
    assert m.dtype == np.float32 and m.shape == (16, 16) and m.sum() == 9.0
    rgba = np.zeros((16, 16, 4), np.uint8)
    rgba[..., :3] = 255  # white everywhere, but opaque only on the object
    rgba[1:3, 1:3, 3] = 255
    Image.fromarray(rgba, "RGBA").save(tmp_path / "m" / "p.png")
    assert read_mask(tmp_path / "m" / "p.png", photo).sum() == 4.0
    Image.fromarray(np.zeros((16, 17), np.uint8)).save(tmp_path / "m" / "p.png")
    with pytest.raises(ValueError, match="the mask is 17x16 pixels, its photo p.png 16x16"):
        read_mask(tmp_path / "m" / "p.png", photo)
    (tmp_path / "other").mkdir()
    with pytest.raises(FileNotFoundError, match="no mask for p.png"):
        find_mask(tmp_path / "other", photo)
    with pytest.raises(FileNotFoundError, match="--masks .*: no such folder"):
        find_mask(tmp_path / "missing", photo)


def test_a_16_bit_photo_and_mask_keep_their_gray_levels(tmp_path):
    gray = np.repeat(np.linspace(0, 65535, 16).round().astype(np.uint16)[None], 16, axis=0)
    Image.fromarray(gray).save(tmp_path / "g.png")  # mode I;16, not all white
    photo = read_photo(tmp_path / "g.png")
    expected = np.round(gray / 257.0).astype(np.uint8)
    np.testing.assert_array_equal(photo.pixels, np.repeat(expected[..., None], 3, -1))
    assert 127 <= photo.pixels[0, 8, 0] <= 147  # the middle is grey
    mask = read_mask(tmp_path / "g.png", photo)
    np.testing.assert_allclose(mask, expected / 255.0, atol=1e-6)


@pytest.mark.parametrize("size", [(2, 2), (15, 64)])
def test_photos_below_the_models_smallest_side_are_refused_naming_it(tmp_path, size):
    path = write_photo(tmp_path / "tiny.png", size=size)
    with pytest.raises(ValueError, match=rf"tiny.png: {size[1]}x{size[0]} pixels: below the "
                       "smallest image side the model takes, 16 pixels"):  # fmt: skip
        read_photo(path)
    read_photo(write_photo(tmp_path / "least.png", size=(16, 16)))
