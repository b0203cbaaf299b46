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
# # 07 · The shipped model, and every view as the reference
#
# The package ships a SparsePose checkpoint trained by its own code on the synthetic world
# (`sparsepose_lite/checkpoints/MODEL_CARD.md`). This notebook shows what it can and cannot do,
# and a test-time procedure that makes it better without any training. The procedure runs the
# model once with each view as the reference, then *synchronises* the rotations.
#
# **What you will learn**
#
# 1. How to load the shipped checkpoint and predict the poses of C images with known intrinsics.
# 2. How its accuracy depends on how far apart the views are: short arcs versus the whole orbit.
# 3. Why a relative rotation that the model predicts as *short* is more trustworthy.
# 4. Rotation synchronisation, by hand for two views, then with robust weights.
# 5. What synchronising C reference passes buys on the whole orbit, and where it stops.
# 6. What exactly is wrong at wide baselines: the axis of the rotation, or its angle.
#
# Everything comes from the installed package; about a minute on a CPU.

# %%
import math

import matplotlib.pyplot as plt
import numpy as np
import torch

from sparsepose_lite import viz
from sparsepose_lite.alignment import apply_similarity, umeyama
from sparsepose_lite.cameras import camera_centers
from sparsepose_lite.data.dataset import collate, to_model_batch
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.figures import pair_errors_by_angle
from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.model import load_model, predict_poses, shipped_checkpoint
from sparsepose_lite.model.synchronise import (
    all_reference_poses,
    synchronise_rotations,
    synchronised_poses,
)
from sparsepose_lite.rotations import (
    axis_angle_to_matrix,
    geodesic_angle,
    rotation_axes,
    signed_yaw,
)

torch.set_num_threads(2)
torch.manual_seed(0)
plt.rcParams["figure.dpi"] = 80

# %% [markdown]
# ## 1. Predicting poses with the shipped checkpoint
#
# `load_model` rebuilds the model from the file (its config is stored inside, and it loads with
# `weights_only=True`). `predict_poses` takes C images of one object and their pixel
# intrinsics. It returns world-to-camera rotations and translations in the OpenCV convention,
# in the *canonical frame*: camera 0 at the identity, looking at the object centre from
# distance 1 (notebook 01).
#
# The test images come from the world's held-out categories (the model never saw them): nine
# views spread over the whole orbit, the uniform protocol of the evaluation.

# %%
model = load_model(shipped_checkpoint())
cfg = model.cfg
n_params = sum(p.numel() for p in model.parameters())
print(
    f"{n_params / 1e6:.2f} M parameters; input {cfg.image_size}x{cfg.image_size}, "
    f"encoder {cfg.encoder} ({cfg.encoder_input} input), {cfg.refine_steps} refinement steps"
)


def test_batch(C, sequences, frame_window=None, seed=0):
    """``sequences`` held-out sequences per test category, C views each, from ``frame_window``
    consecutive orbit frames (``None``: the whole orbit): the model's batch dict (canonical
    ground truth), the categories, and the collated samples (world-frame poses)."""
    ds = heldout_dataset(C, sequences, cfg.image_size, frame_window=frame_window, seed=seed)
    samples = collate([ds[i] for i in range(len(ds))])
    return to_model_batch(samples, "cpu"), samples["category"], samples


batch, cats, raw = test_batch(C=9, sequences=2, seed=7)  # 2 x 8 categories
out = predict_poses(model, batch["images"][0], batch["K"][0])
m = camera_metrics(out["R"], out["t"], batch["R"][0], batch["t"][0])
print(f"{cats[0]}: RRA@15 {m['rra@15']:.2f}, RRA@30 {m['rra@30']:.2f}, CC@0.2 {m['cc@0.2']:.2f}")
fig, _ = viz.image_grid(
    batch["images"][0], ncols=9, size=1.0, titles=[f"view {i}" for i in range(9)]
)
plt.show()

# %%
assert torch.equal(out["R"][0], torch.eye(3)) and torch.equal(out["t"][0], torch.zeros(3))

