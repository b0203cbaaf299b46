import math

import pytest
import torch

from sparsepose_lite.model.losses import (
    AdaptiveRobustLoss,
    SparsePoseLoss,
    general_robust_loss,
    log_partition,
    rotation_residual,
    translation_residual,
)
from sparsepose_lite.rotations import axis_angle_to_matrix, matrix_to_quaternion, random_rotations

from .conftest import tiny_config

X = torch.linspace(-6, 6, 101, dtype=torch.float64)


@pytest.mark.parametrize("c", [1.0, 0.5, 3.0])
def test_special_cases(c):
    z2 = (X / c) ** 2
    cases = {
        2.0: 0.5 * z2,  # L2
        1.0: torch.sqrt(z2 + 1) - 1,  # pseudo-Huber / Charbonnier
        0.0: torch.log(0.5 * z2 + 1),  # Cauchy / Lorentzian
        -2.0: 2 * z2 / (z2 + 4),  # Geman-McClure
        -math.inf: 1 - torch.exp(-0.5 * z2),  # Welsch / Leclerc
    }
    for alpha, expected in cases.items():
        torch.testing.assert_close(
            general_robust_loss(X, alpha, c), expected, rtol=1e-10, atol=1e-12
        )


def test_limits_are_continuous():
    for alpha, near in ((2.0, [2 - 1e-5, 2 + 1e-5]), (0.0, [1e-5, -1e-5]), (-math.inf, [-1e6])):
        exact = general_robust_loss(X, alpha, 1.0)
        for a in near:
            torch.testing.assert_close(general_robust_loss(X, a, 1.0), exact, atol=1e-4, rtol=1e-4)


