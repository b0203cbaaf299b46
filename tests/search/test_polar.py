"""The polar ground warp: frames, yaw, poses, and sampling on the pixel grid."""

import math

import torch

from sparsepose_lite.cameras import look_at, project
from sparsepose_lite.rotations import geodesic_angle
from sparsepose_lite.search.polar import (
    camera_yaw,
    ground_frames,
    polar_ground_points,
    poses_from_yaw,
    sample_polar,
)
from sparsepose_lite.world import make_sequence


def _orbit_cameras(n=12, elevation=30.0, radius=2.5, roll_deg=0.0):
    az = torch.arange(n, dtype=torch.float64) * (2 * math.pi / n) + 0.3
    el = math.radians(elevation)
    eye = radius * torch.stack(
        [
            math.cos(el) * torch.cos(az),
            math.cos(el) * torch.sin(az),
            torch.full_like(az, math.sin(el)),
        ],
        1,
    )
    target = torch.tensor([0.05, -0.03, 0.02], dtype=torch.float64).expand(n, 3)
    R, t = look_at(eye, target)
    return R, t, az


def test_ground_frames_are_rotations_with_up_as_z():
    up = torch.nn.functional.normalize(torch.randn(50, 3, dtype=torch.float64), dim=-1)
    up[:, 1] = -up[:, 1].abs() - 0.5  # up points roughly to -y (image up)
    B = ground_frames(up)
    assert torch.allclose(
        B.transpose(-1, -2) @ B, torch.eye(3, dtype=torch.float64).expand(50, 3, 3), atol=1e-9
    )
    assert torch.allclose(torch.linalg.det(B), torch.ones(50, dtype=torch.float64))
    assert torch.allclose(B[..., 2], torch.nn.functional.normalize(up, dim=-1))
    assert torch.all(B[:, 2, 0] < 0)  # x points towards the camera: against its forward axis


def test_yaw_of_look_at_cameras_is_their_azimuth_and_poses_round_trip():
    R, t, az = _orbit_cameras()
    yaw = camera_yaw(R)
    # looking at (almost) the origin, the backward axis points to the camera's azimuth
    err = torch.rad2deg(((yaw - az + math.pi) % (2 * math.pi)) - math.pi).abs()
    assert float(err.max()) < 2.0
    R2, t2 = poses_from_yaw(R[:, :, 2], t, yaw)
    assert float(torch.rad2deg(geodesic_angle(R2, R)).max()) < 1e-6 and torch.equal(t2, t)


def test_a_world_point_lies_at_polar_angle_azimuth_minus_yaw():
    """A ground point at azimuth psi about the centre, seen by a camera of yaw theta, is at polar
    angle psi - theta of that camera's grid: the fact the circular shift rests on."""
    R, t, _ = _orbit_cameras(n=5)
    gz = -0.4
    centre_w = torch.tensor([0.0, 0.0, gz], dtype=torch.float64)
    NA = 360
    radii = torch.tensor([1.0], dtype=torch.float64)
    for k in range(5):
        B = ground_frames(R[k, :, 2])
        centre_c = R[k] @ centre_w + t[k]
        P = polar_ground_points(B, centre_c, radii, NA)[0]  # (NA, 3) camera frame
        psi = math.radians(100.0)
        X = centre_w + torch.tensor([math.cos(psi), math.sin(psi), 0.0], dtype=torch.float64)
        x_cam = R[k] @ X + t[k]
        j = int(((psi - float(camera_yaw(R[k]))) % (2 * math.pi)) / (2 * math.pi) * NA + 0.5) % NA
        assert float((P[j] - x_cam).norm()) < 2 * math.pi / NA * 1.01


def test_sampling_reads_the_pixel_where_the_point_projects():
    """Ray-cast a known scene (the world's renderer), project a ground point with the package's
    projection, and the polar sample at that point equals the image's value at that pixel."""
    seq = make_sequence("mug", seed=3, n_frames=10, image_size=64)
    out = seq.render([0, 5])
    K, R, t = out["K"].double(), out["R"].double(), out["t"].double()
    gray = out["rgb"].mean(1, keepdim=True).double()
    for k in range(2):
        u = torch.tensor([20.0, 50.0], dtype=torch.float64)  # a pixel centre on the ground
        # the ground point seen at pixel (20, 50): intersect that ray with z = ground_z
        ray_c = torch.linalg.solve(K[k], torch.tensor([u[0], u[1], 1.0], dtype=torch.float64))
        c_w = -R[k].T @ t[k]
        d_w = R[k].T @ ray_c
        s = (seq.scene.surroundings.ground_z - c_w[2]) / d_w[2]
        X_c = R[k] @ (c_w + s * d_w) + t[k]
        uv, depth = project(
            X_c[None], K[k], torch.eye(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64)
        )
        assert torch.allclose(uv[0], u, atol=1e-9) and float(depth[0]) > 0
        values, valid = sample_polar(gray[k : k + 1], K[k : k + 1], X_c.view(1, 1, 1, 3))
        assert float(valid) == 1.0
        assert abs(float(values) - float(gray[k, 0, 50, 20])) < 1e-6
