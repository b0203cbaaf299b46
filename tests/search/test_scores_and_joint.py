"""Pairwise yaw scores (batched, against the one-pair NCC) and the joint inference."""

import math

import torch

from sparsepose_lite.search.joint import joint_yaw_bins, total_score
from sparsepose_lite.search.scores import circular_ncc, offset_grid, pairwise_yaw_scores


def test_circular_ncc_equals_a_direct_masked_ncc():
    g = torch.Generator().manual_seed(0)
    A, B = (
        torch.rand(6, 40, generator=g, dtype=torch.float64),
        torch.rand(6, 40, generator=g, dtype=torch.float64),
    )
    WA = (torch.rand(6, 40, generator=g) > 0.3).double()
    WB = (torch.rand(6, 40, generator=g) > 0.3).double()
    got = circular_ncc(A, WA, B, WB, min_overlap=5)
    for s in (0, 7, 33):
        a, wa = torch.roll(A, -s, 1), torch.roll(WA, -s, 1)
        w = (wa * WB).bool()
        x, y = a[w], B[w]
        x, y = x - x.mean(), y - y.mean()
        assert math.isclose(
            float(got[s]), float((x * y).sum() / (x.norm() * y.norm())), rel_tol=1e-9
        )


def test_batched_scores_equal_the_pairwise_loop_and_find_the_shift():
    g = torch.Generator().manual_seed(1)
    C, O, NR, NA = 4, 9, 8, 90
    base = torch.rand(NR, NA, generator=g, dtype=torch.float64)
    shifts = [0, 11, 40, 71]
    A = torch.stack([torch.roll(base, -s, 1) for s in shifts])  # view c sees base shifted by s_c
    WA = torch.ones_like(A)
    B = A[:, None].expand(C, O, NR, NA) + 0.3 * torch.rand(
        C, O, NR, NA, generator=g, dtype=torch.float64
    )
    B[:, 4] = A  # the exact centre is offset 4 of 9
    WB = torch.ones_like(B)
    scores, best = pairwise_yaw_scores((A, WA), (B, WB))
    for a in range(C):
        for b in range(C):
            if a == b:
                assert torch.all(scores[a, b] == -1)
                continue
            ref = torch.stack([circular_ncc(A[a], WA[a], B[b, o], WB[b, o]) for o in range(O)])
            assert torch.allclose(scores[a, b], ref.max(0).values, atol=1e-12)
            s = int(scores[a, b].argmax())
            assert s == (shifts[b] - shifts[a]) % NA and int(best[a, b, s]) == 4


def test_offset_grid_is_centred_and_spaced():
    offs = offset_grid(2, 0.05)
    assert offs.shape == (25, 2) and torch.allclose(
        offs.mean(0), torch.zeros(2, dtype=torch.float64)
    )
    assert math.isclose(float(offs[:, 0].max()), 0.1)


def test_joint_inference_beats_every_single_pair_on_noisy_scores():
    """Five views; every pair's score peaks at the truth plus a wrong peak of equal height for
    a third of the pairs: the joint optimum is the truth, which no single pair could say."""
    g = torch.Generator().manual_seed(3)
    NA, yaw = 72, torch.tensor([0, 9, 23, 40, 61])
    L = torch.full((5, 5, NA), -8.0)
    for a in range(5):
        for b in range(5):
            if a != b:
                L[a, b, (yaw[b] - yaw[a]) % NA] = 0.0
                if torch.rand(1, generator=g) < 0.33:
                    L[a, b, int(torch.randint(NA, (1,), generator=g))] = 0.0
    theta = joint_yaw_bins(L)
    assert theta.tolist() == yaw.tolist()
    assert total_score(L, theta) >= total_score(L, (yaw + 1) % NA)