def test_gradcheck_float64():
    x = torch.linspace(-3, 3, 7, dtype=torch.float64, requires_grad=True)
    for a in (-3.3, -0.7, 0.4, 1.3, 2.9):
        alpha = torch.tensor(a, dtype=torch.float64, requires_grad=True)
        scale = torch.tensor(0.8, dtype=torch.float64, requires_grad=True)
        assert torch.autograd.gradcheck(general_robust_loss, (x, alpha, scale))
    # the adaptive NLL, through the interpolated log Z (alpha away from the grid nodes)
    loss = AdaptiveRobustLoss().double()
    with torch.no_grad():
        loss.alpha_latent.fill_(0.3137)
        loss.scale_latent.fill_(-0.2)

    def nll(x, a_lat, s_lat):
        loss.alpha_latent.data, loss.scale_latent.data = a_lat.data, s_lat.data
        alpha = loss.lo + (loss.hi - loss.lo) * torch.sigmoid(a_lat)
        scale = loss.scale_min + torch.nn.functional.softplus(s_lat)
        return general_robust_loss(x, alpha, scale) + torch.log(scale) + log_partition(alpha)

    a_lat = torch.tensor(0.3137, dtype=torch.float64, requires_grad=True)
    s_lat = torch.tensor(-0.2, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(nll, (x, a_lat, s_lat), atol=1e-5)
    torch.testing.assert_close(nll(x, a_lat, s_lat), loss(x))


def test_partition_function_known_values():
    lz = lambda a: float(log_partition(torch.tensor(a, dtype=torch.float64)))
    assert math.exp(lz(2.0)) == pytest.approx(math.sqrt(2 * math.pi), rel=1e-7)  # Gaussian
    assert math.exp(lz(0.0)) == pytest.approx(math.pi * math.sqrt(2), rel=1e-6)  # Cauchy
    k1 = 0.6019072301972346  # modified Bessel K_1(1)
    assert math.exp(lz(1.0)) == pytest.approx(2 * math.e * k1, rel=1e-7)


@pytest.mark.parametrize("alpha,c", [(0.37, 0.7), (1.5, 2.0), (3.21, 0.3)])
def test_adaptive_density_integrates_to_one(alpha, c):
    x = torch.linspace(-4000, 4000, 2_000_001, dtype=torch.float64) * c
    rho = general_robust_loss(x, alpha, c)
    logz = log_partition(torch.tensor(alpha, dtype=torch.float64))
    density = torch.exp(-rho - math.log(c) - logz)
    assert float(torch.trapezoid(density, x)) == pytest.approx(1.0, abs=2e-3)


def test_adaptive_loss_learns_the_scale_of_its_residuals():
    torch.manual_seed(0)
    loss = AdaptiveRobustLoss()
    opt = torch.optim.Adam(loss.parameters(), lr=0.05)
    x = 0.1 * torch.randn(4000)  # Gaussian residuals, sigma = 0.1
    for _ in range(300):
        opt.zero_grad()
        loss(x).mean().backward()
        opt.step()
    # the Gaussian is alpha = 2, c = sigma: the fit moves to the top of the range and c -> 0.1
    assert float(loss.alpha.detach()) > 1.8
    assert float(loss.scale.detach()) == pytest.approx(0.1, rel=0.15)


def test_rotation_residuals():
    angles = torch.tensor([0.0, 0.3, 1.0, 2.0, 3.1], dtype=torch.float64)
    axis = torch.nn.functional.normalize(torch.tensor([0.3, -1.0, 0.5], dtype=torch.float64), dim=0)
    R_gt = random_rotations(5, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    R = axis_angle_to_matrix(angles[:, None] * axis) @ R_gt
    fro = rotation_residual(R, R_gt, "frobenius")
    torch.testing.assert_close(fro, 2 * math.sqrt(2) * torch.sin(angles / 2), atol=1e-5, rtol=0)
    q, q_gt = matrix_to_quaternion(R), matrix_to_quaternion(R_gt)
    expected = torch.minimum((q - q_gt).norm(dim=-1), (q + q_gt).norm(dim=-1))
    torch.testing.assert_close(
        rotation_residual(R, R_gt, "quaternion"), expected, atol=1e-5, rtol=0
    )
    t = torch.tensor([[1.0, 2.0, 2.0]])
    assert float(translation_residual(t, torch.zeros(1, 3), "squared")) == pytest.approx(9.0)
    assert float(translation_residual(t, torch.zeros(1, 3), "l2")) == pytest.approx(3.0)


def _out_from(R, t, R0=None, t0=None):
    R0 = R if R0 is None else R0
    t0 = t if t0 is None else t0
    return {"R_steps": torch.stack([R0, R]), "t_steps": torch.stack([t0, t])}


def test_pose_loss_masks_reference_and_padded_cameras(batch):
    B, C = batch["mask"].shape
    for robust in (True, False):
        loss_fn = SparsePoseLoss(tiny_config(robust_loss=robust))
        exact, logs = loss_fn(_out_from(batch["R"], batch["t"]), batch)
        assert logs["rot_deg_final"] < 0.1 and logs["t_err_final"] < 1e-6
        # wrong poses at camera 0 and at padded cameras change nothing
        R_bad, t_bad = batch["R"].clone(), batch["t"].clone()
        R_bad[:, 0] = random_rotations(B)
        t_bad[:, 0] = 5.0
        masked = dict(batch, mask=batch["mask"].clone())
        masked["mask"][0, -1] = False
        R_bad[0, -1], t_bad[0, -1] = random_rotations(1)[0], -7.0
        loss_a, _ = loss_fn(_out_from(R_bad, t_bad), masked)
        loss_b, _ = loss_fn(_out_from(batch["R"], batch["t"]), masked)
        torch.testing.assert_close(loss_a, loss_b)
        # a wrong real camera does change it, at the initial and at the last step
        R_w = batch["R"].clone()
        R_w[1, 1] = random_rotations(1)[0]
        assert (
            loss_fn(_out_from(R_w, batch["t"], batch["R"]), batch)[0].item() > exact.item() + 1e-3
        )
        assert (
            loss_fn(_out_from(batch["R"], batch["t"], R_w), batch)[0].item() > exact.item() + 1e-3
        )


def test_no_robust_kernel_is_the_plain_mean(batch):
    loss_fn = SparsePoseLoss(
        tiny_config(robust_loss=False, rotation_loss="frobenius", translation_residual="l2")
    )
    t_pred = batch["t"] + torch.tensor([0.0, 0.3, 0.4])
    loss, logs = loss_fn(_out_from(batch["R"], t_pred), batch)
    # each real camera i >= 1 is off by 0.5; rotation residual sqrt(eps); two stages
    assert float(loss) == pytest.approx(2 * 0.5, abs=1e-3)
    assert logs["trans_init"] == pytest.approx(0.5, abs=1e-5)


def test_gradient_finite_for_large_residuals_at_every_alpha():
    # regression: the alpha = +inf branch overflowed and leaked NaN into every alpha's gradient
    from sparsepose_lite.model.losses import general_robust_loss

    for dtype in (torch.float32, torch.float64):
        for alpha in (0.0, 0.5, 1.0, 2.0, -2.0, float("-inf")):
            x = torch.tensor([1.0, 10.0, 14.0, 100.0, 1e4], dtype=dtype, requires_grad=True)
            general_robust_loss(x, alpha, 1.0).sum().backward()
            assert torch.isfinite(x.grad).all(), (dtype, alpha, x.grad)


def test_auto_scale_starts_at_the_median_residual_once():
    loss = AdaptiveRobustLoss(scale_init="auto")
    assert bool(loss.scale_pending) and float(loss.scale) == pytest.approx(1.0)
    loss.eval()
    loss.init_scale_from(torch.tensor([0.1, 0.2, 0.3]))  # not in eval mode
    assert float(loss.scale) == pytest.approx(1.0)
    loss.train()
    loss.init_scale_from(torch.tensor([0.1, -0.2, 0.3]))  # median of |x|
    assert float(loss.scale) == pytest.approx(0.2, rel=1e-5) and not bool(loss.scale_pending)
    loss.init_scale_from(torch.tensor([5.0, 5.0]))  # only the first call counts
    assert float(loss.scale) == pytest.approx(0.2, rel=1e-5)
    # the flag travels with the state: a loaded model keeps its c
    fresh = AdaptiveRobustLoss(scale_init="auto")
    fresh.load_state_dict(loss.state_dict())
    fresh.train()
    fresh.init_scale_from(torch.tensor([3.0]))
    assert float(fresh.scale) == pytest.approx(0.2, rel=1e-5)
    # a state dict from before the flag existed loads as already initialised
    old = {k: v for k, v in loss.state_dict().items() if k != "scale_pending"}
    fresh = AdaptiveRobustLoss(scale_init="auto")
    fresh.load_state_dict(old)
    assert not bool(fresh.scale_pending)


def test_pose_loss_auto_scale_is_the_median_first_residual(batch):
    loss_fn = SparsePoseLoss(tiny_config(robust_scale_init="auto"))
    loss_fn.train()
    t_pred = batch["t"] + torch.tensor([0.0, 0.3, 0.4])  # every real camera off by 0.5
    loss_fn(_out_from(batch["R"], t_pred), batch)
    # c of the translation kernel: the squared residual, 0.25
    assert float(loss_fn.trans_kernel.scale) == pytest.approx(0.25, rel=1e-4)
    with pytest.raises(ValueError, match="robust_scale_init must be 'auto' or a number"):
        tiny_config(robust_scale_init="median")
