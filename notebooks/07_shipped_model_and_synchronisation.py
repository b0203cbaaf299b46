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
# > **Departures from the paper.** The shipped checkpoint is not the paper's model. It is the
# > package's `quick` model, trained in about two CPU hours, and it differs in five ways:
# > each view is stacked with the reference view as one 6-channel input (`encoder_input=
# > "paired"`; the paper encodes each image alone); the robust kernel is off (`robust_loss=
# > False`); a 64-pixel CNN trained from scratch replaces DINO ViT-B/8 at 224 pixels; the
# > refiner samples P = 64 points over T = 4 steps (the paper: 1,000 points, 10 steps); and the
# > initial translation is read as an offset from the camera that looks at the canonical
# > centre (`init_translation="look_at"`). Notebook 00 checks each one against the
# > checkpoint's config; `sparsepose_lite/checkpoints/MODEL_CARD.md` says how it was trained.
#
# Everything comes from the installed package; about a minute on a CPU.

# %%
import json
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from sparsepose_lite import viz
from sparsepose_lite.alignment import apply_similarity, umeyama
from sparsepose_lite.baselines.floors import sample_prior_cameras
from sparsepose_lite.cameras import camera_centers
from sparsepose_lite.data.dataset import collate, to_model_batch
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.figures import pair_errors_by_angle
from sparsepose_lite.metrics import aggregate_metrics, camera_metrics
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
# views spread over the whole orbit, the uniform protocol of the evaluation. Held out from
# training only: these sequences also served the research log's choices (there is no separate
# validation split).

