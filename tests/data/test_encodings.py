"""Decoding an image of any mode that Pillow reads to RGB in [0, 1] (``rgb_float``)."""

import numpy as np
import pytest
from PIL import Image

from sparsepose_lite.data.encodings import load_image, rgb_float

#: A gradient across 5 columns (2 rows): its middle column is mid grey.
G = np.linspace(0.0, 1.0, 5)


def _gray(values: np.ndarray, dtype) -> np.ndarray:
    return np.ascontiguousarray(np.repeat(values[None], 2, axis=0).astype(dtype))


def _palette() -> Image.Image:
    im = Image.frombytes("P", (5, 2), _gray(np.round(G * 255), np.uint8).tobytes())
    im.putpalette([v for i in range(256) for v in (i, i, i)])  # index i is gray i
    return im


def _cmyk() -> Image.Image:
    k = _gray(np.round((1 - G) * 255), np.uint8)  # black ink only: RGB = 255 - K
    zero = np.zeros_like(k)
    return Image.fromarray(np.stack([zero, zero, zero, k], -1), "CMYK")


def _with_alpha(mode: str) -> Image.Image:
    gray = _gray(np.round(G * 255), np.uint8)
    alpha = np.full_like(gray, 60)  # dropped, not composited
    if mode == "LA":
        return Image.fromarray(np.stack([gray, alpha], -1), "LA")
    return Image.fromarray(np.stack([gray, gray, gray, alpha], -1), "RGBA")


#: mode -> (the image, the file format that keeps the mode, the gray levels it must read as).
CASES = {
    "L": (lambda: Image.fromarray(_gray(np.round(G * 255), np.uint8)), "png", G),
    "LA": (lambda: _with_alpha("LA"), "png", G),
    "P": (_palette, "png", G),
    "RGBA": (lambda: _with_alpha("RGBA"), "png", G),
    "I;16": (lambda: Image.fromarray(_gray(np.round(G * 65535), np.uint16)), "png", G),
    # 16-bit values held as 32-bit integers: divided by 65535, not by their own maximum
    "I": (lambda: Image.fromarray(_gray(np.round(G * 30000), np.int32)), "tiff", G * 30000 / 65535),
    "I beyond 16 bits": (lambda: Image.fromarray(_gray(G * 1e6 - 5000, np.int32)), "tiff", G),
    "F": (lambda: Image.fromarray(_gray(G, np.float32)), "tiff", G),
    "F beyond [0, 1]": (lambda: Image.fromarray(_gray(G * 1000 - 200, np.float32)), "tiff", G),
    "CMYK": (_cmyk, "tiff", G),
}


@pytest.mark.parametrize("case", CASES)
def test_every_mode_reads_as_its_gray_levels_in_rgb(case, tmp_path):
    make, fmt, expected = CASES[case]
    image = make()
    path = tmp_path / f"image.{fmt}"
    image.save(path)
    with Image.open(path) as im:
        assert im.mode == image.mode == case.split()[0]  # the file kept the mode
        rgb = rgb_float(im)
    assert rgb.shape == (2, 5, 3) and rgb.dtype == np.float32
    np.testing.assert_allclose(rgb, np.broadcast_to(expected[None, :, None], rgb.shape), atol=0.003)
    assert abs(rgb[0, 2, 0] - expected[2]) < 0.003  # mid grey is ~0.5, not white
    # CO3D's reader too, as 8 bits
    np.testing.assert_allclose(load_image(path) / 255.0, rgb, atol=0.5 / 255 + 1e-6)


def test_colour_channels_stay_apart_and_a_float_image_must_be_finite():
    rgb = np.stack([_gray(G * 255, np.uint8), _gray((1 - G) * 255, np.uint8)] * 2, -1)
    out = rgb_float(Image.fromarray(rgb, "RGBA"))
    np.testing.assert_array_equal(out, rgb[..., :3] / np.float32(255))
    with pytest.raises(ValueError, match="NaN or infinite"):
        rgb_float(Image.fromarray(_gray(np.array([0, np.nan, 1, 1, 1]), np.float32)))
