import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from sparsepose_lite.rotations import (
    axis_angle_to_matrix,
    geodesic_angle,
    is_rotation_matrix,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rotation_6d,
    quaternion_to_matrix,
    random_rotations,
    rotation_6d_to_matrix,
    rotation_axes,
    signed_yaw,
    standardize_quaternion,
)

from .geometry_strategies import axis_angles, rodrigues

S = math.sqrt(0.5)


def test_hand_worked_quaternion_90_deg_about_z():
    q = torch.tensor([S, 0.0, 0.0, S], dtype=torch.float64)  # (w, x, y, z)
    R = quaternion_to_matrix(q)
    expected = torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=torch.float64)
    assert torch.allclose(R, expected, atol=1e-12)
    # x axis goes to y axis
    assert torch.allclose(
        R @ torch.tensor([1.0, 0, 0], dtype=torch.float64),
        torch.tensor([0.0, 1, 0], dtype=torch.float64),
        atol=1e-12,
    )
    assert torch.allclose(matrix_to_quaternion(expected), q, atol=1e-12)


def test_hand_worked_180_deg_about_x():
    R = torch.diag(torch.tensor([1.0, -1.0, -1.0], dtype=torch.float64))
    q = matrix_to_quaternion(R)
    assert torch.allclose(q, torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=torch.float64), atol=1e-12)
    aa = matrix_to_axis_angle(R)
    assert torch.allclose(aa, torch.tensor([math.pi, 0.0, 0.0], dtype=torch.float64), atol=1e-9)


def test_quaternion_input_is_normalized_and_sign_canonical():
    q = torch.tensor([-2.0, 0.0, 0.0, -2.0])  # = -2 * (cos 45, 0, 0, sin 45)
    assert torch.allclose(quaternion_to_matrix(q), quaternion_to_matrix(-q / 2), atol=1e-6)
    assert matrix_to_quaternion(quaternion_to_matrix(q))[0] > 0
    # w == 0: first non-zero component made positive
    assert torch.equal(
        standardize_quaternion(torch.tensor([0.0, 0.0, -1.0, 0.0])),
        torch.tensor([0.0, 0.0, 1.0, 0.0]),
    )


@given(axis_angles())
def test_axis_angle_matches_independent_rodrigues(v):
    R = axis_angle_to_matrix(v)
    assert np.allclose(R.numpy(), rodrigues(v.numpy()), atol=1e-9)
    assert bool(is_rotation_matrix(R, atol=1e-9))


@given(axis_angles())
def test_quaternion_round_trip_near_0_and_180(v):
    R = axis_angle_to_matrix(v)
    q = matrix_to_quaternion(R)
    assert q[0] >= 0
    assert abs(float(q.norm()) - 1) < 1e-12
    assert torch.allclose(quaternion_to_matrix(q), R, atol=1e-9)
    # the quaternion of the axis-angle vector, computed by hand, up to sign
    theta = float(v.norm())
    q_ref = (
        torch.cat(
            [
                torch.tensor([math.cos(theta / 2)], dtype=torch.float64),
                (v / max(theta, 1e-300)) * math.sin(theta / 2),
            ]
        )
        if theta > 0
        else torch.tensor([1.0, 0, 0, 0], dtype=torch.float64)
    )
    assert min(float((q - q_ref).abs().max()), float((q + q_ref).abs().max())) < 1e-7


@given(axis_angles())
def test_axis_angle_round_trip(v):
    R = axis_angle_to_matrix(v)
    v2 = matrix_to_axis_angle(R)
    assert torch.allclose(axis_angle_to_matrix(v2), R, atol=1e-9)
    assert abs(float(v2.norm()) - float(v.norm())) < 1e-7


@given(axis_angles())
def test_6d_round_trip(v):
    R = axis_angle_to_matrix(v)
    assert torch.allclose(rotation_6d_to_matrix(matrix_to_rotation_6d(R)), R, atol=1e-12)


@given(axis_angles(), axis_angles())
def test_geodesic_angle_equals_angle_of_relative_rotation(v, w):
    R1, R2 = axis_angle_to_matrix(v), axis_angle_to_matrix(w)
    R_rel = R1 @ R2.T
    ang = float(geodesic_angle(R1, R2))
    assert 0.0 <= ang <= math.pi + 1e-12
    # independent: the angle of a rotation from its axis-angle vector
    assert abs(ang - float(matrix_to_axis_angle(R_rel).norm())) < 1e-6
    assert abs(ang - float(geodesic_angle(R2, R1))) < 1e-9  # symmetric


@given(axis_angles())
def test_geodesic_angle_of_axis_angle_is_its_norm(v):
    assert (
        abs(
            float(geodesic_angle(axis_angle_to_matrix(v), torch.eye(3, dtype=torch.float64)))
            - float(v.norm())
        )
        < 1e-9
    )


def test_geodesic_angle_precise_near_zero_where_acos_fails():
    v = torch.tensor([1e-7, 0, 0], dtype=torch.float64)
    assert (
        abs(
            float(geodesic_angle(axis_angle_to_matrix(v), torch.eye(3, dtype=torch.float64))) - 1e-7
        )
        < 1e-15
    )


