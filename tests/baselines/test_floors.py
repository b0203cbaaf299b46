import math

import numpy as np
import torch

from sparsepose_lite.baselines import PoseProblem, get_method
from sparsepose_lite.baselines.floors import PRIOR_DISTANCE, sample_prior_cameras
from sparsepose_lite.cameras import camera_centers, look_at
from sparsepose_lite.metrics import camera_metrics, pairwise_rotation_errors


def _ring(azimuths_deg, radius=2.0):
    """Cameras at elevation 0 on a circle around the origin, looking at it (world +z up)."""
    az = torch.deg2rad(torch.tensor(azimuths_deg, dtype=torch.float64))
    eye = radius * torch.stack([torch.cos(az), torch.sin(az), torch.zeros_like(az)], -1)
    return look_at(eye, torch.zeros_like(eye))


def _problem(C, seed=0):
    return PoseProblem(torch.zeros(C, 3, 8, 8), torch.eye(3), seed=seed)


def test_identity_scores_the_narrowness_of_the_baselines():
    # relative rotations of cameras on a ring are rotations about z by the azimuth gaps:
    # 12, 40 and 28 degrees, so a constant prediction is within 10/15/30 degrees for 0/1/2 pairs
    R_gt, t_gt = _ring([0.0, 12.0, 40.0])
    out = get_method("identity")(_problem(3))
    assert torch.equal(out.R, torch.eye(3, dtype=torch.float64).expand(3, 3, 3))
    assert out.t[:, 2].tolist() == [PRIOR_DISTANCE] * 3
    m = camera_metrics(out.R, out.t, R_gt, t_gt, out.registered)
    assert (
        m["rra@10"] == 0.0 and math.isclose(m["rra@15"], 1 / 3) and math.isclose(m["rra@30"], 2 / 3)
    )
    # one point aligned by a similarity lands on the ground-truth centroid: the error of camera i
    # is its distance to the centroid over the largest such distance
    c = camera_centers(R_gt, t_gt).numpy()
    d = np.linalg.norm(c - c.mean(0), axis=1)
    for tau in (0.1, 0.2):
        assert math.isclose(m[f"cc@{tau:g}"], float(np.mean(d / d.max() < tau)))


def test_identity_is_perfect_on_rotations_when_all_cameras_share_one():
    R_gt = torch.eye(3, dtype=torch.float64).expand(4, 3, 3)
    out = get_method("identity")(_problem(4))
    err, _ = pairwise_rotation_errors(out.R, R_gt, out.registered)
    assert float(err.max()) < 1e-6


def test_random_is_deterministic_per_seed_and_differs_across_seeds():
    a = get_method("random")(_problem(5, seed=3))
    b = get_method("random")(_problem(5, seed=3))
    c = get_method("random")(_problem(5, seed=4))
    assert torch.equal(a.R, b.R) and torch.equal(a.t, b.t)
    assert not torch.allclose(a.R, c.R)
    assert a.registered.all()


def test_random_draws_from_the_world_camera_prior():
    R, t = sample_prior_cameras(200, seed=0)
    c = camera_centers(R, t)
    elevation = torch.rad2deg(torch.asin(c[:, 2] / c.norm(dim=1)))
    assert elevation.min() >= 4.9 and elevation.max() <= 45.1  # upper hemisphere, 5-45 degrees
    # each camera looks at the object: its optical axis passes close to the origin
    z = R[:, 2, :]
    miss = torch.linalg.cross(-c, z, dim=-1).norm(dim=1)
    assert miss.max() < 0.25
    # upright up to a small roll: the image x axis is nearly horizontal
    assert torch.rad2deg(torch.asin(R[:, 0, 2].abs())).max() < 10
    # and every azimuth occurs: the quadrants are all populated
    az = torch.atan2(c[:, 1], c[:, 0])
    assert torch.histc(az, bins=4, min=-math.pi, max=math.pi).min() > 20


def test_random_scores_low_against_independent_ground_truth():
    R_gt, t_gt = sample_prior_cameras(60, seed=123)
    out = get_method("random")(_problem(60, seed=7))
    err, _ = pairwise_rotation_errors(out.R, R_gt, out.registered)
    # azimuths are independent: the relative rotation is right only by chance
    assert float((err < 15).double().mean()) < 0.15
    assert float(err.median()) > 40
