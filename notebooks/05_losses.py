# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 05 · Losses
#
# SparsePose trains both stages with one loss (paper, Sec. 3.2): for every camera, a
# *rotation residual* and a *translation residual*, each passed through Barron's adaptive
# robust loss, on the initial estimate and on the last refinement step. This notebook takes
# that loss apart.
#
# **What you will learn**
#
# 1. Three ways to measure a rotation error (Frobenius, geodesic, quaternion) and how each
#    behaves, and pulls, as the error grows to 180°.
# 2. Barron's general robust loss `ρ(x, α, c)`: one formula that contains L2, Charbonnier,
#    Cauchy, Geman-McClure and Welsch.
# 3. The *adaptive* version, which learns `α` and `c`, and why it needs the partition function.
# 4. What a robust kernel does to a batch with outliers (a small rotation-averaging problem).
# 5. How the package's `SparsePoseLoss` puts it together (camera 0 and padding excluded).
# 6. Why the adaptive kernel's *starting* scale decides whether training learns at all.
#
# Everything comes from the installed package; the notebook runs in well under a minute on a CPU.

# %%
import math

import matplotlib.pyplot as plt
import torch

from sparsepose_lite.cameras import canonicalize, look_at
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.model import SparsePoseConfig
from sparsepose_lite.model.losses import (
    AdaptiveRobustLoss,
    SparsePoseLoss,
    general_robust_loss,
    log_partition,
    rotation_residual,
    translation_residual,
)
from sparsepose_lite.rotations import (
    axis_angle_to_matrix,
    geodesic_angle,
    matrix_to_quaternion,
    quaternion_to_matrix,
    random_rotations,
)

torch.set_num_threads(2)
torch.set_default_dtype(torch.float64)
plt.rcParams["figure.dpi"] = 80
gen = torch.Generator().manual_seed(0)

# %% [markdown]
# ## 1. Rotation residuals against the angle
#
# Let `θ` be the geodesic angle between a predicted rotation `R` and the truth `R_gt`
# (notebook 01). The package offers two residuals (`rotation_residual`), both functions of
# `θ` alone:
#
# * **Frobenius** `||R R_gt^T - I||_F = 2√2 sin(θ/2)`, the paper's formula;
# * **quaternion** `min(||q - q_gt||, ||q + q_gt||) = 2 sin(θ/4)`, the distance between unit
#   quaternions, made sign-invariant (`q` and `-q` are the same rotation). This is the default.
#
# The geodesic angle itself is a third choice. We compute all three along rotations of
# growing angle about a random axis, and their derivatives with autograd.

# %%
theta = torch.linspace(1e-3, math.pi - 1e-3, 300, requires_grad=True)
axis = torch.nn.functional.normalize(torch.randn(3, generator=gen), dim=0)
R_gt = random_rotations(1, generator=gen, dtype=torch.float64)[0]
R = axis_angle_to_matrix(theta[:, None] * axis) @ R_gt  # an error of exactly theta

residuals = {
    "geodesic θ": geodesic_angle(R, R_gt),
    "Frobenius": rotation_residual(R, R_gt, "frobenius"),
    "quaternion": rotation_residual(R, R_gt, "quaternion"),
}
slopes = {
    k: torch.autograd.grad(v.sum(), theta, retain_graph=True)[0] for k, v in residuals.items()
}

th = theta.detach()
assert torch.allclose(residuals["geodesic θ"], th, atol=1e-9)
assert torch.allclose(residuals["Frobenius"], 2 * math.sqrt(2) * torch.sin(th / 2), atol=1e-5)
assert torch.allclose(residuals["quaternion"], 2 * torch.sin(th / 4), atol=1e-5)

# the pull (slope) at 180 degrees, relative to the pull at 0
for k, s in slopes.items():
    print(
        f"{k:11s}: slope at 0° {float(s[0]):.3f}, at 180° {float(s[-1]):.3f}, "
        f"ratio {float(s[-1] / s[0]):.3f}"
    )
assert slopes["Frobenius"][-1] < 0.01 * slopes["Frobenius"][0]  # Frobenius stops pulling at 180°
assert slopes["quaternion"][-1] > 0.7 * slopes["quaternion"][0]  # quaternion keeps ~71% (cos 45°)

