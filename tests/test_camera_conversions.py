"""Conversions to and from PyTorch3D / CO3D, COLMAP and OpenGL: hand-worked examples, round
trips, and projections that agree pixel for pixel."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from sparsepose_lite import camera_conversions, cameras
from sparsepose_lite.camera_conversions import (
    colmap_from_opencv,
    opencv_from_colmap,
    opencv_from_opengl_c2w,
    opencv_from_pytorch3d,
    opengl_c2w_from_opencv,
    pytorch3d_from_opencv,
)
from sparsepose_lite.cameras import intrinsics_matrix, project, transform_points
from sparsepose_lite.rotations import axis_angle_to_matrix, random_rotations

from .geometry_strategies import axis_angles
from .test_cameras import random_cameras

f64 = torch.float64
FORMATS = ["ndc_isotropic", "ndc_norm_image_bounds"]


def test_cameras_module_still_offers_the_conversions():
    for name in camera_conversions.__all__:
        assert getattr(cameras, name) is getattr(camera_conversions, name)
        assert name in cameras.__all__
    with pytest.raises(AttributeError, match="no attribute 'opencv_from_blender'"):
        cameras.opencv_from_blender  # noqa: B018


# --------------------------------------------------------------------- PyTorch3D / CO3D


def p3d_project_reference(X, R, T, focal, pp, image_size_hw, fmt):
    """Independent reference: PyTorch3D's projection to NDC, then its rasterizer's pixel grid.

    PyTorch3D's rasterizer puts the centre of column ``i`` (of ``W``, left to right) at NDC
    ``x_i = (W - 1 - 2 i) / S`` and of row ``j`` at ``y_j = (H - 1 - 2 j) / S``, where ``S`` is
    the shorter side for ``ndc_isotropic`` (and ``W``, ``H`` for ``ndc_norm_image_bounds``): the
    image's outer edges at +-1 along the shorter side. Solved for ``i``, ``j``.
    """
    Xc = X @ R + T  # row vectors
    ndc = focal * Xc[..., :2] / Xc[..., 2:] + pp  # +X left, +Y up
    H, W = image_size_hw
    Sx, Sy = (min(H, W), min(H, W)) if fmt == "ndc_isotropic" else (W, H)
    return torch.stack([(W - 1 - ndc[..., 0] * Sx) / 2, (H - 1 - ndc[..., 1] * Sy) / 2], -1)


@pytest.mark.parametrize("fmt", FORMATS)
def test_opencv_from_pytorch3d_hand_worked(fmt):
    # R = I, T = (0, 0, 5), f_ndc = 2, p_ndc = (0.1, -0.2), image 100 x 200 (H x W). NDC 0 is the
    # image centre, ((200 - 1) / 2, (100 - 1) / 2) = (99.5, 49.5) on OpenCV's grid.
    # ndc_isotropic: s = 100 / 2 = 50 px per NDC unit on both axes: fx = fy = 2 * 50 = 100,
    #   cx = 99.5 - 0.1 * 50 = 94.5, cy = 49.5 + 0.2 * 50 = 59.5.
    # ndc_norm_image_bounds: s = (200 / 2, 100 / 2) = (100, 50): fx = 200, fy = 100,
    #   cx = 99.5 - 0.1 * 100 = 89.5, cy = 59.5.
    pp = torch.tensor([0.1, -0.2], dtype=f64)
    K, R, t = opencv_from_pytorch3d(
        torch.eye(3, dtype=f64), torch.tensor([0.0, 0, 5], dtype=f64),
        torch.tensor([2.0, 2.0], dtype=f64), pp, (100, 200), fmt,
    )  # fmt: skip
    fx, cx = (100.0, 94.5) if fmt == "ndc_isotropic" else (200.0, 89.5)
    assert K.tolist() == [[fx, 0, cx], [0, 100, 59.5], [0, 0, 1]]
    assert R.tolist() == [[-1, 0, 0], [0, -1, 0], [0, 0, 1]] and t.tolist() == [0, 0, 5]
    # world (1, 0, 0): PyTorch3D NDC x = 2 * 1 / 5 + 0.1 = 0.5 (left of centre), y = -0.2:
    # u = 99.5 - 0.5 * s_x (74.5 or 49.5), v = 49.5 + 0.2 * 50 = 59.5
    uv, _ = project(torch.tensor([[1.0, 0, 0]], dtype=f64), K, R, t)
    assert uv.tolist() == [[74.5 if fmt == "ndc_isotropic" else 49.5, 59.5]]
    # NDC +-1 are the image's outer edges, half a pixel beyond the outer pixel centres: with
    # p = 0, NDC x = +1 (X = Z / f = 2.5) is the left edge u = -0.5 (ndc_norm_image_bounds:
    # each side spans [-1, 1]) and NDC y = +1 the top edge v = -0.5 (the shorter side, both)
    K0, R0, t0 = opencv_from_pytorch3d(
        torch.eye(3, dtype=f64), torch.tensor([0.0, 0, 5], dtype=f64),
        torch.tensor([2.0, 2.0], dtype=f64), torch.zeros(2, dtype=f64), (100, 200), fmt,
    )  # fmt: skip
    edges = torch.tensor([[2.5, 0, 0], [-2.5, 0, 0], [0, 2.5, 0], [0, -2.5, 0]], dtype=f64)
    uv, _ = project(edges, K0, R0, t0)
    if fmt == "ndc_norm_image_bounds":
        assert uv[:2, 0].tolist() == [-0.5, 199.5]
    assert uv[2:, 1].tolist() == [-0.5, 99.5]


@pytest.mark.parametrize("fmt", FORMATS)
def test_pytorch3d_from_opencv_hand_worked(fmt):
    # K: fx = fy = 64, principal point (40, 31) on a 64 x 80 image (H x W), whose centre is
    # ((80 - 1) / 2, (64 - 1) / 2) = (39.5, 31.5); R = I, t = (1, 2, 3).
    # ndc_isotropic: s = 64 / 2 = 32: f_ndc = 64 / 32 = 2, p_ndc = ((39.5 - 40) / 32,
    #   (31.5 - 31) / 32) = (-1/64, 1/64).
    # ndc_norm_image_bounds: s = (40, 32): f_ndc = (1.6, 2), p_ndc = (-0.5 / 40, 0.5 / 32).
    # Rotation and translation: R_p3d = (F R)^T = F, T = F t with F = diag(-1, -1, 1).
    K = intrinsics_matrix(64.0, 64.0, 40.0, 31.0).to(f64)
    R, T, focal, pp = pytorch3d_from_opencv(
        K, torch.eye(3, dtype=f64), torch.tensor([1.0, 2, 3], dtype=f64), (64, 80), fmt
    )
    assert R.tolist() == [[-1, 0, 0], [0, -1, 0], [0, 0, 1]] and T.tolist() == [-1, -2, 3]
    if fmt == "ndc_isotropic":
        assert focal.tolist() == [2, 2] and pp.tolist() == [-1 / 64, 1 / 64]
    else:
        assert focal.tolist() == [1.6, 2] and pp.tolist() == [-0.5 / 40, 0.5 / 32]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("shape", ["square", "non-square"])
@given(aa=axis_angles(), seed=st.integers(0, 10_000))
def test_opencv_to_pytorch3d_and_back(fmt, shape, aa, seed):
    g = torch.Generator().manual_seed(seed)
    H, W = (int(n) for n in torch.randint(8, 400, (2,), generator=g))
    W = H if shape == "square" else W + (W == H)
    u = torch.rand(4, generator=g, dtype=f64)
    K = intrinsics_matrix(50 + 400 * u[0], 50 + 400 * u[1], W * u[2], H * u[3])
    R = axis_angle_to_matrix(aa)
    t = torch.randn(3, generator=g, dtype=f64)
    K2, R2, t2 = opencv_from_pytorch3d(*pytorch3d_from_opencv(K, R, t, (H, W), fmt), (H, W), fmt)
    for a, b in ((K2, K), (R2, R), (t2, t)):
        assert torch.allclose(a, b, atol=1e-10)


@pytest.mark.parametrize("fmt", FORMATS)
@given(aa=axis_angles(), seed=st.integers(0, 10_000))
def test_pytorch3d_conversion_matches_reference_projection_and_round_trips(fmt, aa, seed):
    g = torch.Generator().manual_seed(seed)
    R = axis_angle_to_matrix(aa)
    T = torch.tensor([0.1, -0.2, 4.0], dtype=f64) + 0.1 * torch.randn(3, generator=g, dtype=f64)
    focal = 1.5 + torch.rand(2, generator=g, dtype=f64)
    pp = 0.1 * torch.randn(2, generator=g, dtype=f64)
    hw = (
        int(torch.randint(20, 300, (1,), generator=g)),
        int(torch.randint(20, 300, (1,), generator=g)),
    )
    K, Rcv, tcv = opencv_from_pytorch3d(R, T, focal, pp, hw, fmt)
    X = torch.randn(8, 3, generator=g, dtype=f64) * 0.5
    uv, _ = project(X, K, Rcv, tcv)
    assert torch.allclose(uv, p3d_project_reference(X, R, T, focal, pp, hw, fmt), atol=1e-8)
    R2, T2, f2, p2 = pytorch3d_from_opencv(K, Rcv, tcv, hw, fmt)
    for a, b in ((R2, R), (T2, T), (f2, focal), (p2, pp)):
        assert torch.allclose(a, b, atol=1e-10)


def test_pytorch3d_batched_and_bad_input():
    R = random_rotations(5, torch.Generator().manual_seed(0), dtype=f64)
    T = torch.randn(5, 3, dtype=f64)
    K, Rc, tc = opencv_from_pytorch3d(
        R,
        T,
        torch.ones(5, 2, dtype=f64),
        torch.zeros(5, 2, dtype=f64),
        torch.tensor([[64, 80]] * 5),
        "ndc_isotropic",
    )
    assert K.shape == (5, 3, 3) and Rc.shape == (5, 3, 3) and tc.shape == (5, 3)
    with pytest.raises(ValueError, match="unknown intrinsics_format 'screen'"):
        opencv_from_pytorch3d(R, T, torch.ones(5, 2), torch.zeros(5, 2), (64, 64), "screen")
    with pytest.raises(ValueError, match="focal_length must be positive"):
        opencv_from_pytorch3d(R, T, -torch.ones(5, 2), torch.zeros(5, 2), (64, 64))
    with pytest.raises(ValueError, match=r"expected shape \(\.\.\., 3, 3\), got \(5, 3\)"):
        opencv_from_pytorch3d(T, T, torch.ones(5, 2), torch.zeros(5, 2), (64, 64))


# --------------------------------------------------------------------- COLMAP


def test_colmap_hand_example_and_round_trip():
    K = torch.tensor([[500.0, 0, 255.5], [0, 510.0, 191.5], [0, 0, 1]], dtype=f64)
    R = axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.pi / 2], dtype=f64))
    t = torch.tensor([1.0, 2.0, 3.0], dtype=f64)
    q, tv, params = colmap_from_opencv(K, R, t)
    assert torch.allclose(q, torch.tensor([math.sqrt(0.5), 0, 0, math.sqrt(0.5)], dtype=f64))
    assert torch.allclose(params, torch.tensor([500.0, 510.0, 256.0, 192.0], dtype=f64))  # +0.5
    K2, R2, t2 = opencv_from_colmap(q, tv, params)
    assert torch.allclose(K2, K) and torch.allclose(R2, R) and torch.allclose(t2, t)


def test_colmap_agrees_with_pycolmap_projection():
    pycolmap = pytest.importorskip("pycolmap")
    K = torch.tensor([[300.0, 0, 127.5], [0, 300.0, 95.5], [0, 0, 1]], dtype=f64)
    R, t = random_cameras(1, 11)
    R, t = R[0], t[0]
    q, tv, params = colmap_from_opencv(K, R, t)
    cam = pycolmap.Camera(model="PINHOLE", width=256, height=192, params=params.tolist())
    w, x, y, z = q.tolist()
    pose = pycolmap.Rigid3d(pycolmap.Rotation3d(np.array([x, y, z, w])), tv.numpy())
    X = torch.randn(5, 3, dtype=f64) * 0.3
    ours, _ = project(X, K, R, t)
    cam_pts = np.stack([pose * p for p in X.numpy()])
    theirs = np.stack([cam.img_from_cam(p) for p in cam_pts])[:, :2]
    # COLMAP pixels are ours + 0.5 (its top-left pixel centre is (0.5, 0.5))
    assert np.allclose(theirs, ours.numpy() + 0.5, atol=1e-6)


# --------------------------------------------------------------------- OpenGL / NeRF


def test_opengl_hand_example_and_round_trip():
    # OpenGL camera at (0, 0, 2) with identity orientation looks down -z at the origin
    c2w = torch.eye(4, dtype=f64)
    c2w[2, 3] = 2.0
    R, t = opencv_from_opengl_c2w(c2w)
    assert torch.allclose(R, torch.diag(torch.tensor([1.0, -1, -1], dtype=f64)))
    assert torch.allclose(t, torch.tensor([0.0, 0, 2], dtype=f64))
    # the origin is in front of the OpenCV camera, on its axis
    x = transform_points(R, t, torch.zeros(1, 3, dtype=f64))
    assert torch.allclose(x, torch.tensor([[0.0, 0, 2]], dtype=f64))
    assert torch.allclose(opengl_c2w_from_opencv(R, t), c2w)
    Rr, tr = random_cameras(6, 4)
    R2, t2 = opencv_from_opengl_c2w(opengl_c2w_from_opencv(Rr, tr))
    assert torch.allclose(R2, Rr) and torch.allclose(t2, tr)
    assert torch.allclose(opencv_from_opengl_c2w(opengl_c2w_from_opencv(Rr, tr)[:, :3])[0], Rr)
