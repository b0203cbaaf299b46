import math

import torch

from sparsepose_lite.model import SparsePose
from sparsepose_lite.model.confidence import (
    THRESHOLDS,
    ground_confidence,
    last_step_update,
    reference_agreement,
    reference_angle_confidence,
)
from sparsepose_lite.model.inference import predict_poses
from sparsepose_lite.model.synchronise import synchronise_rotations
from sparsepose_lite.rotations import axis_angle_to_matrix, random_rotations

from .conftest import tiny_config


def _canonical_measurements(B: int, C: int, seed: int = 0):
    """Random canonical rotations ``R (B, C, 3, 3)`` and their exact ``M[b, r, i] = R_i R_r^T``."""
    R = random_rotations(B * C, generator=torch.Generator().manual_seed(seed)).reshape(B, C, 3, 3)
    R = R @ R[:, :1].transpose(-1, -2)
    return R, R[:, None, :] @ R[:, :, None].transpose(-1, -2)


def test_reference_agreement_has_one_value_in_0_1_per_camera():
    R, M = _canonical_measurements(2, 5)
    mask = torch.tensor([[True] * 5, [True, True, True, False, False]])
    noisy = M @ random_rotations(50, generator=torch.Generator().manual_seed(1)).reshape(M.shape)
    conf = reference_agreement(noisy, R, mask)
    assert conf.shape == (2, 5) and bool(((conf >= 0) & (conf <= 1)).all())
    assert conf[1, 3:].tolist() == [0.0, 0.0]  # padded views
    exact = reference_agreement(M, R, mask)
    assert torch.allclose(exact[mask], torch.ones(8, dtype=exact.dtype))  # all passes agree


def test_a_camera_whose_passes_disagree_gets_a_lower_confidence():
    R, M = _canonical_measurements(1, 6, seed=2)
    M = M.clone()
    turn = axis_angle_to_matrix(torch.tensor([0.0, math.radians(70), 0.0]))
    for r in (0, 2, 4):  # half of the passes put camera 3 70 degrees away, each its own way
        M[0, r, 3] = M[0, r, 3] @ (turn if r % 4 else turn.T)
    mask = torch.ones(1, 6, dtype=torch.bool)
    conf = reference_agreement(M, synchronise_rotations(M, mask), mask)[0]
    others = torch.cat([conf[:3], conf[4:]])
    assert float(conf[3]) < float(others.min()) - 0.2
    assert float(conf[3]) < THRESHOLDS["sparsepose-sync"] < float(others.min())


def test_the_single_pass_and_ground_confidences_fall_with_the_evidence():
    angles = torch.tensor([0.0, 20.0, 60.0, 120.0])
    R = axis_angle_to_matrix(
        torch.stack([torch.zeros(4), torch.deg2rad(angles), torch.zeros(4)], 1)
    )
    conf = reference_angle_confidence(R)
    assert conf.shape == (4,) and conf[0] == 1.0 and conf[-1] == 0.0
    assert bool((conf[1:] < conf[:-1]).all())
    assert ground_confidence(torch.tensor([-0.5, 0.3, 1.2])).tolist() == [
        0.0,
        0.30000001192092896,
        1.0,
    ]
    steps = torch.stack([torch.eye(3).expand(4, 3, 3), R])
    assert torch.allclose(last_step_update(steps), angles, atol=1e-3)


def test_predict_poses_gives_one_confidence_per_image_each_way():
    torch.manual_seed(0)
    model = SparsePose(tiny_config(refine_steps=1)).eval()
    images, K = torch.rand(3, 3, 32, 32), torch.eye(3).expand(3, 3, 3) * 30
    K = K.clone()
    K[:, 2, 2] = 1.0
    for synchronise in (False, True):
        conf = predict_poses(model, images, K, synchronise=synchronise)["confidence"]
        assert conf.shape == (3,) and bool(((conf >= 0) & (conf <= 1)).all())