# %% [markdown]
# The plot also shows what goes wrong without the sign fix: a network that outputs the
# quaternion `-q_gt`, a *perfect* rotation, would get a loss of 2 from `||q - q_gt||`.

# %%
q_gt = matrix_to_quaternion(R_gt)
q_pred = matrix_to_quaternion(R.detach())
aligned = torch.where((q_pred * q_gt).sum(-1, keepdim=True) >= 0, q_pred, -q_pred)
wrong_sign = (-aligned - q_gt).norm(dim=-1)  # the same rotations, the other sign

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.0))
deg = torch.rad2deg(th)
for k, v in residuals.items():
    ax1.plot(deg, v.detach(), label=k)
    ax2.plot(deg, slopes[k], label=k)
ax1.plot(deg, wrong_sign, "k:", label="||q - q_gt||, other sign")
ax1.set_ylabel("residual")
ax2.set_ylabel("d residual / d θ")
for ax in (ax1, ax2):
    ax.set_xlabel("rotation error θ (deg)")
    ax.set_xticks([0, 45, 90, 135, 180])
    ax.legend(fontsize=7)
fig.tight_layout()
plt.show()
assert float(wrong_sign[0]) > 1.99  # ~2 for a perfect prediction with the wrong sign

# %% [markdown]
# Near 0 all three grow linearly in `θ` (they are *distances*, like `|x|`, not squared). The
# Frobenius residual flattens towards 180°: a camera predicted facing backwards gets almost no
# gradient. The quaternion residual keeps 71% of its slope there, which is one reason to
# prefer it for a regressor that starts far from the answer. The translation residual is the
# squared distance `||t - t_gt||²` (the paper) or the distance `||t - t_gt||`:

# %%
t_pred, t_true = torch.tensor([0.3, 0.0, 0.4]), torch.zeros(3)
print(
    "squared:",
    round(float(translation_residual(t_pred, t_true, "squared")), 4),
    " l2:",
    round(float(translation_residual(t_pred, t_true, "l2")), 4),
)
assert math.isclose(float(translation_residual(t_pred, t_true, "squared")), 0.25)
assert math.isclose(float(translation_residual(t_pred, t_true, "l2")), 0.5, rel_tol=1e-6)

# %% [markdown]
# ## 2. Barron's general robust loss
#
# Barron (CVPR 2019) wrote one loss with a *shape* `α` and a *scale* `c`:
#
# $$\rho(x, \alpha, c) = \frac{|\alpha - 2|}{\alpha}
#   \left(\left(\frac{(x/c)^2}{|\alpha - 2|} + 1\right)^{\alpha/2} - 1\right)$$
#
# Its limits are familiar losses: α = 2 is L2, α = 1 pseudo-Huber (Charbonnier), α = 0
# Cauchy, α = -2 Geman-McClure, α → -∞ Welsch. Smaller α means a loss that grows more slowly
# for large `x`, so outliers pull less. The derivative `ψ = ∂ρ/∂x` is each residual's *pull*:
# for α = 2 it grows without bound, for α = 0 it decays like `1/x`, for α < 0 it goes back to 0
# (outliers are ignored).

# %%
x = torch.linspace(-6, 6, 601, requires_grad=True)
alphas = {
    "α=2 (L2)": 2.0,
    "α=1 (pseudo-Huber)": 1.0,
    "α=0 (Cauchy)": 0.0,
    "α=-2 (Geman-McClure)": -2.0,
    "α=-inf (Welsch)": -math.inf,
}
rho = {k: general_robust_loss(x, a, 1.0) for k, a in alphas.items()}
psi = {k: torch.autograd.grad(v.sum(), x, retain_graph=True)[0] for k, v in rho.items()}

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.0))
for k in alphas:
    ax1.plot(x.detach(), rho[k].detach(), label=k)
    ax2.plot(x.detach(), psi[k], label=k)
ax1.set_ylim(0, 6)
ax1.set_title("loss ρ(x, α, c=1)", fontsize=10)
ax2.set_title("pull ψ = ∂ρ/∂x", fontsize=10)
ax2.set_ylim(-3, 3)
for ax in (ax1, ax2):
    ax.set_xlabel("residual x")
ax1.legend(fontsize=7)
fig.tight_layout()
plt.show()