# %% [markdown]
# ## 2. Short arcs and the whole orbit
#
# The same model scored on views drawn from windows of consecutive orbit frames (6 frames are
# about 11–22° of orbit, 40 frames 72–144°) and from the whole orbit (8 test categories, 2
# sequences each, C = 5). `heldout_metrics` is the package's score on these fixed held-out
# sequences, the one training reports: each sequence scored by `camera_metrics`, averaged per
# category, then over categories.

# %%
acc = {}
for window in (6, 15, 40, None):  # None: the whole orbit
    r = heldout_metrics(model, views=(5,), sequences=2, frame_window=window)
    acc["whole" if window is None else window] = r["rra@15"]
    where = "the whole orbit" if window is None else f"{window} frames"
    print(f"views from {where:>15s}: RRA@15 {100 * r['rra@15']:5.1f} %")

# %% [markdown]
# It is accurate where the views overlap and poor where they do not. On the whole orbit, two
# views can see the object from opposite sides, and their relative rotation must be read from
# the object's shape rather than from shared texture. A 64-pixel CNN trained for about two
# CPU hours has not learned that. (The paper uses DINO features at 224 pixels and days on GPUs.)

# %%
assert acc[6] > 0.8 and acc["whole"] < acc[40] < acc[6]

# %% [markdown]
# ## 3. Which of its estimates to trust
#
# The model compares every view with view 0 (the paired encoder stacks each image with the
# reference image). So it can be asked again with another reference: swap views 0 and r, and it
# returns every view's rotation in the frame of view r, an estimate of `R_i R_r^T`.
# `all_reference_poses` does this for every r, as one batch. For 16 whole-orbit sequences of
# C = 9 that gives 16 · 9 · 8 = 1152 estimates. How often is each one within 15° of the truth,
# as a function of the angle the model predicts?

# %%
with torch.no_grad():
    M, _ = all_reference_poses(model, batch["images"], batch["K"], batch["mask"])
R_gt = batch["R"]
M_true = R_gt[:, None, :] @ R_gt[:, :, None].transpose(-1, -2)  # [b, r, i] = R_i R_r^T
off = ~torch.eye(9, dtype=torch.bool).expand(16, 9, 9)
pred_deg = torch.rad2deg(geodesic_angle(M, torch.eye(3)))[off]
err_deg = torch.rad2deg(geodesic_angle(M, M_true))[off]
bins = [0, 30, 60, 90, 120, 180]
rates = []
for lo, hi in zip(bins[:-1], bins[1:], strict=True):
    sel = (pred_deg >= lo) & (pred_deg < hi)
    rate = float((err_deg[sel] < 15).float().mean()) if sel.any() else float("nan")
    rates.append(rate)
    n_sel = int(sel.sum())
    print(f"predicted {lo:3d}-{hi:3d} deg: {n_sel:4d} estimates, {100 * rate:5.1f} % within 15°")

fig, ax = plt.subplots(figsize=(4.5, 3))
ax.scatter(pred_deg, err_deg, s=3, alpha=0.4)
ax.axhline(15, color="k", lw=0.8, ls="--")
ax.set_xlabel("predicted relative rotation (deg)")
ax.set_ylabel("error (deg)")
ax.set_title("one estimate per (reference, view) pair")
fig.tight_layout()
plt.show()

# %% [markdown]
# Estimates the model calls short are right far more often than those it calls long. So when a
# view's rotation is measured from several references, the short measurements should count more.

# %%
assert rates[0] > 2 * rates[-2]

# %% [markdown]
# ## 4. Synchronisation, by hand
#
# Write `M[r, i]` for pass r's estimate of `R_i R_r^T`. Every pair of views is measured twice,
# once from each end, and each view from every other one. *Rotation synchronisation* looks for
# the rotations `R_i` (`R_0 = I`) that agree best with all the measurements.
#
# Take two views. Pass 0 says `R_1 = M[0, 1] = Rz(30°)`. Pass 1 says `R_0 R_1^T = M[1, 0] =
# Rz(-50°)`, so `R_1 = Rz(50°)`. The chordal average of the two candidates is their sum
# projected back to a rotation (the nearest rotation by SVD). For two rotations about one axis
# it is the rotation half way, `Rz(40°)`:


# %%
def rz(deg):
    return axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.radians(deg)]))


