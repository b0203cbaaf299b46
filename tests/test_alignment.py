import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from sparsepose_lite.alignment import apply_similarity, umeyama
from sparsepose_lite.rotations import axis_angle_to_matrix, is_rotation_matrix

from .geometry_strategies import axis_angles

f64 = torch.float64


@given(axis_angles(), st.floats(0.01, 100.0), st.integers(3, 20), st.integers(0, 10_000))
def test_recovers_a_known_similarity(aa, s, n, seed):
    g = torch.Generator().manual_seed(seed)
    src = torch.randn(n, 3, generator=g, dtype=f64)
    R = axis_angle_to_matrix(aa)
    t = torch.randn(3, generator=g, dtype=f64)
    dst = apply_similarity(torch.tensor(s, dtype=f64), R, t, src)
    s2, R2, t2 = umeyama(src, dst)
    assert abs(float(s2) - s) < 1e-7 * max(1.0, s)
    assert torch.allclose(R2, R, atol=1e-7)
    assert torch.allclose(apply_similarity(s2, R2, t2, src), dst, atol=1e-7 * max(1.0, s))


def test_reflection_is_not_returned():
    src = torch.randn(10, 3, dtype=f64)
    dst = src * torch.tensor([1.0, 1.0, -1.0], dtype=f64)  # a mirror image
    _, R, _ = umeyama(src, dst)
    assert bool(is_rotation_matrix(R, atol=1e-9))


def test_weights_ignore_outliers_and_batch():
    src = torch.randn(2, 8, 3, dtype=f64)
    dst = src * 2.0 + 1.0
    dst[:, -1] += 100.0  # outlier
    w = torch.ones(2, 8, dtype=torch.bool)
    w[:, -1] = False
    s, R, t = umeyama(src, dst, weights=w)
    assert (
        torch.allclose(s, torch.full((2,), 2.0, dtype=f64))
        and s.shape == (2,)
        and R.shape == (2, 3, 3)
    )


def test_degenerate_source_gives_best_constant():
    src = torch.zeros(4, 3, dtype=f64)
    dst = torch.randn(4, 3, dtype=f64)
    s, R, t = umeyama(src, dst)
    assert float(s) == 0.0 and torch.allclose(t, dst.mean(0))


def test_rigid_mode_and_errors():
    src = torch.randn(6, 3, dtype=f64)
    s, _, _ = umeyama(src, 3 * src, with_scale=False)
    assert float(s) == 1.0
    with pytest.raises(ValueError, match="different N"):
        umeyama(src, src[:5])
    with pytest.raises(ValueError, match="positive weight"):
        umeyama(src, src, weights=torch.zeros(6))