# %% [markdown]
# The named special cases, checked against their closed forms, and the role of `c`: every
# member is `(x/c)²/2` for `|x| << c`, so `c` is the width of the quadratic bowl, beyond which
# the losses part ways. That bowl is quadratic in the *residual*: a residual that is itself a
# squared distance, like the paper's translation residual `x = ||t - t_gt||²`, gives
# `ρ ≈ ||t - t_gt||⁴ / (2c²)` near zero, quartic in the error, so the pull on a small
# translation error vanishes like its cube. The `l2` residual (the distance) keeps it linear.

# %%
xs = x.detach()
closed_forms = {
    2.0: 0.5 * xs**2,
    1.0: torch.sqrt(xs**2 + 1) - 1,
    0.0: torch.log(0.5 * xs**2 + 1),
    -2.0: 2 * xs**2 / (xs**2 + 4),
    -math.inf: 1 - torch.exp(-0.5 * xs**2),
}
for a, ref in closed_forms.items():
    assert torch.allclose(general_robust_loss(xs, a, 1.0), ref, atol=1e-9), a
# continuous in alpha, also across the special values
for a in (2.0, 0.0):
    near = general_robust_loss(xs, a + 1e-6, 1.0)
    assert torch.allclose(near, general_robust_loss(xs, a, 1.0), atol=1e-4)
# quadratic for small residuals, whatever alpha
c, small = 0.5, torch.tensor([1e-3, -2e-3])
for a in (2.0, 1.0, 0.0, -2.0, -math.inf):
    assert torch.allclose(general_robust_loss(small, a, c), 0.5 * (small / c) ** 2, rtol=1e-4)
# a squared distance as the residual: quartic in the error near zero
d = torch.tensor([1e-2, 2e-2])
assert torch.allclose(general_robust_loss(d**2, 1.0, c), d**4 / (2 * c**2), rtol=1e-4)
print("at x = 5 (c = 1):", {k: round(float(v[550].detach()), 3) for k, v in rho.items()})

# %% [markdown]
# ## 3. The adaptive loss: learning α and c
#
# Why not let training pick `α` and `c`? Minimizing `ρ` itself would cheat: for any residual,
# `ρ` only decreases as `α` decreases or `c` grows, so the loss would drive itself to zero.
# Barron's fix is to read `ρ` as a negative log-likelihood:
# `p(x | α, c) = exp(-ρ(x, α, c)) / (c Z(α))` is a probability density (for α ≥ 0) and the
# *adaptive loss* is
#
# $$-\log p(x \mid \alpha, c) = \rho(x, \alpha, c) + \log c + \log Z(\alpha).$$
#
# The `log c + log Z(α)` terms charge for wide, heavy-tailed densities. `Z(α)` has no closed
# form; the package integrates it numerically once (`log_partition`). For α = 2 the density is
# a Gaussian, `Z = √(2π)`; for α = 0 a Cauchy-like density, `Z = π√2`.

# %%
r = torch.tensor([0.3, 2.0, 10.0])
assert (general_robust_loss(r, 0.0, 1.0) < general_robust_loss(r, 1.0, 1.0)).all()  # lower α ...
assert (
    general_robust_loss(r, 1.0, 2.0) < general_robust_loss(r, 1.0, 1.0)
).all()  # ... or larger c: smaller ρ

logZ = log_partition(torch.tensor([0.0, 1.0, 2.0]))
print(
    "Z(0), Z(1), Z(2) =",
    logZ.exp().numpy().round(4),
    " π√2 =",
    round(math.pi * math.sqrt(2), 4),
    " √(2π) =",
    round(math.sqrt(2 * math.pi), 4),
)
assert math.isclose(float(logZ[2].exp()), math.sqrt(2 * math.pi), rel_tol=1e-4)
assert math.isclose(float(logZ[0].exp()), math.pi * math.sqrt(2), rel_tol=1e-4)

# the densities integrate to 1 (alpha = 1, 2; alpha = 0 has too heavy tails for a short grid)
grid = torch.linspace(-300, 300, 600001)
for a in (1.0, 2.0):
    dens = torch.exp(-general_robust_loss(grid, a, 1.0) - log_partition(torch.tensor(a)))
    mass = float(torch.trapezoid(dens, grid))
    assert abs(mass - 1) < 2e-3, (a, mass)

fig, ax = plt.subplots(figsize=(4.5, 2.8))
g = torch.linspace(-6, 6, 601)
for a in (0.0, 1.0, 2.0):
    ax.plot(
        g,
        torch.exp(-general_robust_loss(g, a, 1.0) - log_partition(torch.tensor(a))),
        label=f"α = {a:g}",
    )
