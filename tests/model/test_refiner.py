import math

import pytest
import torch

from sparsepose_lite.cameras import intrinsics_matrix, look_at, project
from sparsepose_lite.model.refiner import (
    PoseRefiner,
    ball_center_and_radius,
    sample_ball,
    sample_features,
)
from sparsepose_lite.rotations import axis_angle_to_matrix, geodesic_angle

from .conftest import tiny_config


def test_ball_samples_are_uniform_in_the_ball():
    g = torch.Generator().manual_seed(0)
    center = torch.tensor([[1.0, -2.0, 0.5], [0.0, 0.0, 3.0]], dtype=torch.float64)
    radius = torch.tensor([0.5, 2.0], dtype=torch.float64)
    pts = sample_ball(center, radius, 40_000, generator=g)
    d = (pts - center[:, None]).norm(dim=-1) / radius[:, None]
    assert pts.shape == (2, 40_000, 3)
    assert bool((d <= 1 + 1e-12).all())
    # uniform in volume: E[d] = 3/4, P(d < 1/2) = 1/8, mean at the centre
    assert torch.allclose(d.mean(1), torch.full((2,), 0.75, dtype=d.dtype), atol=0.005)
    assert torch.allclose(
        (d < 0.5).double().mean(1), torch.full((2,), 0.125, dtype=d.dtype), atol=0.006
    )
    assert torch.allclose(
        (pts.mean(1) - center) / radius[:, None], torch.zeros(2, 3, dtype=d.dtype), atol=0.01
    )
    # same seed, same points
    again = sample_ball(center, radius, 40_000, generator=torch.Generator().manual_seed(0))
    assert torch.equal(pts, again)


def test_ball_center_and_radius_of_cameras_looking_at_a_point():
    target = torch.tensor([0.3, -0.2, 1.0])
    eyes = target + 2.0 * torch.nn.functional.normalize(
        torch.randn(2, 5, 3, generator=torch.Generator().manual_seed(1)), dim=-1
    )
    R, t = look_at(eyes, target.expand(2, 5, 3), torch.tensor([0.0, 0.0, 1.0]).expand(2, 5, 3))
    mask = torch.ones(2, 5, dtype=torch.bool)
    mask[1, 3:] = False
    t = torch.where(mask[..., None], t, torch.full_like(t, 9.0))  # garbage at padded cameras
    c, r = ball_center_and_radius(R, t, mask)
    torch.testing.assert_close(c, target.expand(2, 3), atol=1e-4, rtol=0)
    torch.testing.assert_close(r, torch.full((2,), 2.0), atol=1e-4, rtol=0)
    # all-identical poses (an untrained model's output) do not fail
    c, r = ball_center_and_radius(
        torch.eye(3).expand(1, 3, 3, 3), torch.zeros(1, 3, 3), mask[:1, :3]
    )
    assert torch.isfinite(c).all() and torch.isfinite(r).all()


def _ramp_features(h, w, H, W):
    """Channel 0 = pixel u of each cell centre, channel 1 = pixel v (a feature map 'pattern')."""
    sx, sy = W / w, H / h
    u = (torch.arange(w) + 0.5) * sx - 0.5
    v = (torch.arange(h) + 0.5) * sy - 0.5
    return torch.stack([u[None, :].expand(h, w), v[:, None].expand(h, w)])


def test_sampling_reads_the_feature_at_the_projected_pixel():
    H, W, h, w = 64, 48, 16, 12
    fmap = _ramp_features(h, w, H, W).expand(1, 2, 2, h, w).clone()
    K = intrinsics_matrix(
        torch.tensor([50.0, 40.0]),
        torch.tensor([55.0, 45.0]),
        torch.tensor([23.5, 20.0]),
        torch.tensor([31.5, 30.0]),
    )[None]
    R = torch.stack([torch.eye(3), axis_angle_to_matrix(torch.tensor([0.1, -0.2, 0.05]))])[None]
    t = torch.tensor([[[0.0, 0.0, 0.0], [0.2, 0.1, 0.3]]])
    pts = torch.rand(1, 200, 3, generator=torch.Generator().manual_seed(0)) * torch.tensor(
        [1.0, 1.0, 2.0]
    ) + torch.tensor([-0.5, -0.5, 2.0])
    feats, valid = sample_features(fmap, pts, K, R, t, (H, W))
    uv, z = project(pts[:, None], K, R, t)  # the geometry module's projection, (1, 2, 200, 2)
    # bilinear interpolation of a linear ramp is exact between the outermost cell centres
    inner = (
        (uv[..., 0] > 2.0) & (uv[..., 0] < W - 3.0) & (uv[..., 1] > 2.0) & (uv[..., 1] < H - 3.0)
    )
    assert inner.sum() > 100
    assert bool(valid[inner].all())
    torch.testing.assert_close(feats[inner], uv[inner], atol=1e-4, rtol=0)
    # an exact cell centre returns exactly that cell's value
    cell = torch.zeros(1, 1, 1, h, w)
    cell[0, 0, 0, 5, 7] = 1.0
    u, v = (7 + 0.5) * 4 - 0.5, (5 + 0.5) * 4 - 0.5
    x_cam = torch.tensor([[[(u - 23.5) / 50.0 * 2, (v - 31.5) / 55.0 * 2, 2.0]]])
    f, ok = sample_features(
        cell, x_cam, K[:, :1], torch.eye(3)[None, None], torch.zeros(1, 1, 3), (H, W)
    )
    assert bool(ok.all()) and float(f[0, 0, 0, 0]) == pytest.approx(1.0, abs=1e-6)


