import math

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from sparsepose_lite.cameras import (
    DegenerateRaysError,
    camera_centers,
    canonicalize,
    crop_resize_intrinsics,
    intrinsics_matrix,
    invert_pose,
    look_at,
    principal_ray_intersection,
    project,
    relative_pose,
    transform_points,
    unproject,
)
from sparsepose_lite.rotations import axis_angle_to_matrix, is_rotation_matrix

from .geometry_strategies import axis_angles

f64 = torch.float64


def random_cameras(C, seed, target=None, radius=(2.0, 4.0), dtype=f64):
    """C cameras on a sphere around `target`, looking at it (like an object-centric capture)."""
    g = torch.Generator().manual_seed(seed)
    target = torch.zeros(3, dtype=dtype) if target is None else target
    d = torch.randn(C, 3, generator=g, dtype=dtype)
    d = d / d.norm(dim=-1, keepdim=True)
    r = radius[0] + (radius[1] - radius[0]) * torch.rand(C, 1, generator=g, dtype=dtype)
    up = torch.randn(C, 3, generator=g, dtype=dtype)
    return look_at(target + r * d, target.expand(C, 3), up)


# --------------------------------------------------------------------- basic pose algebra


def test_centres_and_inverse_hand_example():
    R = axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.pi / 2], dtype=f64))
    t = torch.tensor([1.0, 2.0, 3.0], dtype=f64)
    c = camera_centers(R, t)
    # R^T = rotation by -90 deg about z: (1, 2, 3) -> (2, -1, 3); c = -(2, -1, 3)
    assert torch.allclose(c, torch.tensor([-2.0, 1.0, -3.0], dtype=f64), atol=1e-12)
    # the centre maps to the camera origin
    assert torch.allclose(transform_points(R, t, c[None]), torch.zeros(1, 3, dtype=f64), atol=1e-12)
    Ri, ti = invert_pose(R, t)
    assert torch.allclose(Ri @ R, torch.eye(3, dtype=f64)) and torch.allclose(ti, c)


def test_relative_pose_maps_camera_i_to_camera_j():
    R, t = random_cameras(2, 0)
    Rij, tij = relative_pose(R[0], t[0], R[1], t[1])
    X = torch.randn(5, 3, dtype=f64)
    xi, xj = transform_points(R[0], t[0], X), transform_points(R[1], t[1], X)
    assert torch.allclose(transform_points(Rij, tij, xi), xj, atol=1e-12)


def test_look_at_hand_example_and_properties():
    R, t = look_at(torch.tensor([2.0, 0.0, 0.0], dtype=f64), torch.zeros(3, dtype=f64))
    expected = torch.tensor([[0.0, 1, 0], [0, 0, -1], [-1, 0, 0]], dtype=f64)
    assert torch.allclose(R, expected) and torch.allclose(t, torch.tensor([0.0, 0, 2], dtype=f64))
    # world up (+z) appears up (negative image y) for a point above the target
    K = intrinsics_matrix(100.0, 100.0, 50.0, 50.0).to(f64)
    uv, z = project(torch.tensor([[0.0, 0.0, 0.5]], dtype=f64), K, R, t)
    assert uv[0, 1] < 50 and abs(float(uv[0, 0]) - 50) < 1e-9 and z[0] > 0
    with pytest.raises(ValueError, match="parallel"):
        look_at(torch.tensor([0.0, 0, 2]), torch.zeros(3))
    with pytest.raises(ValueError, match="coincide"):
        look_at(torch.zeros(3), torch.zeros(3))


def test_project_hand_example_and_unproject_round_trip():
    K = torch.tensor([[100.0, 0, 32], [0, 120.0, 24], [0, 0, 1]], dtype=f64)
    R = torch.eye(3, dtype=f64)
    t = torch.tensor([0.0, 0.0, 1.0], dtype=f64)
    X = torch.tensor([[0.2, -0.1, 1.0]], dtype=f64)  # camera frame: (0.2, -0.1, 2.0)
    uv, z = project(X, K, R, t)
    assert torch.allclose(uv, torch.tensor([[32 + 100 * 0.1, 24 - 120 * 0.05]], dtype=f64))
    assert torch.allclose(z, torch.tensor([2.0], dtype=f64))
    Rr, tr = random_cameras(4, 3)
    pts = torch.randn(4, 10, 3, dtype=f64) * 0.5
    uv, z = project(pts, K.expand(4, 3, 3), Rr, tr)
    assert torch.allclose(unproject(uv, z, K.expand(4, 3, 3), Rr, tr), pts, atol=1e-10)