ax.set_title("density exp(-ρ) / Z(α), c = 1", fontsize=10)
ax.set_xlabel("residual x")
ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# Lower α means heavier tails: a density that expects outliers, so it is not surprised (and
# does not pull hard) when it sees one. With learnable α and c, training chooses how robust
# to be. The package's `AdaptiveRobustLoss` keeps α in `(0.001, 1.999)` and c above a floor,
# through a sigmoid and a softplus of free parameters. So the adaptive loss spans Cauchy to
# nearly L2 and can never become Geman-McClure (α = -2) or Welsch (α → -∞): for α < 0, ρ is
# bounded, `exp(-ρ)` does not decay and has no finite `Z(α)`, so there is no likelihood to
# learn α from. The kernels that ignore outliers entirely are available only as fixed ones.

# %%
adaptive = AdaptiveRobustLoss(scale_init=1.0)
print(f"initial α = {float(adaptive.alpha.detach()):.3f}, c = {float(adaptive.scale.detach()):.3f}")
nll = adaptive(r)
expected = (
    general_robust_loss(r, adaptive.alpha, adaptive.scale)
    + torch.log(adaptive.scale)
    + log_partition(adaptive.alpha)
)
assert torch.allclose(nll, expected)
with torch.no_grad():  # the latent as far as it goes either way: α stays inside the range
    reach = []
    for latent in (-1e3, 1e3):
        adaptive.alpha_latent.fill_(latent)
        reach.append(float(adaptive.alpha))
    adaptive.alpha_latent.zero_()
print(f"α reachable: {reach[0]:.3f} to {reach[1]:.3f}")
assert 0.0 < reach[0] and reach[1] < 2.0  # never Geman-McClure (-2) or Welsch (-inf)

# %% [markdown]
# ## 4. A batch with outliers: robust rotation averaging
#
# A toy version of what the robust kernel does in training. One unknown rotation `R*` is
# observed 60 times: 45 observations with about 5° of noise, and 15 outliers (a quarter),
# random rotations, like a camera the network got completely wrong. We estimate `R*` by
# minimizing the mean of `ρ(residual(R, R_i))` over `R` (gradient descent on an axis-angle
# update), starting from the chordal L2 mean (the SVD projection of the average matrix).


# %%
def chordal_mean(Rs):
    """The rotation closest (Frobenius) to the mean of the matrices: the closed-form L2 average."""
    U, _, Vh = torch.linalg.svd(Rs.mean(0))
    d = torch.sign(torch.linalg.det(U @ Vh))
    return U @ torch.diag(torch.tensor([1.0, 1.0, float(d)])) @ Vh


def robust_average(Rs, alpha=None, scale=0.05, kernel=None, steps=150, lr=0.02):
    """Minimize mean rho(quaternion residual) over R = exp(v) R_0.

    `kernel` (an AdaptiveRobustLoss) replaces the fixed (alpha, scale) when given.
    """
    R0 = chordal_mean(Rs)
    v = torch.zeros(3, requires_grad=True)
    params = [v] + (list(kernel.parameters()) if kernel is not None else [])
    opt = torch.optim.Adam(params, lr=lr)
    for _ in range(steps):
        res = rotation_residual(axis_angle_to_matrix(v) @ R0, Rs, "quaternion")
        loss = (
            kernel(res) if kernel is not None else general_robust_loss(res, alpha, scale)
        ).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return (axis_angle_to_matrix(v) @ R0).detach()


