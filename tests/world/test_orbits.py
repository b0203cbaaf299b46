"""Orbits: the ranges the design asks for, intrinsics that scale with the image size."""

import math

import numpy as np
import pytest
import torch

from sparsepose_lite.cameras import camera_centers
from sparsepose_lite.world import sample_orbit


@pytest.mark.parametrize("seed", range(6))
def test_orbit_ranges(seed):
    orbit = sample_orbit(seed, n_frames=100, image_size=128)
    K, R, t = orbit
    assert K.shape == (100, 3, 3) and R.shape == (100, 3, 3) and t.shape == (100, 3)
    # rotations
    eye = torch.eye(3).expand(100, 3, 3)
    assert torch.allclose(R @ R.transpose(1, 2), eye, atol=1e-5)
    assert torch.allclose(torch.linalg.det(R), torch.ones(100), atol=1e-5)
    c = camera_centers(R, t).double()
    r = c.norm(dim=1)
    elev = torch.rad2deg(torch.asin(c[:, 2] / r))
    assert elev.min() >= 5 - 1e-3 and elev.max() <= 45 + 1e-3
    az = np.unwrap(np.arctan2(c[:, 1].numpy(), c[:, 0].numpy()))
    arc = np.degrees(abs(az[-1] - az[0]))
    assert 180 - 1e-3 <= arc <= 360 + 1e-3
    steps = np.abs(np.diff(az))
    assert steps.max() > 1.3 * steps.min()  # uneven speed
    assert (r.max() - r.min()) / r.mean() > 0.02  # the distance varies
    # the optical axis passes near the object's centre (target jitter), never far off
    fwd = R[:, 2].double()
    miss = torch.linalg.cross(-c, fwd).norm(dim=1)  # distance of the origin from the axis
    assert miss.max() < 0.25 and miss.max() > 1e-4
    # small roll: the image x axis stays nearly horizontal
    assert torch.rad2deg(torch.asin(R[:, 0, 2].abs())).max() < 10
    fov = 2 * math.degrees(math.atan(64 / K[0, 0, 0].item()))
    assert 40 - 1e-3 <= fov <= 60 + 1e-3 and fov == pytest.approx(orbit.fov_deg, abs=1e-3)
    assert K[0, 0, 2].item() == 63.5 and K[0, 1, 2].item() == 63.5


def test_orbits_vary_with_seed_and_repeat_with_it():
    a, b, c = sample_orbit(1), sample_orbit(1), sample_orbit(2)
    assert torch.equal(a.R, b.R) and torch.equal(a.K, b.K)
    assert not torch.allclose(a.R, c.R)
    starts = [camera_centers(sample_orbit(s, 2).R, sample_orbit(s, 2).t)[0] for s in range(12)]
    az = [math.atan2(p[1], p[0]) for p in starts]
    assert np.std(az) > 0.5  # random start azimuth


def test_at_size_keeps_the_field_of_view():
    orbit = sample_orbit(4, n_frames=3, image_size=512)
    small = orbit.at_size(64)
    assert small.image_size == (64, 64)
    assert small.K[0, 0, 0].item() == pytest.approx(orbit.K[0, 0, 0].item() / 8, rel=1e-6)
    assert small.K[0, 0, 2].item() == pytest.approx(31.5, abs=1e-5)
    assert torch.equal(small.R, orbit.R)
    rect = orbit.at_size((48, 64))
    assert rect.K[0, 1, 2].item() == pytest.approx(23.5, abs=1e-5)
    non_square = sample_orbit(4, n_frames=3, image_size=(48, 64))
    assert non_square.K[0, 0, 2].item() == 31.5 and non_square.K[0, 1, 2].item() == 23.5


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_frames"):
        sample_orbit(0, n_frames=0)
    with pytest.raises(ValueError, match="image_size"):
        sample_orbit(0, image_size=(0, 4))