# %%
model = load_model(shipped_checkpoint())
cfg = model.cfg
n_params = sum(p.numel() for p in model.parameters())
print(
    f"{n_params / 1e6:.2f} M parameters; input {cfg.image_size}x{cfg.image_size}, "
    f"encoder {cfg.encoder} ({cfg.encoder_input} input), {cfg.refine_steps} refinement steps "
    f"of {cfg.n_points} points, robust loss {cfg.robust_loss}, "
    f"initial translation {cfg.init_translation}"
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

# %% [markdown]
# The refiner samples random 3D points around the object, so `predict_poses` takes a `seed`: the
# same seed gives the same poses. Another seed gives the same initial estimate and a slightly
# different refinement, and how little it moves says how little this refiner does.

# %%
images0, K0 = batch["images"][0], batch["K"][0]
runs = [predict_poses(model, images0, K0, seed=s, return_steps=True) for s in (0, 0, 1)]
assert torch.equal(runs[0]["R"], runs[1]["R"])  # same seed, same poses
assert torch.equal(runs[0]["R_steps"][0], runs[2]["R_steps"][0])  # init: no random points
moved = torch.rad2deg(geodesic_angle(runs[0]["R"], runs[2]["R"]))
print(f"another seed moves the refined rotations by {float(moved.max()):.2f}° at most")
assert 0 < float(moved.max()) < 5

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
    M, _ = all_reference_poses(
        model, batch["images"], batch["K"], batch["mask"], torch.Generator().manual_seed(3)
    )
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
ax.scatter(pred_deg, err_deg, s=3, alpha=0.4, label="one (reference, view) estimate")
ax.axhline(15, color="k", lw=0.8, ls="--", label="15° (RRA@15)")
ax.set_xlabel("predicted relative rotation (deg)")
ax.set_ylabel("error (deg)")
ax.set_title("error against the predicted angle", fontsize=10)
ax.legend(fontsize=8, loc="upper left")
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
with torch.no_grad():  # the same reference passes as M of section 3 (the same generator seed)
    sync = synchronised_poses(
        model, batch["images"], batch["K"], batch["mask"], torch.Generator().manual_seed(3)
    )
assert torch.equal(sync["R_single"], M[:, 0])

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
# pass 0's offsets; only the rotations are synchronised). The package's full evaluation
# (`results/full`, 104 whole-orbit sequences per C; `docs/learnability.md` has more, on
# 40-frame windows too) shows how the gain depends on C: it grows with C, as more views give
# more paths between far views. It cannot create what no pass knows. Where every pass is wrong
# about a view, the synchronised answer is wrong too; at C = 3 there are only three passes and
# few paths, and synchronisation gains nothing: there it *loses* a little.

# %%
assert res["sync_rra@15"] > res["one_rra@15"]
full = json.loads(Path("../results/full/eval/summary.json").read_text())["results"]
gain = {}
for C in sorted(full["sparsepose"], key=int):
    one, both = (100 * full[m][C]["mean"]["rra@15"] for m in ("sparsepose", "sparsepose-sync"))
    gain[int(C)] = both - one
    print(f"C = {C}: RRA@15 one pass {one:4.1f} %, synchronised {both:4.1f} % ({both - one:+.1f})")
assert gain[3] < 0 < gain[max(gain)] and gain[max(gain)] > gain[3] + 5  # a loss at C = 3 only
assert all(g > 0 for C, g in gain.items() if C > 3)

# %% [markdown]
# ## 6. Wrong how: the axis or the angle?
#
# On an orbit every camera turns about the world's up direction, so a relative rotation is,
# up to small elevation changes, a turn about the up axis seen from the reference camera. Any
# rotation splits into an axis and an angle, so an estimate can be wrong in either. Point both
# axes up (`rotation_axes`), so that the direction of the turn moves into the *sign* of the
# angle (`signed_yaw`: positive for a turn about the camera's up direction, `-y` in OpenCV).
# Then compare the two parts separately, for the 1152 pass estimates `M` of section 3, by the
# true angle. Two tests, for every estimate:
#
# * each part on its own: the angle between the two axes, and the difference of the two signed
#   angles;
# * each part *corrected*: rebuild the estimate with the true signed angle about its own axis
#   (only the axis left wrong), or with its own signed angle about the true axis (only the
#   angle left wrong), and measure the error that remains. If all of the error sits in the
#   angle, correcting the angle removes it and correcting the axis changes nothing.

# %%
true_deg = torch.rad2deg(geodesic_angle(M_true, torch.eye(3)))[off]
axes_pred, axes_true = rotation_axes(M)[off], rotation_axes(M_true)[off]
yaw_pred, yaw_true = signed_yaw(M)[off], signed_yaw(M_true)[off]
axis_err = torch.rad2deg(torch.arccos((axes_pred * axes_true).sum(-1).clamp(-1, 1)))
yaw_err = torch.rad2deg(yaw_pred - yaw_true)
yaw_err = (yaw_err + 180) % 360 - 180  # wrapped to (-180, 180]
wrong_way = torch.sign(yaw_pred) != torch.sign(yaw_true)
full_err = torch.rad2deg(geodesic_angle(M, M_true))[off]
only_axis_wrong = torch.rad2deg(
    geodesic_angle(axis_angle_to_matrix(axes_pred * yaw_true[:, None]), M_true[off])
)
only_angle_wrong = torch.rad2deg(
    geodesic_angle(axis_angle_to_matrix(axes_true * yaw_pred[:, None]), M_true[off])
)
# the `random` floor on the same pairs: 9 cameras per sequence from the world's camera prior
R_floor = torch.stack([sample_prior_cameras(9, seed=b)[0] for b in range(16)]).to(M.dtype)
M_floor = R_floor[:, None, :] @ R_floor[:, :, None].transpose(-1, -2)
floor_cos = (rotation_axes(M_floor)[off] * axes_true).sum(-1).clamp(-1, 1)
floor_axis_err = torch.rad2deg(torch.arccos(floor_cos))
parts = {}
for lo, hi in ((0, 40), (40, 90), (90, 180.01)):
    sel = (true_deg >= lo) & (true_deg < hi)
    parts[lo] = {
        "axis within 20°": float((axis_err[sel] < 20).float().mean()),
        "floor: axis within 20°": float((floor_axis_err[sel] < 20).float().mean()),
        "axis error, 90th percentile": float(axis_err[sel].quantile(0.9)),
        "signed angle within 15°": float((yaw_err[sel].abs() < 15).float().mean()),
        "wrong way": float(wrong_way[sel].float().mean()),
        "within 15° as predicted": float((full_err[sel] < 15).float().mean()),
        "angle corrected": float((only_axis_wrong[sel] < 15).float().mean()),
        "axis corrected": float((only_angle_wrong[sel] < 15).float().mean()),
    }
    p = parts[lo]
    print(
        f"true {lo:3d}-{hi:3.0f}°: axis within 20° {100 * p['axis within 20°']:5.1f} % "
        f"(90th percentile {p['axis error, 90th percentile']:4.1f}°; the random floor "
        f"{100 * p['floor: axis within 20°']:5.1f} %), signed angle within 15° "
        f"{100 * p['signed angle within 15°']:5.1f} %, turns the wrong way "
        f"{100 * p['wrong way']:5.1f} %"
    )
    print(
        f"{'':14s}within 15°: as predicted {100 * p['within 15° as predicted']:5.1f} %, "
        f"angle corrected {100 * p['angle corrected']:5.1f} %, "
        f"axis corrected {100 * p['axis corrected']:5.1f} %"
    )

fig, axs = plt.subplots(1, 3, figsize=(12, 3.3))
axs[0].scatter(true_deg, axis_err, s=3, alpha=0.4, label="one estimate")
axs[0].axhline(20, color="k", lw=0.8, ls="--", label="20°")
axs[0].set_title("axis error (both axes pointed up)", fontsize=10)
axs[1].scatter(true_deg, yaw_err, s=3, alpha=0.4, label="one estimate")
for sign in (1, -1):
    axs[1].axhline(sign * 15, color="k", lw=0.8, ls="--", label="±15°" if sign > 0 else None)
axs[1].set_title("signed-angle error", fontsize=10)
for ax in axs[:2]:
    ax.set_xlabel("true relative rotation (deg)")
    ax.set_ylabel("error (deg)")
    ax.legend(fontsize=8, loc="upper left")
labels = ["0-40°", "40-90°", "90-180°"]
x = np.arange(3)
for k, key in enumerate(("within 15° as predicted", "angle corrected", "axis corrected")):
    axs[2].bar(x + 0.27 * (k - 1), [100 * parts[lo][key] for lo in parts], width=0.27, label=key)
axs[2].set_xticks(x, labels)
axs[2].set_xlabel("true relative rotation")
axs[2].set_ylabel("estimates within 15° (%)")
axs[2].set_ylim(0, 135)  # room for the legend above the bars
axs[2].set_yticks([0, 20, 40, 60, 80, 100])
axs[2].set_title("with one part corrected", fontsize=10)
axs[2].legend(fontsize=8, loc="upper right")
fig.tight_layout()
plt.show()

# %% [markdown]
# Past 40° the model has the axis within 20° of the truth on nine estimates in ten or more,
# at every angle. That is less than it seems: on an orbit every relative rotation is nearly a
# turn about the up direction, so the `random` floor, cameras drawn from the world's prior
# without a look at the images, already has the axis within 20° on most pairs (printed beside
# the model's). The model's axis is better than the floor's, but it is the easy part. Nearly
# all of its error is in one number, the signed angle about that axis: spread over tens of
# degrees, and often of the wrong sign (a turn to the left read as one to the right).
# Correcting that one number puts most estimates within 15°; correcting the axis instead
# leaves them almost as wrong as they were. Not quite *all* the error, though: past 90° an
# axis a few degrees off still moves a large rotation by more than 15° for about a quarter of
# the estimates. So the wide-baseline problem here is nearly a 1-D one. The
# research log (`docs/learnability.md`, on the axis and the angle) tries a classification
# head over that angle: it reads medium angles better and far ones worse. The evidence for a
# precise far angle has to come from the features.

# %%
for lo in (40, 90):
    p = parts[lo]
    assert p["axis within 20°"] > 0.9  # the axis: right, past 40 degrees as well
    assert 0.5 < p["floor: axis within 20°"] < p["axis within 20°"]  # better than the floor's
    assert p["angle corrected"] > 2 * p["within 15° as predicted"]  # the angle: the error
    assert p["axis corrected"] < p["within 15° as predicted"] + 0.15  # the axis: little of it
assert parts[90]["signed angle within 15°"] < 0.5 * parts[90]["axis within 20°"]
assert 0.15 < 1 - parts[90]["angle corrected"] < 0.35  # about a quarter left by the axis

# %% [markdown]
# ## Summary
#
# * The shipped checkpoint predicts canonical poses for C images with known K
#   (`predict_poses`). It is accurate on short arcs and far from the paper on the whole orbit.
# * The model is more often right about relative rotations it predicts as short.
# * Past 40° its relative rotations turn about the right axis, by the wrong amount and often
#   the wrong way: nearly all of the wide-baseline error is in one number, the signed angle.
# * Running it once per reference view measures every relative rotation from both ends.
#   Synchronising those measurements, with a short-edge prior and robust weights, gives one
#   consistent set of rotations and more accuracy on wide baselines, with no training and at C
#   times the cost.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** Turn off the prior (`prior_deg=0`) and, separately, the robust weight
# (`sigma_deg=0`) in `synchronise_rotations(M, batch["mask"], ...)`. Store the mean RRA@15
# over the 16 sequences of section 3 in a dict `ablation = {"no prior": ...,
# "no robust weight": ...}` (RRA depends on the rotations alone: `camera_metrics` takes any
# translations, e.g. `sync["t"]`). Which ingredient matters more here?

# %%
ablation = None  # your result here
ablation = reference_solution("07", "ablation", ablation, M=M, batch=batch, sync=sync)


def check_exercise_1(values):
    for name, kw in (("no prior", dict(prior_deg=0)), ("no robust weight", dict(sigma_deg=0))):
        # the package's whole procedure, from the same reference passes (same generator seed)
        with torch.no_grad():
            s = synchronised_poses(
                model,
                batch["images"],
                batch["K"],
                batch["mask"],
                torch.Generator().manual_seed(3),
                **kw,
            )
        # RRA@15 from the pairs' errors, sequence by sequence
        per_sequence = [
            float(
                (pair_errors_by_angle(s["R"][b].double(), batch["R"][b].double())[1] < 15)
                .double()
                .mean()
            )
            for b in range(16)
        ]
        assert math.isclose(float(values[name]), float(np.mean(per_sequence)), abs_tol=1e-6), name
    print("exercise 1: correct")


if ablation is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(ablation)

# %% [markdown]
# **2.** The gain should grow with the number of views. Score `one_pass_and_synchronised` at
# C = 3 and C = 9 on 8 new whole-orbit sequences each, one per test category
# (`heldout_metrics` with `sequences=1`, `seed=11`; its keys `"sync_rra@15/C=3"`, ...) and
# store in `gain_by_C` the synchronised RRA@15 minus the one-pass RRA@15, `{3: ..., 9: ...}`.
# Does it grow? (Eight sequences are few: run it with `sequences=4` too, if you have the
# minutes.)

# %%
gain_by_C = None  # your result here
gain_by_C = reference_solution(
    "07",
    "gain_by_C",
    gain_by_C,
    heldout_metrics=heldout_metrics,
    pose_sets=one_pass_and_synchronised,
    image_size=cfg.image_size,
)


def check_exercise_2(values):
    for C in (3, 9):
        # the same sequences and random points as heldout_metrics, scored by hand: per
        # sequence, then per category, then over categories
        b, categories, _ = test_batch(C, sequences=1, seed=11)
        generator, scores = torch.Generator().manual_seed(1234 + C), {"one": [], "sync": []}
        for start in range(0, len(categories), 8):  # heldout_metrics' batches of 8 sequences
            part = {k: v[start : start + 8] for k, v in b.items()}
            with torch.no_grad():
                sets = one_pass_and_synchronised(part, generator)
            for name, (R, t) in sets.items():
                for i in range(len(R)):
                    m = camera_metrics(
                        R[i].double(), t[i].double(), part["R"][i].double(), part["t"][i].double()
                    )
                    scores[name].append({"category": categories[start + i], **m})
        mean = {k: aggregate_metrics(v)["mean"]["rra@15"] for k, v in scores.items()}
        assert math.isclose(float(values[C]), mean["sync"] - mean["one"], abs_tol=1e-6), C
    print("exercise 2: correct")


if gain_by_C is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(gain_by_C)
