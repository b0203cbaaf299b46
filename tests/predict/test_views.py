import inspect
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from PIL import Image

from sparsepose_lite.cameras import intrinsics_matrix, project, unproject
from sparsepose_lite.data import CO3DDataset
from sparsepose_lite.data.crops import square_box
from sparsepose_lite.predict.photos import read_photo
from sparsepose_lite.predict.views import NO_MASK_GUESS, method_views

EYE, ZERO = torch.eye(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64)


def dot_photo(path, size, dot):
    """A black photo of ``size (H, W)`` with a white 2 x 2 square whose top-left pixel is
    ``dot (u, v)`` (its centre at ``dot + 0.5``; on the 2 x 2 blocks of a downscale by 2 when
    ``dot`` is even)."""
    rgb = np.zeros((*size, 3), np.uint8)
    rgb[dot[1] : dot[1] + 2, dot[0] : dot[0] + 2] = 255
    Image.fromarray(rgb).save(path)
    return path


def centroid(image: torch.Tensor) -> torch.Tensor:
    """The brightness-weighted centre ``(u, v)`` of ``(3, H, W)``, on OpenCV's grid."""
    w = image.sum(0).double()
    v, u = torch.meshgrid(
        torch.arange(w.shape[0], dtype=torch.float64),
        torch.arange(w.shape[1], dtype=torch.float64),
        indexing="ij",
    )
    return torch.stack([(w * u).sum(), (w * v).sum()]) / w.sum()


def where_K_puts(dot, K_photo, K_view):
    """Where the 3D point seen at pixel ``dot`` of the photo is seen in the view."""
    X = unproject(
        torch.tensor([dot], dtype=torch.float64),
        torch.ones(1, dtype=torch.float64),
        K_photo,
        EYE,
        ZERO,
    )
    return project(X, K_view, EYE, ZERO)[0][0]


K0 = intrinsics_matrix(80.0, 80.0, 44.5, 29.5).double()  # a 90 x 60 photo


@pytest.mark.parametrize("max_side", [2048, 45])  # as stored, and downscaled by 2 first
def test_crops_and_full_frames_put_the_image_where_their_K_says(tmp_path, max_side):
    dot = (50, 26)
    photo = read_photo(dot_photo(tmp_path / "d.png", (60, 90), dot), max_side=max_side)
    other = read_photo(dot_photo(tmp_path / "e.png", (60, 90), (10, 10)), max_side=max_side)
    mask = np.zeros(photo.pixels.shape[:2], np.float32)
    mask[5 // photo.factor : 40 // photo.factor, 30 // photo.factor : 70 // photo.factor] = 1.0
    cases = {
        "crop": (SimpleNamespace(crop=True, needs_images=True, image_size=32), [mask, mask]),
        "centred": (SimpleNamespace(crop=True, needs_images=True, image_size=32), None),
        "full": (SimpleNamespace(crop=False, needs_images=True, image_size=20), None),
    }
    for name, (method, masks) in cases.items():
        views = method_views(method, [photo, other], [K0, K0], masks)
        expected = where_K_puts((dot[0] + 0.5, dot[1] + 0.5), K0, views.K[0])
        assert torch.allclose(centroid(views.images[0]), expected, atol=0.05), name
    full = method_views(cases["full"][0], [photo, other], [K0, K0])
    assert tuple(full.images.shape[-2:]) == (20, 30)  # the shorter side at image_size


def test_the_crop_box_is_the_training_crops(tmp_path):
    """The box of a mask is square_box's with its defaults, which are CO3DDataset's."""
    box_defaults = inspect.signature(square_box).parameters
    data_defaults = inspect.signature(CO3DDataset).parameters
    for name in ("margin", "mask_threshold"):
        ours = box_defaults["threshold" if name == "mask_threshold" else name].default
        assert ours == data_defaults[name].default
    photo = read_photo(dot_photo(tmp_path / "d.png", (60, 90), (1, 1)))
    mask = np.zeros((60, 90), np.float32)
    mask[10:30, 20:60] = 1.0  # 40 wide, 20 high: a square of side 44 centred on (40, 20)
    views = method_views(
        SimpleNamespace(crop=True, needs_images=True, image_size=44),
        [photo, photo],
        [K0, K0],
        [mask, mask],
    )
    assert torch.allclose(views.K[0], K0 - torch.tensor([[0, 0, 18], [0, 0, -2], [0, 0, 0]]))
    assert views.guesses == [] and views.notes == []


def test_what_is_guessed_and_noted(tmp_path):
    small = read_photo(dot_photo(tmp_path / "s.png", (30, 40), (3, 3)))
    large = read_photo(dot_photo(tmp_path / "l.png", (60, 90), (3, 3)))
    Ks = [intrinsics_matrix(40.0, 40.0, 19.5, 14.5).double(), K0]
    learned = SimpleNamespace(crop=True, needs_images=True, image_size=16)
    assert method_views(learned, [small, large], Ks).guesses == [NO_MASK_GUESS]
    floor = SimpleNamespace(crop=False, needs_images=False, image_size=None)
    assert method_views(floor, [small, large], Ks).guesses == []
    classical = SimpleNamespace(crop=False, needs_images=True, image_size=512)
    views = method_views(classical, [small, large], Ks)  # never enlarged; padded to 90 x 60
    assert tuple(views.images.shape) == (2, 3, 60, 90) and "padded" in views.notes[0]
    assert torch.equal(views.K, torch.stack(Ks)) and views.images[0, :, 30:].abs().max() == 0