def observations(n_inliers=45, n_outliers=15, noise_deg=5.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    R_true = random_rotations(1, g, torch.float64)[0]
    noise = axis_angle_to_matrix(math.radians(noise_deg) * torch.randn(n_inliers, 3, generator=g))
    Rs = torch.cat([noise @ R_true, random_rotations(n_outliers, g, torch.float64)])
    is_outlier = torch.arange(len(Rs)) >= n_inliers
    return Rs, R_true, is_outlier


KERNELS = {"L2 (α=2)": 2.0, "α=1": 1.0, "Cauchy (α=0)": 0.0, "G-McClure (α=-2)": -2.0}


def experiment(n_inliers=45, n_outliers=15, seed=0):
    """Errors (degrees) of each estimate, and the (α, c) the adaptive loss learned."""
    Rs, R_true, _ = observations(n_inliers, n_outliers, seed=seed)
    errors = {"chordal mean": math.degrees(geodesic_angle(chordal_mean(Rs), R_true))}
    for name, a in KERNELS.items():
        errors[name] = math.degrees(geodesic_angle(robust_average(Rs, a), R_true))
    kernel = AdaptiveRobustLoss(scale_init=0.1)
    errors["adaptive"] = math.degrees(geodesic_angle(robust_average(Rs, kernel=kernel), R_true))
    return errors, (float(kernel.alpha.detach()), float(kernel.scale.detach()))


errors, (alpha_learned, c_learned) = experiment()
for k, e in errors.items():
    print(f"{k:17s} error {e:5.2f}°")
print(f"the adaptive loss learned α = {alpha_learned:.2f}, c = {c_learned:.3f}")
assert max(errors["Cauchy (α=0)"], errors["G-McClure (α=-2)"]) < errors["L2 (α=2)"] / 2
assert errors["adaptive"] < errors["L2 (α=2)"] / 2 and alpha_learned < 1.0
assert errors["chordal mean"] < errors["L2 (α=2)"]

# %% [markdown]
# The chordal mean (L2 on the *Frobenius* residual) beats L2 on the quaternion residual here:
# the Frobenius residual stops pulling near 180° (section 1), a mild robustness of its own.
# The quaternion residual keeps its slope, which helps far-off cameras learn, and for the same
# reason lets outliers pull hard: it needs the robust kernel.
#
# Why the robust kernels win: look at the gradient at the true rotation, where a good
# estimator should feel no net force. Each observation pulls with strength `|ψ(r_i)|` (the
# slope of ρ at its residual, left), along its own direction on the sphere of rotations.
# Strength alone does not decide where the estimate goes: pulls in opposite directions
# cancel. What moves it is the **net gradient**: the vector sum of the observations' gradients
# with respect to a small rotation update `R = exp(v) R*`, which we take for the inliers and
# for the outliers separately (middle).

# %%
Rs, R_true, is_outlier = observations()
res_true = rotation_residual(R_true[None], Rs, "quaternion").detach().requires_grad_(True)


def net_pull(kernel_alpha, group):
    """The gradient, w.r.t. v at v = 0, of the summed loss of one group of observations."""
    v = torch.zeros(3, requires_grad=True)
    res = rotation_residual(axis_angle_to_matrix(v) @ R_true, Rs[group], "quaternion")
    (grad,) = torch.autograd.grad(general_robust_loss(res, kernel_alpha, 0.05).sum(), v)
    return grad


fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(11.5, 3.2))
net, strength = {}, {}
for name in ("L2 (α=2)", "Cauchy (α=0)"):
    (pull,) = torch.autograd.grad(
        general_robust_loss(res_true, KERNELS[name], 0.05).sum(), res_true
    )
    strength[name] = float(pull[is_outlier].sum() / pull.sum())
    net[name] = {
        g: float(net_pull(KERNELS[name], sel).norm())
        for g, sel in (("inliers", ~is_outlier), ("outliers", is_outlier))
    }
    ax1.scatter(res_true.detach()[~is_outlier], pull[~is_outlier], s=10, label=f"{name}, inliers")
    ax1.scatter(
        res_true.detach()[is_outlier], pull[is_outlier], s=18, marker="x", label=f"{name}, outliers"
    )
ax1.set_yscale("log")
ax1.set_xlabel("residual 2 sin(θ/4) at the true rotation")
ax1.set_ylabel("pull strength |ψ(r)|")
ax1.set_title("each observation's pull strength", fontsize=10)
ax1.legend(fontsize=7)
x = torch.arange(2.0)
for k, group in enumerate(("inliers", "outliers")):
    ax2.bar(x + 0.38 * (k - 0.5), [net[n][group] for n in net], width=0.38, label=group)
