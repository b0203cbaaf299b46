"""The yaw head (``yaw_bins``): signed angles, soft labels, decoding, and its use in the model."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sparsepose_lite.model import SparsePose, get_preset
from sparsepose_lite.model.yaw_head import (
    AXIS_MIN_DEG,
    apply_yaw,
    bin_centres,
    signed_yaw,
    up_axes,
    yaw_from_logits,
    yaw_soft_labels,
)
from sparsepose_lite.rotations import axis_angle_to_matrix, geodesic_angle


def turn_about_up(theta: float) -> torch.Tensor:
    """By hand: a turn by theta about the camera's up direction -y (OpenCV, y down)."""
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]], dtype=torch.float64)


def test_signed_yaw_hand_worked():
    R = turn_about_up(math.radians(70))
    assert math.degrees(float(signed_yaw(R))) == pytest.approx(70.0)
    assert math.degrees(float(signed_yaw(R.T))) == pytest.approx(-70.0)
    assert abs(float(signed_yaw(torch.eye(3)))) < 1e-9
    # the same matrix through the package's axis-angle map
    aa = torch.tensor([0.0, -1.0, 0.0], dtype=torch.float64) * math.radians(70)
    assert torch.allclose(axis_angle_to_matrix(aa), R, atol=1e-12)


# axes in the "up" half (y <= -0.2: orbit axes are within ~45 deg of the camera's -y)
up_vectors = (
    st.tuples(st.floats(-1, 1), st.floats(-1, -0.2), st.floats(-1, 1))
    .map(torch.tensor)
    .map(lambda v: v.double() / v.double().norm())
)
angles = st.one_of(
    st.floats(math.radians(AXIS_MIN_DEG) + 1e-3, math.pi - 1e-3),
    st.floats(math.pi - 1e-6, math.pi - 1e-9),  # near 180 deg
)


@settings(max_examples=200, deadline=None)
@given(up_vectors, angles, st.booleans())
def test_round_trip_signed_yaw_and_apply(u, theta, negative):
    """R -> (its own up axis, signed yaw) -> R, for turns either way, up to near 180 deg."""
    theta = -theta if negative else theta
    R = axis_angle_to_matrix(u * theta)[None, None]  # (1, 1, 3, 3)
    yaw = signed_yaw(R)
    free = torch.ones(1, 1, dtype=torch.bool)
    back = apply_yaw(R, yaw, free)
    assert float(geodesic_angle(back, R)) < 1e-5
    if abs(theta) < math.pi - 1e-3:  # away from 180 deg the sign is the turn's own
        assert float(yaw) == pytest.approx(theta, abs=1e-7)


def test_soft_labels_are_a_distribution_peaked_at_the_angle_and_circular():
    y = torch.tensor([math.radians(37.0), math.radians(179.0), math.radians(-179.0)])
    p = yaw_soft_labels(y, 72, 7.5)
    assert p.shape == (3, 72)
    assert torch.allclose(p.sum(-1), torch.ones(3))
    centres = torch.rad2deg(bin_centres(72))
    assert float(centres[p[0].argmax()]) == pytest.approx(37.5)  # bins of 5 deg: centre 37.5
    # 179 and -179 deg are 2 deg apart across the seam: nearly the same labels
    assert float((p[1] - p[2]).abs().sum()) < 0.5
    for k in (1, 2):
        assert abs(float(centres[p[k].argmax()])) == pytest.approx(177.5, abs=1e-3)


@pytest.mark.parametrize("deg", [-180.0, -100.0, -3.0, 0.0, 42.0, 178.0])
def test_decoding_the_labels_gives_the_angle_back(deg):
    logits = torch.log(yaw_soft_labels(torch.tensor(math.radians(deg)), 72, 7.5) + 1e-12)
    got = math.degrees(float(yaw_from_logits(logits)))
    assert abs((got - deg + 180) % 360 - 180) < 0.1  # sub-bin precision, across the seam


def test_up_axes_falls_back_to_the_sequence_mean_then_to_minus_y():
    u = torch.tensor([0.3, -0.9, 0.2], dtype=torch.float64)
    u = u / u.norm()
    R = torch.stack(
        [
            torch.eye(3, dtype=torch.float64),  # camera 0
            axis_angle_to_matrix(u * 1.0),  # a clear turn about u
            axis_angle_to_matrix(-u * 0.8),  # about -u: pointed back up
            axis_angle_to_matrix(torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64) * 0.01),
        ]
    )[None]
    free = torch.tensor([[False, True, True, True]])
    axes = up_axes(R, free)
    assert torch.allclose(axes[0, 1], u, atol=1e-9)
    assert torch.allclose(axes[0, 2], u, atol=1e-9)
    assert torch.allclose(axes[0, 3], u, atol=1e-9)  # too small to trust: the mean of 1 and 2
    small = axis_angle_to_matrix(torch.tensor([[[0.0, 0.0, 0.05]]], dtype=torch.float64))
    assert torch.allclose(
        up_axes(small, torch.ones(1, 1, dtype=torch.bool))[0, 0],
        torch.tensor([0.0, -1.0, 0.0], dtype=torch.float64),
    )


