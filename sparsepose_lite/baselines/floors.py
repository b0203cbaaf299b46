"""The floors: two methods that never look at the images, reported beside every real one.

* ``identity``: every camera at ``R = I``, ``t = (0, 0, d)`` with ``d`` the prior's typical
  camera distance (:data:`PRIOR_DISTANCE`). All cameras sit at one point and look the same way:
  the constant prediction a regressor collapses to when it learns nothing. Its RRA@θ is the
  fraction of ground-truth pairs that are within θ of each other, i.e. how narrow the
  baselines are; its CC score is that of predicting the centroid (the similarity alignment of
  a single point is the ground-truth centroid), which is lenient at small C.
* ``random``: each camera an independent draw from the world's camera prior -- a camera of a
  fresh orbit (:func:`sparsepose_lite.world.sample_orbit` with one frame: on the upper
  hemisphere at 5-45 degrees elevation, any azimuth, looking at the object with a small roll).
  This is what a model scores by learning the prior and nothing else. Same seed, same poses.

>>> import torch
>>> from sparsepose_lite.baselines import get_method, PoseProblem
>>> problem = PoseProblem(images=torch.zeros(4, 3, 8, 8), K=torch.eye(3), seed=1)
>>> a, b = get_method("random")(problem), get_method("random")(problem)
>>> bool(torch.equal(a.R, b.R)), a.registered.all().item()
(True, True)
"""

from __future__ import annotations

import numpy as np
import torch

from ..world.orbits import sample_orbit
from .base import PoseMethod, PoseProblem, PoseResult

__all__ = ["IdentityFloor", "RandomFromPrior", "sample_prior_cameras", "PRIOR_DISTANCE"]

# Typical camera distance of the world's orbits (object of size ~1, 40-60 degree field of view).
PRIOR_DISTANCE = 2.5


def sample_prior_cameras(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` independent cameras from the world's camera prior.

    Args:
        n: number of cameras.
        seed: any integer.

    Returns:
        ``R (n, 3, 3)``, ``t (n, 3)`` float64, OpenCV world-to-camera, world +z up.
    """
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x5EED])
    seeds = rng.integers(0, 2**31 - 1, size=n)
    Rs, ts = [], []
    for s in seeds.tolist():
        orbit = sample_orbit(int(s), n_frames=1, image_size=64)
        Rs.append(orbit.R[0].double())
        ts.append(orbit.t[0].double())
    return torch.stack(Rs), torch.stack(ts)


class IdentityFloor(PoseMethod):
    """Floor: every camera at R = I, t = (0, 0, 2.5): one constant pose, images ignored."""

    needs_images = False

    def predict(self, problem: PoseProblem) -> PoseResult:
        C = problem.num_views
        R = torch.eye(3, dtype=torch.float64).expand(C, 3, 3).clone()
        t = torch.tensor([0.0, 0.0, PRIOR_DISTANCE], dtype=torch.float64).expand(C, 3).clone()
        return PoseResult(R, t, torch.ones(C, dtype=torch.bool))


class RandomFromPrior(PoseMethod):
    """Floor: each camera drawn independently from the world's camera prior (seeded per problem)."""

    needs_images = False

    def predict(self, problem: PoseProblem) -> PoseResult:
        C = problem.num_views
        R, t = sample_prior_cameras(C, problem.seed)
        return PoseResult(R, t, torch.ones(C, dtype=torch.bool))