def test_project_promotes_mixed_dtypes():
    # a float64 K (as the data loader builds it) with float32 poses and points
    K = torch.tensor([[100.0, 0, 32], [0, 120.0, 24], [0, 0, 1]], dtype=f64)
    R, t = torch.eye(3), torch.tensor([0.0, 0.0, 1.0])
    X = torch.tensor([[0.2, -0.1, 1.0]])
    for args in ((X, K, R, t), (X.double(), K.float(), R, t.double())):
        uv, z = project(*args)
        assert uv.dtype == z.dtype == f64
        assert torch.allclose(uv, torch.tensor([[42.0, 18.0]], dtype=f64))  # as hand-worked above
        assert torch.allclose(z, torch.tensor([2.0], dtype=f64))


# --------------------------------------------------------------------- principal rays


def test_principal_ray_intersection_hand_example():
    # three cameras on the axes, all looking at (0.1, 0.2, 0.3)
    target = torch.tensor([0.1, 0.2, 0.3], dtype=f64)
    eyes = torch.tensor([[3.0, 0, 0], [0, 3.0, 0], [0, 0, 3.0]], dtype=f64)
    R, t = look_at(eyes, target.expand(3, 3), torch.tensor([1.0, 1.0, 0.0], dtype=f64))
    assert torch.allclose(principal_ray_intersection(R, t), target, atol=1e-12)


def test_principal_ray_intersection_skew_rays_hand_example():
    # two skew lines: x axis at z=0 and y axis at z=1 -> midpoint of the common normal (0,0,0.5)
    R0, t0 = look_at(torch.tensor([-5.0, 0, 0], dtype=f64), torch.zeros(3, dtype=f64))
    R1, t1 = look_at(
        torch.tensor([0.0, -5.0, 1.0], dtype=f64), torch.tensor([0.0, 0.0, 1.0], dtype=f64)
    )
    p = principal_ray_intersection(torch.stack([R0, R1]), torch.stack([t0, t1]))
    assert torch.allclose(p, torch.tensor([0.0, 0.0, 0.5], dtype=f64), atol=1e-12)


@given(st.integers(2, 9), st.integers(0, 10_000))
def test_principal_ray_intersection_recovers_common_target(C, seed):
    target = torch.randn(3, generator=torch.Generator().manual_seed(seed), dtype=f64)
    R, t = random_cameras(C, seed, target=target)
    assert torch.allclose(principal_ray_intersection(R, t), target, atol=1e-8)


@given(st.floats(1e-2, 0.3), st.integers(0, 1000))
def test_near_parallel_rays_still_exact_in_float64(spread_deg, seed):
    # cameras 3 units away, within `spread_deg` degrees of each other: nearly parallel rays
    g = torch.Generator().manual_seed(seed)
    C = 4
    ang = torch.deg2rad(torch.tensor(spread_deg, dtype=f64)) * torch.rand(C, generator=g, dtype=f64)
    eyes = torch.stack([3 * torch.sin(ang), torch.zeros(C, dtype=f64), 3 * torch.cos(ang)], -1)
    eyes[:, 1] = 0.01 * torch.randn(C, generator=g, dtype=f64)
    if float(ang.max() - ang.min()) < math.radians(5e-3):
        return
    R, t = look_at(eyes, torch.zeros(C, 3, dtype=f64), torch.tensor([0.0, 1.0, 0.0], dtype=f64))
    p = principal_ray_intersection(R, t, rel_tol=1e-12)
    assert float(p.norm()) < 1e-5


def test_parallel_rays_raise_or_fall_back():
    eyes = torch.tensor([[0.0, 0, -3], [1, 0, -3], [0, 1, -3]], dtype=f64)
    R = torch.eye(3, dtype=f64).expand(3, 3, 3)  # all looking along +z: parallel
    t = -(R @ eyes[..., None])[..., 0]
    with pytest.raises(DegenerateRaysError, match="parallel"):
        principal_ray_intersection(R, t)
    p = principal_ray_intersection(R, t, degenerate="fallback")
    assert torch.isfinite(p).all()
    # documented fallback: the point one mean camera distance ahead of the mean centre
    assert p[2] > -3


def test_principal_ray_intersection_mask_ignores_padded_cameras():
    R, t = random_cameras(5, 1)
    junk_R, junk_t = random_cameras(2, 2, target=torch.tensor([5.0, 5.0, 5.0], dtype=f64))
    RR, tt = torch.cat([R, junk_R]), torch.cat([t, junk_t])
    mask = torch.tensor([True] * 5 + [False] * 2)
    assert torch.allclose(
        principal_ray_intersection(RR, tt, mask=mask), principal_ray_intersection(R, t)
    )