cand_a, cand_b = rz(30), rz(-50).T  # R_1 from pass 0, and from pass 1
U, _, Vh = torch.linalg.svd(cand_a + cand_b)
R1 = U @ Vh
print(f"average: Rz({math.degrees(math.atan2(R1[1, 0], R1[0, 0])):.1f} deg)")
M2 = torch.stack([torch.stack([torch.eye(3), rz(30)]), torch.stack([rz(-50), torch.eye(3)])])
R_pkg = synchronise_rotations(
    M2[None], torch.ones(1, 2, dtype=torch.bool), sigma_deg=0, prior_deg=0
)
assert (
    float(geodesic_angle(R_pkg[0, 1], rz(40))) < 1e-4 and float(geodesic_angle(R1, rz(40))) < 1e-4
)

# %% [markdown]
# With C views, each view is updated in turn from its `2 (C - 1)` measurements
# (`R_i <- proj(sum_r w_ri M[r, i] R_r + sum_j w_ij M[i, j]^T R_j)`), for a few sweeps. The
# weights `w` are where the robustness is:
#
# * a **prior** `exp(-(angle(M[r, i]) / 75°)^2)` that trusts measurements predicted as short
#   (section 3);
# * a **robust (Cauchy) weight** `1 / (1 + (residual / 20°)^2)`, recomputed every sweep from
#   how far each measurement is from the current solution, so that agreeing measurements
#   outvote wrong ones.
#
# The solver starts from the reference pass that agrees best with all the others. A bad start
# can put a consistent group of views in the wrong place as a whole, and per-view sweeps cannot
# move the group back.

# %% [markdown]
# ## 5. What synchronisation buys
#
# The same 16 whole-orbit sequences, one pass (view 0 as the reference, what the model
# returns) against the nine passes synchronised (`synchronised_poses`; also
# `predict_poses(..., synchronise=True)` and the evaluation method `sparsepose-sync`).
# `heldout_metrics` scores any function that maps a batch to named pose sets:


# %%
def one_pass_and_synchronised(batch, generator):
    """The model's one pass and its C passes synchronised, for every sequence of the batch."""
    s = synchronised_poses(model, batch["images"], batch["K"], batch["mask"], generator)
    return {"one": (s["R_single"], s["t_single"]), "sync": (s["R"], s["t"])}


res = heldout_metrics(
    one_pass_and_synchronised, views=(9,), sequences=2, image_size=cfg.image_size, seed=7
)
for name, label in (("one", "one pass"), ("sync", "synchronised")):
    print(
        f"{label:13s}: RRA@15 {100 * res[f'{name}_rra@15']:5.1f} %, "
        f"RRA@30 {100 * res[f'{name}_rra@30']:5.1f} %, "
        f"CC@0.2 {100 * res[f'{name}_cc@0.2']:5.1f} %"
    )

# %% [markdown]
# The analyses below look inside these passes, on the batch of section 1:

# %%
with torch.no_grad():
    sync = synchronised_poses(model, batch["images"], batch["K"], batch["mask"])

# %% [markdown]
# Where does the gain come from? Score each pair of cameras on its own, sorted by the true angle
# between the two (`pair_errors_by_angle`; the `angles` figure of `sparsepose-lite figures` does
# this for a whole evaluation):

# %%
edges = [0, 40, 90, 180.01]
within = {name: [[] for _ in edges[:-1]] for name in ("one pass", "synchronised")}
for b in range(16):
    for name, key in (("one pass", "R_single"), ("synchronised", "R")):
        true, err = pair_errors_by_angle(sync[key][b].double(), batch["R"][b].double())
        for k, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            within[name][k].append(err[(true >= lo) & (true < hi)] < 15)
by_angle = {
    name: [float(torch.cat(v).double().mean()) for v in bins_] for name, bins_ in within.items()
}
labels = ["0-40°", "40-90°", "90-180°"]
n_pairs = [int(torch.cat(v).numel()) for v in within["one pass"]]
for name, rates_ in by_angle.items():
    cells = "  ".join(f"{lab} {100 * r:5.1f} %" for lab, r in zip(labels, rates_, strict=True))
    print(f"{name:13s}: {cells}")
print("pairs        :", dict(zip(labels, n_pairs, strict=True)))

