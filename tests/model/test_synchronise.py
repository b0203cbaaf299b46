import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sparsepose_lite.model import SparsePose
from sparsepose_lite.model.inference import predict_poses
from sparsepose_lite.model.synchronise import (
    all_reference_poses,
    project_to_rotation,
    synchronise_rotations,
    synchronised_poses,
)
from sparsepose_lite.rotations import axis_angle_to_matrix, geodesic_angle, random_rotations

from .conftest import tiny_config


def _rz(deg: float) -> torch.Tensor:
    return axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.radians(deg)]))


def _measurements(R: torch.Tensor) -> torch.Tensor:
    """Exact ``M[b, r, i] = R_i R_r^T`` of canonical rotations ``R (B, C, 3, 3)``."""
    return R[:, None, :] @ R[:, :, None].transpose(-1, -2)


def _canonical(R: torch.Tensor) -> torch.Tensor:
    return R @ R[:, :1].transpose(-1, -2)


def test_two_views_hand_worked():
    # pass 0 says R_1 = Rz(30); pass 1 says R_0 R_1^T = Rz(-50), i.e. R_1 = Rz(50). With equal
    # weights the chordal mean of two rotations about one axis is the rotation half way: Rz(40)
    M = torch.stack([torch.stack([torch.eye(3), _rz(30)]), torch.stack([_rz(-50), torch.eye(3)])])
    R = synchronise_rotations(M[None], torch.ones(1, 2, dtype=torch.bool), sigma_deg=0, prior_deg=0)
    assert torch.equal(R[0, 0], torch.eye(3))
    assert math.degrees(float(geodesic_angle(R[0, 1], _rz(40)))) < 1e-3


def test_project_to_rotation_is_the_identity_on_rotations_and_fixes_reflections():
    R = random_rotations(16, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(project_to_rotation(R), R, atol=1e-5, rtol=0)
    flipped = project_to_rotation(-R)  # det -1 in, a rotation out
    torch.testing.assert_close(torch.det(flipped), torch.ones(16), atol=1e-5, rtol=0)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    C=st.integers(2, 9),
    near=st.sampled_from([0.0, 1e-4, math.pi - 1e-4, None]),
)
def test_exact_measurements_are_a_fixed_point(seed, C, near):
    g = torch.Generator().manual_seed(seed)
    R = random_rotations(C, generator=g)
    if near is not None:  # view 1 within a hair of view 0, or almost opposite to it
        axis = torch.nn.functional.normalize(torch.randn(3, generator=g), dim=0)
        R[1] = axis_angle_to_matrix(axis * near) @ R[0]
    R = _canonical(R[None])
    out = synchronise_rotations(_measurements(R), torch.ones(1, C, dtype=torch.bool))
    assert float(geodesic_angle(out, R).max()) < 1e-3


def test_wrong_reference_pass_is_outvoted():
    g = torch.Generator().manual_seed(3)
    B, C = 4, 7
    R = _canonical(random_rotations(B * C, generator=g).reshape(B, C, 3, 3))
    M = _measurements(R)
    noise = axis_angle_to_matrix(0.02 * torch.randn(B, C, C, 3, generator=g))
    M = noise @ M  # every measurement about 1 degree off
    M[:, 0, 1:] = random_rotations(B * (C - 1), generator=g).reshape(B, C - 1, 3, 3)  # pass 0: junk
    out = synchronise_rotations(M, torch.ones(B, C, dtype=torch.bool))
    assert math.degrees(float(geodesic_angle(M[:, 0], R)[:, 1:].median())) > 30
    assert math.degrees(float(geodesic_angle(out, R).max())) < 5


def test_padded_views_are_ignored():
    g = torch.Generator().manual_seed(4)
    C = 5
    R = _canonical(random_rotations(C, generator=g)[None])
    M = _measurements(R)
    noise = axis_angle_to_matrix(0.05 * torch.randn(1, C, C, 3, generator=g))
    M = noise @ M
    mask = torch.tensor([[True, True, False, True, False]])
    junk = M.clone()
    junk[:, 2] = junk[:, :, 2] = junk[:, 4] = junk[:, :, 4] = _rz(123.0)  # to/from padded views
    out = synchronise_rotations(junk, mask)
    keep = [0, 1, 3]
    ref = synchronise_rotations(M[:, keep][:, :, keep], torch.ones(1, 3, dtype=torch.bool))
    torch.testing.assert_close(out[:, keep], ref, atol=1e-5, rtol=0)
    assert torch.equal(out[0, 2], torch.eye(3)) and torch.equal(out[0, 4], torch.eye(3))