def test_random_rotations_are_uniform_and_seeded():
    g = torch.Generator().manual_seed(0)
    R = random_rotations(20000, g, dtype=torch.float64)
    assert bool(is_rotation_matrix(R, atol=1e-9).all())
    # Haar measure: E[R] = 0; angle density (1 - cos a) / pi has mean pi/2 + 2/pi
    assert float(R.mean(0).abs().max()) < 0.02
    mean_angle = float(geodesic_angle(R, torch.eye(3, dtype=torch.float64)).mean())
    assert abs(mean_angle - (math.pi / 2 + 2 / math.pi)) < 0.02
    assert torch.equal(
        random_rotations(3, torch.Generator().manual_seed(1)),
        random_rotations(3, torch.Generator().manual_seed(1)),
    )


def test_gradcheck_float64():
    q = torch.tensor(
        [[0.9, 0.1, -0.3, 0.2], [0.2, 0.7, 0.1, -0.5]], dtype=torch.float64, requires_grad=True
    )
    assert torch.autograd.gradcheck(quaternion_to_matrix, (q,))
    v = torch.tensor([[0.3, -0.2, 1.1], [2.0, 0.5, -0.4]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(axis_angle_to_matrix, (v,))
    x = torch.randn(2, 6, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(rotation_6d_to_matrix, (x,))
    R2 = axis_angle_to_matrix(torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64))
    assert torch.autograd.gradcheck(lambda a: geodesic_angle(axis_angle_to_matrix(a), R2), (v,))


def test_geodesic_gradient_finite_at_zero():
    v = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    geodesic_angle(axis_angle_to_matrix(v), torch.eye(3, dtype=torch.float64)).backward()
    assert torch.isfinite(v.grad).all()


def test_batched_leading_dims():
    q = torch.randn(2, 5, 4)
    R = quaternion_to_matrix(q)
    assert R.shape == (2, 5, 3, 3)
    assert matrix_to_quaternion(R).shape == (2, 5, 4)
    assert geodesic_angle(R, torch.eye(3)).shape == (2, 5)


@pytest.mark.parametrize(
    "fn, bad",
    [
        (quaternion_to_matrix, torch.zeros(5, 3)),
        (matrix_to_quaternion, torch.zeros(5, 3, 4)),
        (axis_angle_to_matrix, torch.zeros(4)),
        (rotation_6d_to_matrix, torch.zeros(2, 5)),
    ],
)
def test_wrong_shape_names_expected_and_received(fn, bad):
    with pytest.raises(
        ValueError, match=r"expected shape .*got \(" + ", ".join(map(str, bad.shape))
    ):
        fn(bad)


def test_non_finite_and_zero_quaternion_raise():
    with pytest.raises(ValueError, match="non-finite"):
        quaternion_to_matrix(torch.tensor([float("nan"), 0, 0, 1.0]))
    with pytest.raises(ValueError, match="zero norm"):
        quaternion_to_matrix(torch.zeros(4))


@given(st.integers(0, 3))
def test_numpy_input_accepted(k):
    R = quaternion_to_matrix(np.eye(4)[k])
    assert isinstance(R, torch.Tensor) and bool(is_rotation_matrix(R))


def turn_about_up(theta: float) -> torch.Tensor:
    """By hand: a turn by theta about the camera's up direction -y (OpenCV, y down)."""
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]], dtype=torch.float64)


def test_signed_yaw_hand_worked():
    R = turn_about_up(math.radians(70))
    assert math.degrees(float(signed_yaw(R))) == pytest.approx(70.0)
    assert math.degrees(float(signed_yaw(R.T))) == pytest.approx(-70.0)
    assert abs(float(signed_yaw(torch.eye(3)))) < 1e-9
    assert torch.allclose(rotation_axes(R), torch.tensor([0.0, -1.0, 0.0], dtype=torch.float64))
    assert torch.allclose(rotation_axes(R.T), rotation_axes(R))  # the other way: same axis
    # the same matrix through the package's axis-angle map
    aa = torch.tensor([0.0, -1.0, 0.0], dtype=torch.float64) * math.radians(70)
    assert torch.allclose(axis_angle_to_matrix(aa), R, atol=1e-12)


@given(axis_angles())
def test_up_axis_and_signed_yaw_round_trip(v):
    """R -> (its up-pointing axis, signed angle) -> R, for any axis, near 0 and 180 deg too."""
    R = axis_angle_to_matrix(v)
    u, yaw = rotation_axes(R), signed_yaw(R)
    assert float(u[1]) <= 0.0
    assert abs(float(yaw)) == pytest.approx(float(v.norm()), abs=1e-6)
    if float(v.norm()) > 1e-6:  # the axis is undefined at 0 deg
        assert float(u.norm()) == pytest.approx(1.0, abs=1e-9)
    back = axis_angle_to_matrix(u * yaw)
    assert float(geodesic_angle(back, R)) < 1e-6


# axes in the "up" half (y <= -0.2: orbit axes are within ~45 deg of the camera's -y)
up_vectors = (
    st.tuples(st.floats(-1, 1), st.floats(-1, -0.2), st.floats(-1, 1))
    .map(torch.tensor)
    .map(lambda v: v.double() / v.double().norm())
)


@given(up_vectors, st.floats(1e-3, math.pi - 1e-3), st.booleans())
def test_signed_yaw_is_the_turns_own_sign_about_an_up_axis(u, theta, negative):
    theta = -theta if negative else theta
    R = axis_angle_to_matrix(u * theta)
    assert float(signed_yaw(R)) == pytest.approx(theta, abs=1e-7)
    assert torch.allclose(rotation_axes(R), u, atol=1e-6)
