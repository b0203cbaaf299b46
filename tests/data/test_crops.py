"""Crops: the square box, resampling that matches the crop's intrinsics, depth crops."""

from __future__ import annotations

import pytest
import torch

from sparsepose_lite.cameras import crop_resize_intrinsics
from sparsepose_lite.data import crops, dataset
from sparsepose_lite.data.crops import crop_nearest, crop_resize, square_box


def test_dataset_module_still_offers_the_crops():
    assert dataset.square_box is crops.square_box and dataset.crop_resize is crops.crop_resize


def test_square_box_hand_worked():
    m = torch.zeros(30, 50)
    m[10:20, 20:40] = 1  # 20 wide, 10 high, centre (30, 15)
    assert square_box(m, margin=0.1).tolist() == [19, 4, 41, 26]  # side ceil(22.0) = 22


@pytest.mark.parametrize(
    "box, size", [((5, 3, 29, 27), 12), ((5, 3, 29, 27), 40), ((-6, -4, 30, 32), 18)]
)
def test_crop_content_matches_crop_intrinsics(box, size):
    # a linear ramp I(u, v) = 0.01 u + 0.02 v + 0.1 sampled at OpenCV pixel centres; after the
    # crop, each output pixel must hold the ramp's value at the source point that the adjusted
    # K says it shows (exact for bilinear resampling of a linear function, away from borders)
    H, W = 32, 36
    v, u = torch.meshgrid(
        torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64), indexing="ij"
    )
    ramp = lambda uu, vv: 0.01 * uu + 0.02 * vv + 0.1
    img = ramp(u, v)[None]
    b = torch.tensor(box)
    out = crop_resize(img.double(), b, size)[0].double()
    K = torch.tensor([[50.0, 0, 17], [0, 50.0, 15], [0, 0, 1]], dtype=torch.float64)
    Kc = crop_resize_intrinsics(K, b.double(), (size, size))
    vv, uu = torch.meshgrid(
        torch.arange(size, dtype=torch.float64),
        torch.arange(size, dtype=torch.float64),
        indexing="ij",
    )
    src = torch.stack([uu, vv, torch.ones_like(uu)], -1) @ (K @ torch.linalg.inv(Kc)).T
    foot = (b[2] - b[0]).item() / size + 1  # footprint of the resampling filter in source pixels
    lo_u, hi_u = (
        max(0, b[0].item()) + foot,
        min(W, b[2].item()) - 1 - foot,
    )  # away from image and crop edges
    lo_v, hi_v = max(0, b[1].item()) + foot, min(H, b[3].item()) - 1 - foot
    inside = (
        (src[..., 0] > lo_u) & (src[..., 0] < hi_u) & (src[..., 1] > lo_v) & (src[..., 1] < hi_v)
    )
    assert inside.sum() > 20
    err = (out - ramp(src[..., 0], src[..., 1]))[inside].abs().max()
    assert err < 1e-5


def test_crop_pads_with_zeros_outside_the_image():
    img = torch.ones(1, 10, 10)
    out = crop_resize(img, torch.tensor([-10, 0, 10, 20]), 20)  # left half and bottom half outside
    assert out[0, :10, :10].max() == 0 and out[0, 10:, :].max() == 0
    assert torch.allclose(out[0, :10, 10:], torch.ones(10, 10))


def test_crop_nearest_by_hand():
    # box (2, 0, 6, 4) of a 4 x 8 depth map whose value is 10 * row + column, resized to 2 x 2:
    # each output pixel spans 2 x 2 source pixels; its centre (i + 0.5) * 2 = 1 or 3 from the
    # box's corner is a pixel edge, and floor takes the pixel after it: columns 3, 5, rows 1, 3.
    # A box past the image's right edge (columns 7, 9 of 8) reads 0 there.
    depth = (10 * torch.arange(4.0)[:, None] + torch.arange(8.0)[None])[None]
    out = crop_nearest(depth, torch.tensor([2, 0, 6, 4]), 2)[0]
    assert out.tolist() == [[13, 15], [33, 35]]
    out = crop_nearest(depth, torch.tensor([6, 0, 10, 4]), 2)[0]
    assert out.tolist() == [[17, 0], [37, 0]]
