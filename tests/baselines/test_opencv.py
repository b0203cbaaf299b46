import numpy as np
import pytest
import torch

cv2 = pytest.importorskip("cv2")

from sparsepose_lite.baselines import PoseProblem, get_method  # noqa: E402
from sparsepose_lite.baselines.opencv import (  # noqa: E402
    PairGeometry,
    chain_rotations,
    object_centric_distances,
    two_view_pose,
)
from sparsepose_lite.cameras import camera_centers, look_at, relative_pose  # noqa: E402
from sparsepose_lite.metrics import camera_metrics, pairwise_rotation_errors  # noqa: E402


def _pairs_from_truth(R, t, edges):
    """Exact two-view geometry (unit baselines) for the given pairs of cameras."""
    out = {}
    for i, j in edges:
        Rij, tij = relative_pose(R[i], t[i], R[j], t[j])
        out[(i, j)] = PairGeometry(i, j, Rij.numpy(), (tij / tij.norm()).numpy(), 100, 100)
    return out


def _orbit(distances, azimuths_deg):
    az = torch.deg2rad(torch.tensor(azimuths_deg, dtype=torch.float64))
    d = torch.tensor(distances, dtype=torch.float64)
    eye = torch.stack([d * torch.cos(az), d * torch.sin(az), 0.4 * d], -1)
    return look_at(eye, torch.zeros_like(eye))


def test_chained_rotations_and_object_centric_distances_are_exact_on_exact_pairs():
    R, t = _orbit([2.0, 3.0, 2.5, 4.0], [0.0, 40.0, 100.0, 170.0])
    edges = [(0, 1), (1, 2), (2, 3), (0, 2)]
    pairs = _pairs_from_truth(R, t, edges)
    rot, root = chain_rotations(4, pairs, [(0, 1), (1, 2), (2, 3)])
    assert root == 0 and sorted(rot) == [0, 1, 2, 3]
    for k in range(4):  # world = camera 0: R_k R_0^T
        np.testing.assert_allclose(rot[k], (R[k] @ R[0].T).numpy(), atol=1e-9)
    lam = object_centric_distances(rot, list(pairs.values()), prior_weight=1e-6)
    true = np.array([2.0, 3.0, 2.5, 4.0])
    np.testing.assert_allclose([lam[k] for k in range(4)], true / true.mean(), rtol=1e-4)


def test_the_largest_component_is_kept_and_rooted_at_its_lowest_camera():
    R, t = _orbit([2.0] * 5, [0.0, 30.0, 60.0, 90.0, 120.0])
    pairs = _pairs_from_truth(R, t, [(1, 2), (2, 3), (0, 4)])
    rot, root = chain_rotations(5, pairs, [(1, 2), (2, 3), (0, 4)])
    assert root == 1 and sorted(rot) == [1, 2, 3]


def test_degenerate_point_sets_fail_quietly():
    K = np.array([[500.0, 0, 256], [0, 500.0, 256], [0, 0, 1]])
    same = np.full((30, 2), 100.0)
    assert two_view_pose(same, same, K, K) is None
    line = np.stack([np.linspace(0, 500, 30), np.zeros(30)], 1)
    two_view_pose(line, line + 1.0, K, K)  # must not raise
    assert two_view_pose(same[:4], same[:4], K, K) is None


def test_recovers_an_easy_problem(corner5):
    p = corner5
    out = get_method("opencv")(PoseProblem(p["images"], p["K"], seed=0))
    assert out.registered.all(), out.info
    err, _ = pairwise_rotation_errors(out.R, p["R"], out.registered)
    assert float(err.max()) < 3.0, err
    m = camera_metrics(out.R, out.t, p["R"], p["t"], out.registered)
    assert m["rra@10"] == 1.0 and m["cc@0.1"] == 1.0
    # the centres come out on each optical axis through the world origin, mean distance 1
    c = camera_centers(out.R, out.t)
    assert torch.allclose(out.t[:, :2], torch.zeros(5, 2, dtype=torch.float64))
    assert abs(float(c.norm(dim=1).mean()) - 1.0) < 1e-6


def test_same_seed_same_output_and_an_unrelated_view_is_unregistered(corner5):
    p = corner5
    a = get_method("opencv")(PoseProblem(p["images"][:3], p["K"][:3], seed=5))
    b = get_method("opencv")(PoseProblem(p["images"][:3], p["K"][:3], seed=5))
    assert torch.equal(a.R, b.R) and torch.equal(a.t, b.t)
    # a blank image shares no features with the others: it alone is unregistered
    images = torch.cat([p["images"][:2], torch.full((1, 3, 512, 512), 0.5)])
    out = get_method("opencv")(PoseProblem(images, p["K"][:3], seed=0))
    assert out.registered.tolist() == [True, True, False]


def test_independent_noise_images_register_nothing():
    g = torch.Generator().manual_seed(0)
    noise = torch.rand(3, 3, 128, 128, generator=g)
    K = torch.tensor([[100.0, 0, 64], [0, 100.0, 64], [0, 0, 1]])
    out = get_method("opencv")(PoseProblem(noise, K))
    assert not out.registered.any()