fig, ax = plt.subplots(figsize=(4.5, 2.8))
x = np.arange(3)
for k, (name, rates_) in enumerate(by_angle.items()):
    ax.bar(x + 0.38 * (k - 0.5), [100 * r for r in rates_], width=0.38, label=name)
ax.set_xticks(x, labels)
ax.set_xlabel("true angle between the two cameras")
ax.set_ylabel("pairs within 15° (%)")
ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# One pass is often wrong even about neighbouring cameras, under 40° apart. Each of them is
# measured from view 0, usually far from both, so their relative rotation carries two
# wide-baseline errors. Synchronisation also measures them from each other, and most of its
# gain is on those close pairs. Past 90° it fixes little, because few passes get those right.

# %%
assert by_angle["synchronised"][0] > by_angle["one pass"][0] + 0.1

# %% [markdown]
# Camera centres seen from above for three of the sequences (the world frame, z up), the
# prediction aligned to the truth by the similarity of the CC metric (hollow: truth, orange:
# prediction, a red line per camera's error). The scores above the panels are RRA@15:

# %%
fig, axs = plt.subplots(2, 3, figsize=(8, 5.4))
for col, b in enumerate((0, 1, 2)):
    c_gt = camera_centers(raw["R"][b].double(), raw["t"][b].double())  # world frame
    for row, (name, key) in enumerate((("one pass", "_single"), ("synchronised", ""))):
        c_est = camera_centers(sync["R" + key][b].double(), sync["t" + key][b].double())
        s_, A_, b_ = umeyama(c_est, c_gt)
        m = camera_metrics(sync["R" + key][b], sync["t" + key][b], batch["R"][b], batch["t"][b])
        viz.plot_center_errors_xy(
            axs[row, col],
            apply_similarity(s_, A_, b_, c_est),
            c_gt,
            title=f"{cats[b]}, {name}: {m['rra@15']:.2f}",
        )
fig.tight_layout()
plt.show()

# %% [markdown]
# On 16 sequences the camera-centre score moves by a few points either way (translations keep
# pass 0's offsets; only the rotations are synchronised). On the package's larger evaluation
# (`docs/learnability.md`, section 10), synchronisation adds
# about 6 points of RRA@15 on the whole orbit (11 at C = 9) and 8 points on 40-frame windows,
# and the gain grows with C: more views give more paths between far views. It cannot create
# what no pass knows. Where every pass is wrong about a view, the synchronised answer is wrong
# too; at C = 3 there are few paths, and the gain is small.

# %%
assert res["sync_rra@15"] > res["one_rra@15"]

# %% [markdown]
# ## 6. Wrong how: the axis or the angle?
#
# On an orbit every camera turns about the world's up direction, so a relative rotation is,
# up to small elevation changes, a turn about the up axis seen from the reference camera. Any
# rotation splits into an axis and an angle, so an estimate can be wrong in either. Point both
# axes up (`rotation_axes`), so that the direction of the turn moves into the *sign* of the
# angle (`signed_yaw`: positive for a turn about the camera's up direction, `-y` in OpenCV).
# Then compare the two parts separately, for the 1152 pass estimates `M` of section 3, by the
# true angle:

# %%
true_deg = torch.rad2deg(geodesic_angle(M_true, torch.eye(3)))[off]
axis_err = torch.rad2deg(
    torch.arccos((rotation_axes(M) * rotation_axes(M_true)).sum(-1).clamp(-1, 1))
)[off]
yaw_err = torch.rad2deg(signed_yaw(M) - signed_yaw(M_true))[off]
yaw_err = (yaw_err + 180) % 360 - 180  # wrapped to (-180, 180]
wrong_way = (torch.sign(signed_yaw(M)) != torch.sign(signed_yaw(M_true)))[off]
parts = {}
for lo, hi in ((0, 40), (40, 90), (90, 180.01)):
    sel = (true_deg >= lo) & (true_deg < hi)
    parts[lo] = (
        float((axis_err[sel] < 20).float().mean()),
        float((yaw_err[sel].abs() < 15).float().mean()),
        float(wrong_way[sel].float().mean()),
    )
    print(
        f"true {lo:3d}-{hi:3.0f} deg: axis within 20° {100 * parts[lo][0]:5.1f} %, "
        f"signed angle within 15° {100 * parts[lo][1]:5.1f} %, turns the wrong way "
        f"{100 * parts[lo][2]:5.1f} %"
    )