def test_apply_yaw_leaves_the_reference_and_padding_alone():
    R = axis_angle_to_matrix(torch.tensor([[[0.0, -0.5, 0.0]] * 3]))
    R[:, 0] = torch.eye(3)
    free = torch.tensor([[False, True, False]])
    out = apply_yaw(R, torch.full((1, 3), 1.0), free)
    assert torch.equal(out[:, 0], R[:, 0]) and torch.equal(out[:, 2], R[:, 2])
    assert float(signed_yaw(out[0, 1])) == pytest.approx(1.0, abs=1e-5)


def _model_and_batch(bins=72, C=4):
    torch.manual_seed(0)
    cfg = get_preset("quick").replace(
        encoder_input="paired", robust_loss=False, yaw_bins=bins, refine_steps=1, n_points=8
    )
    model = SparsePose(cfg)
    B = 2
    K = torch.tensor([[60.0, 0, 31.5], [0, 60.0, 31.5], [0, 0, 1]]).expand(B, C, 3, 3)
    yaw_gt = torch.tensor([[0.0, 0.4, -1.2, 2.5], [0.0, -0.3, 1.0, 3.0]])[:, :C]
    R = axis_angle_to_matrix(torch.tensor([0.0, -1.0, 0.0]) * yaw_gt[..., None])
    batch = {
        "images": torch.rand(B, C, 3, 64, 64),
        "K": K,
        "mask": torch.ones(B, C, dtype=torch.bool),
        "R": R,
        "t": torch.zeros(B, C, 3),
    }
    return model, batch


def test_model_in_eval_takes_the_heads_angle_about_the_regressed_axis():
    model, batch = _model_and_batch()
    last = model.yaw_head.mlp.last
    with torch.no_grad():  # a head that always says bin 60 (centre 122.5 deg)
        last.weight.zero_()
        last.bias.fill_(-20.0)
        last.bias[60] = 20.0
    model.eval()
    with torch.no_grad():
        out = model(batch)
    raw, R0 = out["R_init_raw"], out["R_init"]
    assert torch.equal(R0[:, 0], torch.eye(3).expand(2, 3, 3))  # camera 0 stays the identity
    yaw = torch.rad2deg(signed_yaw(R0[:, 1:]))
    assert torch.allclose(yaw, torch.full_like(yaw, 122.5), atol=0.05)
    free = torch.ones(2, 4, dtype=torch.bool)
    free[:, 0] = False
    assert torch.allclose(up_axes(R0, free), up_axes(raw, free), atol=1e-4)
    model.train()  # in training the refiner starts from the regression itself
    out = model(batch)
    assert torch.equal(out["R_init"], out["R_init_raw"])


def test_loss_trains_the_head_and_rewards_the_right_angle():
    model, batch = _model_and_batch()
    out = model(batch)
    loss, logs = model.loss_fn(out, batch)
    loss.backward()
    assert model.yaw_head.mlp.last.weight.grad.abs().sum() > 0
    assert logs["yaw_ce"] == pytest.approx(math.log(72), rel=0.1)  # a fresh head: near uniform
    # the CE term alone, on labels from the truth vs from a wrong angle
    right = torch.log(yaw_soft_labels(signed_yaw(batch["R"]), 72, 7.5) + 1e-12)
    wrong = torch.log(yaw_soft_labels(signed_yaw(batch["R"]) + 1.0, 72, 7.5) + 1e-12)
    ce = {}
    for name, logits in (("right", right), ("wrong", wrong)):
        _, logs = model.loss_fn({**out, "yaw_logits": logits}, batch)
        ce[name] = logs["yaw_ce"]
    assert ce["right"] < ce["wrong"] - 1.0


def test_config_rejects_too_few_bins():
    with pytest.raises(ValueError, match="yaw_bins"):
        get_preset("quick").replace(yaw_bins=4)
    with pytest.raises(ValueError, match="yaw_weight"):
        get_preset("quick").replace(yaw_bins=72, yaw_weight=-1.0)


def test_a_model_with_the_head_round_trips_through_a_checkpoint(tmp_path):
    from sparsepose_lite.model import load_model, save_model

    model, batch = _model_and_batch()
    model.eval()
    save_model(model, tmp_path / "m.pt")
    back = load_model(tmp_path / "m.pt")
    assert back.cfg.yaw_bins == 72 and back.yaw_head is not None
    with torch.no_grad():
        a, b = model(batch), back(batch)
    assert torch.allclose(a["yaw_logits"], b["yaw_logits"]) and torch.allclose(
        a["R_init"], b["R_init"]
    )
