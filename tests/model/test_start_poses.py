"""Perturbed starting poses, and the refiner started from given poses."""

import math

import torch

from sparsepose_lite.cameras import camera_centers
from sparsepose_lite.model import SparsePose, SparsePoseConfig
from sparsepose_lite.model.start_poses import perturb_poses
from sparsepose_lite.rotations import geodesic_angle, random_rotations


def test_perturbation_angles_follow_the_half_normal_and_keep_camera_0():
    g = torch.Generator().manual_seed(1)
    R = random_rotations(400 * 4, generator=g).view(400, 4, 3, 3)
    R[:, 0] = torch.eye(3)
    t = torch.randn(400, 4, 3, generator=g)
    t[:, 0] = 0
    mask = torch.ones(400, 4, dtype=torch.bool)
    mask[:, 3] = False  # a padded camera is left alone
    Rp, tp = perturb_poses(R, t, mask, rot_deg=10.0, trans=0.0, generator=g)
    ang = torch.rad2deg(geodesic_angle(Rp, R))
    assert torch.equal(Rp[:, [0, 3]], R[:, [0, 3]]) and torch.equal(tp[:, [0, 3]], t[:, [0, 3]])
    # the median of |N(0, 10)| is 10 * 0.6745 = 6.74 degrees
    assert abs(float(ang[:, 1:3].median()) - 6.74) < 0.5
    # the centre does not move when trans = 0: the camera turned about itself
    assert torch.allclose(camera_centers(Rp, tp), camera_centers(R, t), atol=1e-5)


def test_centres_move_by_the_given_scale():
    g = torch.Generator().manual_seed(2)
    R = torch.eye(3).expand(2000, 2, 3, 3).clone()
    t = torch.zeros(2000, 2, 3)
    Rp, tp = perturb_poses(R, t, torch.ones(2000, 2, dtype=torch.bool), 0.0, 0.1, g)
    moved = camera_centers(Rp, tp)[:, 1]
    assert abs(float(moved.std(0).mean()) - 0.1) < 0.01 and torch.allclose(Rp, R)


def test_the_refiner_starts_from_given_poses():
    torch.manual_seed(0)
    model = SparsePose(SparsePoseConfig(refine_steps=2, n_points=16)).eval()
    B, C = 1, 3
    K = torch.tensor([[60.0, 0, 31.5], [0, 60.0, 31.5], [0, 0, 1]]).expand(B, C, 3, 3)
    images, mask = torch.rand(B, C, 3, 64, 64), torch.ones(B, C, dtype=torch.bool)
    R0 = torch.eye(3).expand(B, C, 3, 3).clone()
    c, s = math.cos(0.3), math.sin(0.3)
    R0[0, 1] = torch.tensor([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    t0 = torch.zeros(B, C, 3)
    t0[0, 1, 0] = 0.5
    with torch.no_grad():
        out = model(images, K, mask, start=(R0, t0))
    assert torch.equal(out["R_steps"][0], R0) and torch.equal(out["t_steps"][0], t0)
    assert "q_init" not in out and out["R_steps"].shape[0] == 3