ax2.set_xticks(x, list(net))
ax2.set_yscale("log")
ax2.set_ylabel("|net gradient| at the truth")
ax2.set_title("net pull of each group", fontsize=10)
ax2.legend(fontsize=8)
names = list(errors)
ax3.barh(
    names, [errors[n] for n in names], color=["0.6"] + ["tab:blue"] * len(KERNELS) + ["tab:green"]
)
ax3.set_xlabel("error of the estimate (deg)")
ax3.set_title("where each estimate ends", fontsize=10)
ax3.invert_yaxis()
fig.tight_layout()
plt.show()
for name, groups in net.items():
    share = groups["outliers"] / (groups["inliers"] + groups["outliers"])
    print(
        f"{name:13s}: outliers give {100 * strength[name]:3.0f}% of the pull strength, "
        f"net pull of the outliers {groups['outliers']:7.1f} vs the inliers "
        f"{groups['inliers']:6.1f} ({100 * share:.0f}% of the two)"
    )
# under L2 the outliers' net pull outweighs the inliers': the estimate is dragged off the
# truth; under Cauchy it is a small fraction of theirs
assert net["L2 (α=2)"]["outliers"] > 2 * net["L2 (α=2)"]["inliers"]
assert net["Cauchy (α=0)"]["outliers"] < 0.1 * net["Cauchy (α=0)"]["inliers"]

# %% [markdown]
# Much of the pull strength cancels in the sum: the inliers surround the truth, so theirs
# nearly cancels (what is left comes from the noise of 45 samples), and the outliers,
# scattered at random, keep only a part of theirs. Under L2 that part is still several times
# the inliers' net pull, so the minimum moves towards the outliers until the inliers pull back
# as hard; under Cauchy it is a few percent of it, and the estimate stays near the inliers.

# %% [markdown]
# In SparsePose the residuals of one batch are those of many cameras in many sequences.
# Early in training some cameras are predicted far off (the wide-baseline, symmetric or
# textureless ones); the robust kernel keeps them from dominating the gradient, and the
# adaptive version decides from the data how heavy the tails are.

# %% [markdown]
# ## 5. The SparsePose loss in the package
#
# `SparsePoseLoss(cfg)(out, batch)` takes the model's poses at every step,
# `out["R_steps"] (T+1, B, C, 3, 3)` and `out["t_steps"] (T+1, B, C, 3)`, and the batch's
# canonical ground truth `R (B, C, 3, 3)`, `t (B, C, 3)` with the camera mask `(B, C)`. It
# sums rotation and translation terms, each through its own adaptive kernel, on the initial
# estimate (step 0) and the last step, averaged over real cameras other than camera 0 (which
# the canonical frame fixes to the identity). We build a batch of two sequences of four
# cameras (the second has one padded slot) and fake "model outputs" that are noisy copies.


# %%
def orbit(n, radius=3.0, elevation_deg=20.0, arc_deg=200.0):
    az = torch.deg2rad(torch.linspace(0.0, arc_deg, n))
    el = math.radians(elevation_deg)
    eyes = radius * torch.stack(
        [
            torch.cos(az) * math.cos(el),
            torch.sin(az) * math.cos(el),
            torch.full_like(az, math.sin(el)),
        ],
        -1,
    )
    return canonicalize(*look_at(eyes, torch.zeros(n, 3)))


R_a, t_a = orbit(4)
R_b, t_b = orbit(4, arc_deg=120.0)
batch = {
    "R": torch.stack([R_a, R_b]),
    "t": torch.stack([t_a, t_b]),
    "mask": torch.tensor([[True, True, True, True], [True, True, True, False]]),
}


def noisy(R, t, deg, sigma, g):
    dR = axis_angle_to_matrix(math.radians(deg) * torch.randn(*R.shape[:-2], 3, generator=g))
    return dR @ R, t + sigma * torch.randn(t.shape, generator=g)


g = torch.Generator().manual_seed(1)
steps = [noisy(batch["R"], batch["t"], 20.0, 0.2, g)] + [
    noisy(batch["R"], batch["t"], 3.0, 0.03, g) for _ in range(3)
]
out = {"R_steps": torch.stack([s[0] for s in steps]), "t_steps": torch.stack([s[1] for s in steps])}

loss_fn = SparsePoseLoss(SparsePoseConfig())
loss, logs = loss_fn(out, batch)
print({k: round(v, 3) for k, v in logs.items()})
assert logs["rot_deg_final"] < logs["rot_deg_init"]

# %% [markdown]
# Camera 0 and padded cameras take no part: changing their predictions changes nothing.
# With the robust kernel switched off (the paper's ablation, `robust_loss=False`) the loss is
# just the mean residuals, which we can recompute by hand.