fig, axs = plt.subplots(1, 2, figsize=(8, 3), sharex=True, sharey=True)
for ax, values, title in (
    (axs[0], axis_err, "axis error (both pointed up)"),
    (axs[1], yaw_err, "signed-angle error"),
):
    ax.scatter(true_deg, values, s=3, alpha=0.4)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("true relative rotation (deg)")
    ax.set_title(title)
axs[0].set_ylabel("error (deg)")
fig.tight_layout()
plt.show()

# %% [markdown]
# Past 40° the model finds the axis almost every time. All of its error is in one number, the
# signed angle about that axis: spread over tens of degrees, and often of the wrong sign (a turn
# to the left read as one to the right). So the wide-baseline problem here is a 1-D one.
# `docs/learnability.md` (section 16) tries a classification head over that angle (`yaw_bins`):
# it reads medium angles better and far ones worse. The evidence for a precise far angle has to
# come from the features.

# %%
assert parts[40][0] > 0.9 and parts[90][0] > 0.9  # the axis: right
assert parts[90][1] < 0.5 * parts[90][0]  # the angle: mostly wrong past 90 deg

# %% [markdown]
# ## Summary
#
# * The shipped checkpoint predicts canonical poses for C images with known K
#   (`predict_poses`). It is accurate on short arcs and far from the paper on the whole orbit.
# * The model is more often right about relative rotations it predicts as short.
# * Past 40° its relative rotations turn about the right axis, by the wrong amount and often
#   the wrong way: the wide-baseline error is in one number.
# * Running it once per reference view measures every relative rotation from both ends.
#   Synchronising those measurements, with a short-edge prior and robust weights, gives one
#   consistent set of rotations and more accuracy on wide baselines, with no training and at C
#   times the cost.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the check.
#
# **1.** Turn off the prior (`prior_deg=0`) and, separately, the robust weight
# (`sigma_deg=0`) in `synchronise_rotations(M, batch["mask"], ...)`. Store the mean RRA@15
# over the 16 sequences of section 5 (translations as in `synchronised_poses`:
# `t = t_single + R_single[..., :, 2] - R[..., :, 2]`) in a dict
# `ablation = {"no prior": ..., "no robust weight": ...}`. Which ingredient matters more here?

# %%
ablation = None  # your result here


def check_exercise_1(values):
    ref = {}
    for name, kw in (("no prior", dict(prior_deg=0)), ("no robust weight", dict(sigma_deg=0))):
        R = synchronise_rotations(M, batch["mask"], **kw)
        t = sync["t_single"] + sync["R_single"][..., :, 2] - R[..., :, 2]
        t[:, 0] = 0
        ref[name] = np.mean(
            [camera_metrics(R[b], t[b], batch["R"][b], batch["t"][b])["rra@15"] for b in range(16)]
        )
    for k in ref:
        assert math.isclose(float(values[k]), ref[k], abs_tol=1e-6), (k, values[k], ref[k])
    print(f"exercise 1: correct ({ {k: round(100 * v, 1) for k, v in ref.items()} } %)")


if ablation is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(ablation)

# %% [markdown]
# **2.** The gain should grow with the number of views. Score `one_pass_and_synchronised` at
# C = 3 and C = 9 on 16 new whole-orbit sequences each (`heldout_metrics` with `sequences=2`,
# `seed=11`; its keys `"sync_rra@15/C=3"`, ...) and store in `gain_by_C` the synchronised RRA@15
# minus the one-pass RRA@15, `{3: ..., 9: ...}`.

# %%
gain_by_C = None  # your result here


def check_exercise_2(values):
    r = heldout_metrics(
        one_pass_and_synchronised, views=(3, 9), sequences=2, image_size=cfg.image_size, seed=11
    )
    for C in (3, 9):
        g = r[f"sync_rra@15/C={C}"] - r[f"one_rra@15/C={C}"]
        assert math.isclose(float(values[C]), g, abs_tol=1e-6), (C, values[C], g)
    print("exercise 2: correct")


if gain_by_C is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(gain_by_C)