def test_bad_shapes_are_named():
    with pytest.raises(
        ValueError, match=r"M: expected shape \(B, C, C, 3, 3\), got \(1, 3, 3, 3\)"
    ):
        synchronise_rotations(torch.eye(3).expand(1, 3, 3, 3), torch.ones(1, 3, dtype=torch.bool))
    with pytest.raises(ValueError, match="mask"):
        synchronise_rotations(
            torch.eye(3).expand(1, 3, 3, 3, 3), torch.ones(1, 2, dtype=torch.bool)
        )


class _Oracle(torch.nn.Module):
    """Reads each view's id from its pixels and returns the true canonical poses of that order."""

    def __init__(self, R_world: torch.Tensor) -> None:
        super().__init__()
        self.R_world = R_world  # (N, 3, 3) world-to-camera, one per view id

    def forward(self, images, K, mask, generator=None):
        ids = images[:, :, 0, 0, 0].round().long()  # (B, C)
        R = self.R_world[ids]
        R = R @ R[:, :1].transpose(-1, -2)
        t = torch.tensor([0.0, 0.0, 1.0]) - R[..., :, 2] + 0.01 * ids[..., None]
        t[:, 0] = 0.0
        return {"R": R, "t": t}


def test_each_reference_pass_is_undone_to_the_original_order():
    g = torch.Generator().manual_seed(5)
    B, C = 2, 4
    R_world = random_rotations(B * C, generator=g)
    ids = torch.arange(B * C).reshape(B, C)
    images = ids[:, :, None, None, None].float().expand(B, C, 3, 4, 4)
    mask = torch.ones(B, C, dtype=torch.bool)
    K = torch.eye(3).expand(B, C, 3, 3)
    R_all, _ = all_reference_poses(_Oracle(R_world), images, K, mask)
    Rw = R_world[ids]
    torch.testing.assert_close(R_all, _measurements(Rw), atol=1e-5, rtol=0)
    out = synchronised_poses(_Oracle(R_world), images, K, mask)
    torch.testing.assert_close(out["R"], _canonical(Rw), atol=1e-4, rtol=0)
    torch.testing.assert_close(out["t"], out["t_single"], atol=1e-4, rtol=0)  # exact R: same t
    assert torch.equal(out["t"][:, 0], torch.zeros(B, 3))


def test_predict_poses_with_synchronisation():
    torch.manual_seed(0)
    model = SparsePose(tiny_config(encoder_input="paired"))
    K = torch.tensor([[30.0, 0, 15.5], [0, 30.0, 15.5], [0, 0, 1]])
    images = torch.rand(4, 3, 32, 32)
    single = predict_poses(model, images, K)
    synced = predict_poses(model, images, K, synchronise=True)
    assert synced["R"].shape == (4, 3, 3) and synced["t"].shape == (4, 3)
    assert torch.equal(synced["R"][0], torch.eye(3))
    assert not torch.allclose(synced["R"], single["R"])  # four passes, not one
    again = predict_poses(model, images, K, synchronise=True)
    assert torch.equal(again["R"], synced["R"])  # same seed, same output


def test_padded_views_in_a_batch_change_nothing_for_the_real_ones():
    torch.manual_seed(0)
    model = SparsePose(tiny_config(encoder_input="paired")).eval()
    B, C = 2, 4
    images = torch.rand(B, C, 3, 32, 32)
    K = torch.tensor([[30.0, 0, 15.5], [0, 30.0, 15.5], [0, 0, 1]]).expand(B, C, 3, 3)
    mask = torch.tensor([[True] * 4, [True, True, True, False]])
    with torch.no_grad():
        both = synchronised_poses(model, images, K, mask)
        alone = synchronised_poses(model, images[1:, :3], K[1:, :3], mask[1:, :3])
    torch.testing.assert_close(both["R"][1, :3], alone["R"][0], atol=1e-4, rtol=0)
    torch.testing.assert_close(both["t"][1, :3], alone["t"][0], atol=1e-4, rtol=0)
    assert torch.equal(both["R"][1, 3], torch.eye(3))
    assert torch.equal(both["t"][1, 3], torch.zeros(3))


def test_reference_gather_by_hand():
    from sparsepose_lite.model.synchronise import reference_gather

    mask = torch.tensor([[True, True, False]])
    b_index, gather = reference_gather(mask)
    assert b_index.flatten().tolist() == [0, 0, 0]
    # pass 1 swaps views 0 and 1; a padded view 2 is never a reference (pass 0 again)
    assert gather.tolist() == [[0, 1, 2], [1, 0, 2], [0, 1, 2]]