# %%
out2 = {k: v.clone() for k, v in out.items()}
out2["R_steps"][:, :, 0] = random_rotations(8, generator=g, dtype=torch.float64).reshape(4, 2, 3, 3)
out2["t_steps"][:, 1, 3] = 100.0  # the padded slot of sequence 2
assert torch.allclose(loss_fn(out2, batch)[0], loss)

plain = SparsePoseLoss(SparsePoseConfig(robust_loss=False))
free = batch["mask"].clone()
free[:, 0] = False
by_hand = sum(
    rotation_residual(out["R_steps"][k], batch["R"], "quaternion")[free].mean()
    + translation_residual(out["t_steps"][k], batch["t"], "squared")[free].mean()
    for k in (0, 3)  # the initial estimate and the last step
)
print(
    f"loss without the robust kernel: {float(plain(out, batch)[0]):.4f}, "
    f"by hand: {float(by_hand):.4f}"
)
assert torch.allclose(plain(out, batch)[0], by_hand)

# %% [markdown]
# ## 6. Where c starts: a lesson from this project's training runs
#
# The paper does not say how `c` is initialised. This package first started it at `c = 1`,
# and a model trained that way never left the "predict the identity" solution, while the same
# training with the plain mean learned (`docs/learnability.md`, on the paper's adaptive loss).
# The reason is visible in the gradients. This task's residuals are about 0.1 (quaternion
# distance), so with `c = 1` every residual sits in the kernel's quadratic bowl: the pull
# `∂ρ/∂x` grows with `x`, the sequences the model cannot solve yet (large residuals) dominate
# the batch, and the ones it could learn from (small residuals) get almost no gradient. With
# `c` at the residuals' median the pull saturates past `c`, and the small residuals count.

# %%
solved = torch.full((6,), 0.03)  # residuals the model is learning to reduce
unsolvable = torch.full((2,), 0.6)  # far-off cameras, not learnable yet
x = torch.cat([solved, unsolvable]).requires_grad_(True)
shares = {}
for c in (1.0, float(x.detach().median())):
    (pull,) = torch.autograd.grad(general_robust_loss(x, 1.0, c).sum(), x)
    shares[c] = float(pull[:6].sum() / pull.sum())
    print(f"c = {c:.2f}: share of the gradient from the solvable residuals {shares[c]:.2f}")
assert shares[1.0] < 0.2 < shares[float(x.detach().median())]

# %% [markdown]
# And `c` cannot fix itself quickly: it is `c_min + softplus(s)`, and Adam moves `s` by about
# the learning rate per step, so going from 1 to 0.1 at lr 1e-4 takes tens of thousands of
# steps. The package's switch `robust_scale_init="auto"` starts each kernel's `c` at the median
# residual of the first training batch (once; the flag is saved with the model). With it the
# paper's loss learns like the plain one: 96.5 % RRA@15 on short baselines after 1,200 steps,
# where the run started at `c = 1` stayed at the identity floor's 90 %.
#
# > **The shipped checkpoint departs from the paper here.** It was trained with the robust
# > kernel off (`robust_loss=False`: the plain means of section 5). Its first training stage
# > predates the `"auto"` start, and the later stages kept the same loss. Notebook 00 lists
# > all of its departures from the paper; `sparsepose_lite/checkpoints/MODEL_CARD.md` says
# > how it was trained.

# %%
auto = AdaptiveRobustLoss(scale_init="auto")
auto.train()
auto.init_scale_from(torch.tensor([0.05, 0.08, 0.12, 0.5]))  # the first batch's residuals
print(f"c after the first batch: {float(auto.scale.detach()):.3f}")
assert math.isclose(float(auto.scale.detach()), 0.08, rel_tol=1e-6)
auto.init_scale_from(torch.tensor([3.0]))  # later batches leave it to the optimiser
assert math.isclose(float(auto.scale.detach()), 0.08, rel_tol=1e-6)