def test_points_behind_or_outside_are_invalid_and_zero():
    H = W = 32
    fmap = torch.ones(1, 1, 4, 8, 8)
    K = intrinsics_matrix(30.0, 30.0, 15.5, 15.5)[None, None]
    pts = torch.tensor([[[0.0, 0.0, 2.0], [0.0, 0.0, -2.0], [5.0, 0.0, 1.0], [0.0, -9.0, 1.0]]])
    feats, valid = sample_features(
        fmap, pts, K, torch.eye(3)[None, None], torch.zeros(1, 1, 3), (H, W)
    )
    assert valid.tolist() == [[[True, False, False, False]]]
    assert feats[0, 0, 0].tolist() == [1.0] * 4 and bool((feats[0, 0, 1:] == 0).all())


def test_identity_delta_leaves_poses_unchanged():
    cfg = tiny_config()
    ref = PoseRefiner(cfg, feature_dim=16)
    with torch.no_grad():
        ref.n_pose.last.weight.zero_()
        ref.n_pose.last.bias.zero_()
    B, C = 2, 3
    R = axis_angle_to_matrix(0.3 * torch.randn(B, C, 3, generator=torch.Generator().manual_seed(0)))
    R[:, 0] = torch.eye(3)
    t = torch.randn(B, C, 3, generator=torch.Generator().manual_seed(1))
    t[:, 0] = 0
    t[:, 1:] += torch.tensor([0.0, 0.0, -1.0])
    K = intrinsics_matrix(40.0, 40.0, 15.5, 15.5).expand(B, C, 3, 3)
    mask = torch.ones(B, C, dtype=torch.bool)
    steps = ref(torch.randn(B, C, 16, 8, 8), K, (32, 32), mask, R, t)
    assert len(steps) == cfg.refine_steps
    for R_k, t_k in steps:
        torch.testing.assert_close(R_k, R, atol=1e-6, rtol=0)
        torch.testing.assert_close(t_k, t, atol=1e-6, rtol=0)


def test_updates_start_small_and_camera_0_stays_fixed():
    cfg = tiny_config()
    ref = PoseRefiner(cfg, feature_dim=16)
    B, C = 1, 4
    R, t = torch.eye(3).expand(B, C, 3, 3), torch.zeros(B, C, 3)
    K = intrinsics_matrix(40.0, 40.0, 15.5, 15.5).expand(B, C, 3, 3)
    with torch.no_grad():
        steps = ref(
            torch.randn(B, C, 16, 8, 8), K, (32, 32), torch.ones(B, C, dtype=torch.bool), R, t
        )
    R_T, t_T = steps[-1]
    assert torch.equal(R_T[:, 0], torch.eye(3)[None]) and torch.equal(t_T[:, 0], torch.zeros(1, 3))
    angle = geodesic_angle(R_T[:, 1:], torch.eye(3))
    assert float(angle.max()) < math.radians(2.0) and float(t_T.abs().max()) < 0.05
    assert float(angle.max()) > 0  # but they are updates


def test_no_resampling_reuses_the_points(monkeypatch):
    import sparsepose_lite.model.refiner as refiner_module

    calls = []
    real = refiner_module.sample_ball

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(refiner_module, "sample_ball", counting)
    B, C = 1, 3
    K = intrinsics_matrix(40.0, 40.0, 15.5, 15.5).expand(B, C, 3, 3)
    args = (
        torch.randn(B, C, 16, 8, 8),
        K,
        (32, 32),
        torch.ones(B, C, dtype=torch.bool),
        torch.eye(3).expand(B, C, 3, 3),
        torch.zeros(B, C, 3),
    )
    PoseRefiner(tiny_config(refine_steps=4), 16)(*args)
    assert len(calls) == 4
    calls.clear()
    PoseRefiner(tiny_config(refine_steps=4, resample_points=False), 16)(*args)
    assert len(calls) == 1