def test_principal_ray_intersection_needs_two_cameras():
    R, t = random_cameras(1, 0)
    with pytest.raises(ValueError, match="at least 2"):
        principal_ray_intersection(R, t)


# --------------------------------------------------------------------- canonical frame


@given(st.integers(2, 9), st.integers(0, 10_000))
def test_canonical_frame_definition(C, seed):
    R, t = random_cameras(C, seed, target=torch.randn(3, dtype=f64))
    Rc, tc = canonicalize(R, t)
    assert torch.allclose(Rc[0], torch.eye(3, dtype=f64), atol=1e-12)
    assert torch.allclose(tc[0], torch.zeros(3, dtype=f64), atol=1e-12)
    p = principal_ray_intersection(Rc, tc)
    assert abs(float(p.norm()) - 1.0) < 1e-9
    assert bool(is_rotation_matrix(Rc, atol=1e-9).all())


@given(axis_angles(), st.floats(0.1, 10.0), st.integers(0, 10_000))
def test_canonical_frame_invariant_to_world_similarity(aa, s, seed):
    R, t = random_cameras(6, seed)
    Q = axis_angle_to_matrix(aa)
    b = torch.randn(3, generator=torch.Generator().manual_seed(seed), dtype=f64)
    # world x' = s Q x + b; cameras see the same images: R' = R Q^T, t' = s t - R Q^T b
    R2 = R @ Q.T
    t2 = s * t - (R2 @ b)
    Rc, tc = canonicalize(R, t)
    Rc2, tc2 = canonicalize(R2, t2)
    assert torch.allclose(Rc, Rc2, atol=1e-8) and torch.allclose(tc, tc2, atol=1e-8)


def test_canonicalize_batched_with_mask():
    R, t = random_cameras(4, 5)
    Rb = torch.stack([R, torch.cat([R[:3], torch.eye(3, dtype=f64)[None]])])
    tb = torch.stack([t, torch.cat([t[:3], torch.full((1, 3), 7.0, dtype=f64)])])
    mask = torch.tensor([[True] * 4, [True, True, True, False]])
    Rc, tc = canonicalize(Rb, tb, mask=mask)
    Rc3, tc3 = canonicalize(R[:3], t[:3])
    assert torch.allclose(Rc[1, :3], Rc3) and torch.allclose(tc[1, :3], tc3)
    assert torch.equal(tc[1, 3], torch.zeros(3, dtype=f64))


def test_canonicalize_gradcheck():
    R, t = random_cameras(3, 7)
    t = t.clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda tt: canonicalize(R, tt)[1], (t,))


# --------------------------------------------------------------------- intrinsics after crops


def test_crop_resize_intrinsics_matches_interpolated_image_content():
    H, W = 40, 60
    v, u = torch.meshgrid(torch.arange(H, dtype=f64), torch.arange(W, dtype=f64), indexing="ij")
    img = torch.stack([u, v])[None]  # each pixel stores its own (u, v)
    box = torch.tensor([10.0, 4.0, 50.0, 36.0], dtype=f64)  # 40 x 32 crop
    out_h, out_w = 16, 20
    crop = img[..., 4:36, 10:50]
    res = torch.nn.functional.interpolate(
        crop, size=(out_h, out_w), mode="bilinear", align_corners=False
    )
    K = torch.tensor([[80.0, 0, 29.5], [0, 80.0, 19.5], [0, 0, 1]], dtype=f64)
    K2 = crop_resize_intrinsics(K, box, (out_h, out_w))
    # a 3D point projecting to new pixel (i, j) must have old coordinates == the value stored there
    X = torch.randn(30, 3, dtype=f64) * 0.2 + torch.tensor([0.0, 0.0, 2.0], dtype=f64)
    uv_old, _ = project(X, K, torch.eye(3, dtype=f64), torch.zeros(3, dtype=f64))
    uv_new, _ = project(X, K2, torch.eye(3, dtype=f64), torch.zeros(3, dtype=f64))
    # sample the resized image (whose value is the old pixel coordinate) at uv_new, bilinearly
    grid = torch.stack(
        [(uv_new[:, 0] + 0.5) / out_w * 2 - 1, (uv_new[:, 1] + 0.5) / out_h * 2 - 1], -1
    )
    inside = (grid.abs() < 0.8).all(-1)
    sampled = torch.nn.functional.grid_sample(res, grid[None, None], align_corners=False)[0, :, 0].T
    assert inside.sum() > 10
    assert torch.allclose(sampled[inside], uv_old[inside], atol=1e-9)