# %% [markdown]
# ## Summary
#
# * Rotation residuals are functions of the angle: Frobenius `2√2 sin(θ/2)` (flat near 180°,
#   so far-off cameras get no gradient), quaternion `2 sin(θ/4)` (sign-invariant, keeps its
#   slope), geodesic `θ`. A quaternion loss must compare against both `q_gt` and `-q_gt`.
# * Barron's `ρ(x, α, c)` spans L2 (α=2), pseudo-Huber (1), Cauchy (0), Geman-McClure (-2),
#   Welsch (-∞); `c` is the width of the quadratic bowl; lower α, less pull from outliers.
# * The adaptive loss learns α and c by minimizing `ρ + log c + log Z(α)`, a negative
#   log-likelihood; without the normalizer it would drive itself to zero.
# * With a quarter of outliers, L2 averaging is pulled several degrees off while Cauchy-like kernels
#   stay near the inlier accuracy; the adaptive loss picks a low α by itself.
# * `SparsePoseLoss` applies all this to the initial and final poses, cameras 1..C-1 only.
# * Start `c` at the residuals (`robust_scale_init="auto"`): at `c = 1`, ten times this task's
#   residuals, the kernel is a plain squared loss dominated by the unsolvable cameras, and
#   training stalls.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** Iteratively reweighted least squares sees a robust loss as a weighted L2 with weights
# `w(x) = ψ(x) / x`. Write `cauchy_weight(x, c)` for α = 0 in closed form (differentiate
# `log((x/c)²/2 + 1)` by hand). The check compares with autograd.

# %%
cauchy_weight = None  # your function here
cauchy_weight = reference_solution("05", "cauchy_weight", cauchy_weight)


def check_exercise_1(fn):
    xs = torch.linspace(0.01, 3.0, 500, requires_grad=True)
    for c in (0.1, 1.0, 3.0):
        psi = torch.autograd.grad(general_robust_loss(xs, 0.0, c).sum(), xs)[0]
        assert torch.allclose(torch.as_tensor(fn(xs.detach(), c)), psi / xs.detach(), rtol=1e-6)
    print("exercise 1: correct")


if cauchy_weight is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(cauchy_weight)

# %% [markdown]
# **2.** A network head outputs 4 raw numbers per camera: not normalized, of either sign.
# Write `quaternion_loss(raw, q_gt)` (shapes `(N, 4)`, `q_gt` unit) that normalizes `raw`
# and returns the sign-invariant distance `min(||q - q_gt||, ||q + q_gt||)`. The check
# compares with `rotation_residual(..., "quaternion")` on the corresponding matrices.

# %%
quaternion_loss = None  # your function here
quaternion_loss = reference_solution("05", "quaternion_loss", quaternion_loss)


def check_exercise_2(fn):
    g2 = torch.Generator().manual_seed(5)
    raw = 3.0 * torch.randn(300, 4, generator=g2)
    q_true = torch.nn.functional.normalize(torch.randn(300, 4, generator=g2), dim=-1)
    expected = rotation_residual(
        quaternion_to_matrix(raw), quaternion_to_matrix(q_true), "quaternion"
    )
    assert torch.allclose(torch.as_tensor(fn(raw, q_true)), expected, atol=1e-5)
    assert torch.allclose(torch.as_tensor(fn(-raw, q_true)), expected, atol=1e-5)
    print("exercise 2: correct")


if quaternion_loss is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(quaternion_loss)

# %% [markdown]
# **3.** Rerun the experiment of section 4 *without* outliers and store its result as
# `no_outliers` (the errors and the learned `(α, c)`, as `experiment` returns them). Then read
# it: which α does the adaptive loss choose now, and which kernel wins? Why, given what
# section 2 says about the density each α stands for?

# %%
no_outliers = None  # your result here
no_outliers = reference_solution("05", "no_outliers", no_outliers, experiment=experiment)


def check_exercise_3(result):
    errs, (alpha, c) = result
    # recomputed from the pieces of section 4: the same observations, no outliers
    Rs_clean, R_clean, _ = observations(n_outliers=0)
    kernel = AdaptiveRobustLoss(scale_init=0.1)
    err_adaptive = math.degrees(geodesic_angle(robust_average(Rs_clean, kernel=kernel), R_clean))
    err_l2 = math.degrees(geodesic_angle(robust_average(Rs_clean, KERNELS["L2 (α=2)"]), R_clean))
    assert math.isclose(errs["adaptive"], err_adaptive, abs_tol=1e-6)
    assert math.isclose(errs["L2 (α=2)"], err_l2, abs_tol=1e-6)
    assert math.isclose(alpha, float(kernel.alpha.detach()), abs_tol=1e-6)
    print("exercise 3: correct; now read the learned α and the errors in your result")


if no_outliers is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(no_outliers)
