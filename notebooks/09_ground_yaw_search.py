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
# # 09 · The ground yaw search: wide-baseline poses from the ground each view sees
#
# Notebook 03 showed the paper's initial estimate, a regression from global features, failing
# as the views spread: it predicts turns no wider than it was trained on. From notebook 06 on,
# the package's best method is another first stage, the **ground yaw search**, and
# SparsePose's refiner (notebook 04) may start from its poses. This notebook builds the search
# from the package's pieces, on views of the synthetic world, and measures what each of its
# assumptions is worth.
#
# **What you will learn**
#
# 1. The polar warp: each view's ground resampled on a polar grid about the object's foot, in
#    a frame that turns with the camera, so that two views' grids differ by a circular shift,
#    their relative yaw.
# 2. The circular NCC of two warps over every yaw at once, and why its peak is the yaw.
# 3. Why the grid's centre is searched too (the centre offsets).
# 4. Joint inference over every view's yaw, against reading each pair on its own.
# 5. The view head: the up direction, the foot and the object mask read from one frame, and
#    why these labels are free in a synthetic world.
# 6. Each prior switched off in turn (the offsets, gravity, the ground plane, the mask), and
#    what it costs, measured live.
# 7. What breaks without a ground, and the agreement score that warns about it.
#
# > **Departures from the paper.** The whole of this notebook is one: **SparsePose has no
# > search stage.** The paper regresses the initial poses from global image features
# > (`T_init`, notebook 03) and refines them (notebook 04). The search replaces that first
# > stage with a hand-made one, on two assumptions that hold in this project's synthetic
# > world, not in every photo set: a textured **ground plane** under an object-centred
# > capture, and **gravity** (each view's up direction, from one frame). Its only weights are
# > those of a small CNN, the view head, trained on free labels of the world. The project's
# > research log (`docs/learnability.md`, section 17) measured it; this notebook remeasures its
# > main claims on a few sequences.
#
# Everything comes from the installed package; under two minutes on a 2-core CPU.

# %%
import math
import time

import matplotlib.pyplot as plt
import numpy as np
import torch

from sparsepose_lite.cameras import project
from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.evaluation.heldout import search_pose_sets
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.model import PosePipeline, load_model, shipped_checkpoint
from sparsepose_lite.search import GroundYawSearch
from sparsepose_lite.search.joint import (
    SET_AGREEMENT_FLOOR,
    VIEW_AGREEMENT_FLOOR,
    joint_yaw_bins,
    total_score,
    view_agreement,
)
from sparsepose_lite.search.polar import (
    camera_yaw,
    ground_frames,
    polar_ground_points,
    sample_polar,
)
from sparsepose_lite.search.scores import circular_ncc
from sparsepose_lite.search.view_head import view_targets
from sparsepose_lite.train.view_head import view_head_metrics
from sparsepose_lite.world import TEST_CATEGORIES, make_sequence, sample_orbit

torch.set_num_threads(2)
torch.manual_seed(0)
plt.rcParams["figure.dpi"] = 80
notebook_start = time.perf_counter()

model = load_model(shipped_checkpoint()).eval()
search = model.search  # the GroundYawSearch stage: the view head and the settings
cfg = search.cfg
print(cfg)
deg_per_bin = 360 / cfg.n_angles
assert model.search is not None and deg_per_bin == 2.0

# %% [markdown]
# ## 1. The polar warp of the ground
#
# Take four views of one sequence of a held-out category (no part of the model saw it),
# rendered as full 64-pixel frames. For now use the *true* geometry of each view, read from
# the world: the up direction in camera coordinates (the third column of `R`, gravity), and
# the object's **foot**, the point of the ground plane under the object's centre, in camera
# coordinates (`view_targets`, the labels the view head is trained on, section 5).

# %%
seq = make_sequence(TEST_CATEGORIES[2], 1002, n_frames=100, image_size=64)
frames = [0, 22, 47, 71]
views = seq.render(frames)
images, K, R_true, t_true = views["rgb"], views["K"], views["R"], views["t"]
truth = view_targets(K, R_true, t_true, seq.scene.surroundings.ground_z)
yaw_true = torch.rad2deg(camera_yaw(R_true.double()))  # each camera's yaw, degrees
print(f"{seq.category}, frames {frames}")
print("true yaw of each view (deg):", [round(float(y), 1) for y in yaw_true])


def rel_yaw(yaw_deg, a, b):
    """The yaw of view b minus view a, in [0, 360) degrees."""
    return float((yaw_deg[b] - yaw_deg[a]) % 360)


print(f"views 0 and 2: the true relative yaw is {rel_yaw(yaw_true, 0, 2):.1f}°")

# %% [markdown]
# A view's **ground frame** has its `z` axis up and its `x` axis the horizontal direction
# towards the camera, so it turns with the camera about the vertical (`ground_frames`). Lay a
# polar grid on the ground in that frame, about the foot: 24 rings from 0.45 to 2.0 world units
# (the objects are about 1 unit large) and 180 angles, 2° apart (`polar_ground_points`). Project
# every grid point into the image and read the gray level there (`sample_polar`); a sample
# is *invalid* where it falls outside the image, behind the camera, or on the object (it hides
# the ground behind it; here the true mask marks it).
#
# A world point at azimuth `ψ` about the foot lies at polar angle `ψ - yaw` in a view's grid.
# So two views' grids show the same ground, shifted along the angle axis by their relative yaw.

# %%
lo, hi, n_rings = cfg.radii
radii = torch.linspace(lo, hi, int(n_rings), dtype=torch.float64)
gray = images.mean(1, keepdim=True)  # (C, 1, 64, 64)


def polar_warps(up, foot, object_prob):
    """Every view's polar warp ``(C, NR, NA)`` and its validity, about ``foot``."""
    points = polar_ground_points(ground_frames(up.double()), foot.double(), radii, cfg.n_angles)
    return sample_polar(gray, K, points, object_prob, cfg.object_threshold)


warp, valid = polar_warps(truth["up"], truth["foot"], views["mask"].float())
print("warps", tuple(warp.shape), "valid share per view:", valid.mean((1, 2)).round(decimals=2))
grid_pts = polar_ground_points(
    ground_frames(truth["up"].double()), truth["foot"].double(), radii, cfg.n_angles
)

# %%
a, b = 0, 2  # a wide pair
shift_true = rel_yaw(yaw_true, a, b) / deg_per_bin  # in bins
fig, axs = plt.subplots(2, 3, figsize=(11, 6), gridspec_kw={"width_ratios": [1, 2.2, 2.2]})
for row, v in enumerate((a, b)):
    ax = axs[row, 0]
    ax.imshow(images[v].permute(1, 2, 0))
    uv = grid_pts[v, ::4, ::6].reshape(-1, 3)  # every 4th ring, every 6th angle
    uvw = uv @ K[v].double().T
    ax.scatter(uvw[:, 0] / uvw[:, 2], uvw[:, 1] / uvw[:, 2], s=1, c="C1")
    ax.set_xlim(-0.5, 63.5)
    ax.set_ylim(63.5, -0.5)
    ax.set_title(f"view {v} and its polar grid", fontsize=9)
    ax.axis("off")
    shown = np.where(valid[v] > 0, warp[v], np.nan)
    axs[row, 1].imshow(shown, aspect="auto", cmap="gray", origin="lower",
                       extent=(0, 360, lo, hi))  # fmt: skip
    axs[row, 1].set_title(f"view {v}'s warp (NaN: invalid)", fontsize=9)
    axs[row, 1].set_ylabel("radius")
# the right column: view a's warp shifted by the true yaw, and view b's, where both are valid
shifted_warp = torch.roll(warp[a], -round(shift_true), dims=-1)  # shifted[k] = warp_a[k + s]
both = (torch.roll(valid[a], -round(shift_true), dims=-1) > 0) & (valid[b] > 0)
for row, (img, label) in enumerate(((shifted_warp, f"view {a}'s warp shifted by the true yaw"),
                                    (warp[b], f"view {b}'s warp"))):  # fmt: skip
    axs[row, 2].imshow(np.where(both, img, np.nan), aspect="auto", cmap="gray", origin="lower",
                       extent=(0, 360, lo, hi))  # fmt: skip
    axs[row, 2].set_title(f"{label}, where both see the ground", fontsize=8)
for ax in axs[:, 1:].ravel():
    ax.set_xlabel("polar angle (deg)")
fig.tight_layout()
plt.show()

# %% [markdown]
# Each view sees the near rings all round and the far rings only in front of the camera; the
# gaps are where the object hides the ground. Shifted by the true yaw, view 0's warp and view
# 2's show the same texture wherever both views see the ground (the right column).

# %% [markdown]
# ## 2. The circular NCC over every yaw
#
# To find the shift without knowing it, score every shift `s` at once: the normalised
# cross-correlation of the two warps over the samples valid in both, `score[s] = NCC(A[:, k +
# s], B[:, k])` (`circular_ncc`). Each of its sums (the overlap, the two sums, the two sums of
# squares, the cross term) is a circular correlation along the angle axis, so FFTs give all 180
# shifts in one pass. NCC ignores a change of brightness and contrast between the views.

# %%
curve = circular_ncc(warp[a], valid[a], warp[b], valid[b])
yaws = np.arange(cfg.n_angles) * deg_per_bin
found_deg = float(curve.argmax()) * deg_per_bin
err = (found_deg - rel_yaw(yaw_true, a, b) + 180) % 360 - 180
fig, ax = plt.subplots(figsize=(7, 2.8))
ax.plot(yaws, curve, lw=1)
ax.axvline(rel_yaw(yaw_true, a, b), color="C3", ls="--", label="true relative yaw")
ax.set_xlabel(f"yaw hypothesis: yaw of view {b} minus view {a} (deg)")
ax.set_ylabel("NCC")
ax.legend(fontsize=8)
fig.tight_layout()
plt.show()
print(f"views {a} and {b}, {rel_yaw(yaw_true, a, b):.0f}° apart: the peak is at {found_deg:.0f}° "
      f"(NCC {float(curve.max()):.2f}), an error of {err:+.1f}°")  # fmt: skip
assert abs(err) <= 4  # within two bins of the truth

# %% [markdown]
# One clear peak, at the true yaw to within the 2° bins, from two views far enough apart
# (printed above) that they share little of the object's appearance. With the true geometry,
# the same holds for every pair of these four views:

# %%
true_errors = {}
for i in range(4):
    for j in range(i + 1, 4):
        s = circular_ncc(warp[i], valid[i], warp[j], valid[j])
        e = (float(s.argmax()) * deg_per_bin - rel_yaw(yaw_true, i, j) + 180) % 360 - 180
        true_errors[(i, j)] = e
print({f"{i}-{j}": round(e, 1) for (i, j), e in true_errors.items()})
assert max(abs(e) for e in true_errors.values()) <= 4

# %% [markdown]
# ## 3. The centre offsets
#
# In use, the geometry is not known: it is predicted from each frame (section 5), and the
# predicted foot is off by centimetres to tenths of a unit. A centre that is off by `d` turns a
# ring of radius `r` by up to `d / r` radians: at the inner rings, more than a bin. But any
# common ground point will do as the centre. So the search lays view b's grid at a 7 × 7 grid
# of offsets around its centre, 0.04 units apart (`SearchConfig.offsets = 3`,
# `offset_step = 0.04`), and keeps each shift's best (`pairwise_yaw_scores`).
#
# The stage's `forward` runs every step: the view head, the warps at every offset, the scores
# of every ordered pair. To see the offsets' effect, run it with and without, on 16 sequences
# of the held-out categories, five frames of each drawn at random (C = 5, 320 ordered pairs),
# and count the pairs whose best shift is within 10° of the truth.


# %%
def stage_like(changes, stage=GroundYawSearch):
    """A search stage of class ``stage`` with the shipped head and ``changes`` to its config."""
    s = stage(cfg.replace(**changes))
    s.load_state_dict(search.state_dict())
    return s.eval()


no_offsets = stage_like({"offsets": 0})
test_views, test_categories = [], []
for i in range(16):  # two sequences of each held-out category, 5 frames drawn at random
    category = TEST_CATEGORIES[i % len(TEST_CATEGORIES)]
    other = make_sequence(category, 1000 + i, n_frames=100, image_size=64)
    drawn = torch.randperm(100, generator=torch.Generator().manual_seed(i))[:5]
    test_views.append(other.render(drawn))
    test_categories.append(category)


def pair_errors(T, yaw_deg):
    """Degrees between each ordered pair's best shift ``T[a, b].argmax()`` and the truth."""
    C = T.shape[0]
    best = T.argmax(-1).double() * deg_per_bin
    true = (yaw_deg[None, :] - yaw_deg[:, None]) % 360
    e = ((best - true + 180) % 360 - 180).abs()
    return e[~torch.eye(C, dtype=torch.bool)]


found, pairs_ok = {}, {}
for name, stage in (("no offsets", no_offsets), ("7 x 7 offsets", search)):
    found[name] = [stage(v["rgb"], v["K"]) for v in test_views]
    errs = torch.cat([pair_errors(f["scores"], torch.rad2deg(camera_yaw(v["R"].double())))
                      for f, v in zip(found[name], test_views, strict=True)])  # fmt: skip
    pairs_ok[name] = float((errs < 10).double().mean())
    print(f"{name:>14s}: pairs within 10° of the truth {100 * pairs_ok[name]:.0f} % "
          f"(of {errs.numel()} ordered pairs)")  # fmt: skip
assert pairs_ok["7 x 7 offsets"] > pairs_ok["no offsets"]

# %% [markdown]
# The offsets buy back a good share of the pairs that the error of the predicted foot had
# cost (the two shares above).

# %% [markdown]
# ## 4. Joint inference over every view's yaw
#
# A pair's best shift is one noisy measurement: a repeated texture, or little ground in common,
# can put a false peak above the true one. With C views there are C(C - 1) ordered pairs but
# only C - 1 unknown yaws (view 0's is 0), so the pairs can outvote each other. The scores
# become log-probabilities, `L = log_softmax(T / temperature)` (the temperature, 0.05, makes an
# NCC difference of 0.05 one nat), and the yaws `θ` maximise
#
# $$\sum_{a \ne b} L[a, b, (\theta_b - \theta_a) \bmod 180]$$
#
# over all `180^(C-1)` configurations (`joint_yaw_bins`: a greedy start from every root, then
# coordinate ascent, sweeping each view to its best bin given the others).
#
# Compare it with the simplest reading of the same scores: each view's yaw from its own pair
# with view 0, `T[0, j].argmax()`.


# %%
def yaw_errors(bins, yaw_deg):
    """Each non-reference view's yaw error in degrees, bins relative to view 0."""
    true = (yaw_deg - yaw_deg[0]) % 360
    return ((bins.double() * deg_per_bin - true + 180) % 360 - 180).abs()[1:]


readings = {"pairwise (from view 0)": [], "joint": []}
for f, v in zip(found["7 x 7 offsets"], test_views, strict=True):
    yaw_deg = torch.rad2deg(camera_yaw(v["R"].double()))
    pairwise = f["scores"][0].argmax(-1)
    pairwise[0] = 0
    readings["pairwise (from view 0)"].append(yaw_errors(pairwise, yaw_deg))
    readings["joint"].append(yaw_errors(f["yaw_bins"], yaw_deg))
    L = torch.log_softmax(f["scores"] / cfg.temperature, dim=-1)
    assert total_score(L, f["yaw_bins"]) >= total_score(L, pairwise) - 1e-6
share_ok = {}
for name, errs in readings.items():
    errs = torch.cat(errs)
    share_ok[name] = float((errs < 15).double().mean())
    print(f"{name:>23s}: views within 15° of the truth {100 * share_ok[name]:.1f} % "
          f"(of {errs.numel()}); median error {float(errs.median()):.1f}°")  # fmt: skip
pw_ok = torch.cat(readings["pairwise (from view 0)"]) < 15
joint_ok = torch.cat(readings["joint"]) < 15
fixed, broken = int((joint_ok & ~pw_ok).sum()), int((pw_ok & ~joint_ok).sum())
print(f"the joint inference puts right {fixed} views that view 0's pair had wrong, "
      f"and puts wrong {broken} that it had right")  # fmt: skip
assert share_ok["joint"] >= share_ok["pairwise (from view 0)"] and fixed > broken

# %% [markdown]
# The joint objective of the yaws found is never below that of the pairwise reading (the
# assert in the loop). Most views are placed the same way by both; where they differ, the
# pairs through the other views correct more of view 0's mistakes than they introduce (the
# counts above). It is a small gain on a sample this size: the research log measured joint
# inference against a stronger rival, robust averaging of every pair's best shift, and found
# a gain of a few points, largest where the scores are noisiest (section 17 (e), (k)).
#
# Here is the sequence where the joint inference corrected view 0's pairs the most: each panel
# a pair's NCC curve, with the truth and the yaw the joint inference chose.

# %%
gain = [float(p.max() - j.max()) for p, j in zip(readings["pairwise (from view 0)"],
                                                 readings["joint"], strict=True)]  # fmt: skip
k = int(np.argmax(gain))
f, v = found["7 x 7 offsets"][k], test_views[k]
yaw_deg = torch.rad2deg(camera_yaw(v["R"].double()))
fig, axs = plt.subplots(1, 4, figsize=(12, 2.6), sharey=True)
for ax, j in zip(axs, (1, 2, 3, 4), strict=True):
    ax.plot(yaws, f["scores"][0, j], lw=1, label="NCC")
    ax.axvline(rel_yaw(yaw_deg, 0, j), color="C3", ls="--", label="truth")
    ax.axvline(float(f["yaw_bins"][j]) * deg_per_bin, color="C2", ls=":", lw=2, label="joint")
    ax.set_xlabel(f"yaw of view {j} minus view 0 (deg)", fontsize=8)
axs[0].set_ylabel("NCC")
axs[0].legend(fontsize=7)
fig.suptitle(f"{test_categories[k]}: the pairs (0, j)", fontsize=9)
fig.tight_layout()
plt.show()
print("yaw errors (deg), pairwise:", readings["pairwise (from view 0)"][k].round().tolist(),
      " joint:", readings["joint"][k].round().tolist())  # fmt: skip

# %% [markdown]
# ## 5. The view head and its free labels
#
# Everything so far needed, for each view alone: the up direction, the foot (its pixel and its
# depth) and the object's mask. The package's `ViewGeometryHead` is a small CNN that reads them
# from one full frame and its focal length. In a synthetic world these labels cost nothing: the
# renderer knows each camera's rotation (so its up direction), where the object stands (so the
# foot) and which pixels show it (the mask). `sparsepose-lite train --stage view-head` trains
# it on the training categories; here it reads a frame of a held-out one.

# %%
v = 1
with torch.no_grad():
    head_out = search.head(images[v : v + 1], K[v : v + 1, 0, 0])
pred_mask = head_out["mask_logits"][0] > 0
true_mask = views["mask"][v, 0]
iou = float((pred_mask & true_mask).sum() / (pred_mask | true_mask).sum())
up_err = math.degrees(math.acos(float((head_out["up"][0] * truth["up"][v]).sum().clamp(-1, 1))))
foot_err = float((head_out["foot_px"][0] - truth["foot_px"][v]).norm())
depth_err = math.exp(abs(float(head_out["log_depth"][0] - truth["log_depth"][v]))) - 1
print(f"up direction off by {up_err:.1f}°, foot by {foot_err:.1f} px, "
      f"depth by {100 * depth_err:.1f} %, mask IoU {iou:.2f}")  # fmt: skip

with torch.no_grad():
    geo = search.view_geometry(images[v : v + 1], K[v : v + 1])  # foot in camera coordinates
fig, axs = plt.subplots(1, 3, figsize=(9, 3.2))
axs[0].imshow(images[v].permute(1, 2, 0))
for name, up, foot, colour in (("true", truth["up"][v], truth["foot"][v], "C2"),
                               ("predicted", geo["up"][0], geo["foot"][0], "C1")):  # fmt: skip
    line = torch.stack([foot.double(), foot.double() + 0.6 * up.double()])  # a 0.6-unit post
    uv, _ = project(line, K[v].double(), torch.eye(3, dtype=torch.float64),
                    torch.zeros(3, dtype=torch.float64))  # fmt: skip
    axs[0].plot(uv[:, 0], uv[:, 1], "-", color=colour, lw=2, label=f"{name} up, from the foot")
    axs[0].plot(uv[0, 0], uv[0, 1], "o", color=colour, ms=5)
axs[0].legend(fontsize=7, loc="lower left")
axs[0].set_title("up and foot", fontsize=9)
axs[1].imshow(true_mask, cmap="gray")
axs[1].set_title("true mask", fontsize=9)
axs[2].imshow(pred_mask, cmap="gray")
axs[2].set_title(f"predicted mask (IoU {iou:.2f})", fontsize=9)
for ax in axs:
    ax.axis("off")
fig.tight_layout()
plt.show()

# %% [markdown]
# One frame is one draw. The package's `view_head_metrics` gives the medians over two frames
# each of new held-out sequences (here 16; the log used 64):

# %%
head_medians = view_head_metrics(search.head, sequences=16)
print({k: round(val, 3) for k, val in head_medians.items()})
assert head_medians["up_deg"] < 6 and head_medians["mask_iou"] > 0.5

# %% [markdown]
# ## 6. Each prior switched off
#
# The search rests on four choices. Switch each off in turn, keep everything else, and score
# the poses on the held-out sequences with the package's scorer (`heldout_metrics` on full
# frames, one sequence per held-out category, C = 3, 5 and 9):
#
# * **no centre offsets**: `offsets = 0` (section 3);
# * **no gravity from the view head**: every view gets one fixed up direction, the mean of the
#   world's cameras' up directions (computed below from 20 training orbits): the best constant;
# * **no ground plane**: the same polar grid, laid on a plane through the foot that *faces the
#   camera* instead of lying on the ground; it no longer turns with the camera about the
#   vertical, so a yaw is no longer a shift;
# * **no object mask**: `object_threshold = 2.0`, so no sample is left out for showing the
#   object.
#
# The two that change a step, not a setting, override the stage's `view_geometry` (what the
# head predicts) or `grid_frames` (the plane the grid lies in).

# %%
orbit_ups = torch.cat([sample_orbit(s, 100, 64).R[:, :, 2] for s in range(20)])
mean_up = torch.nn.functional.normalize(orbit_ups.double().mean(0), dim=0)
spread = torch.rad2deg(torch.arccos((orbit_ups.double() @ mean_up).clamp(-1, 1)))
print(f"the mean up direction: {mean_up.numpy().round(3)}; the cameras' own are "
      f"{float(spread.median()):.1f}° from it (median)")  # fmt: skip


class FixedGravity(GroundYawSearch):
    """The search with one up direction, ``mean_up``, for every view."""

    def view_geometry(self, images, K):
        geo = super().view_geometry(images, K)
        geo["up"] = mean_up.expand_as(geo["up"]).clone()
        return geo


class FacingPlane(GroundYawSearch):
    """The search with the grid on a plane through the foot, facing the camera."""

    def grid_frames(self, up, foot):
        normal = torch.nn.functional.normalize(-foot, dim=-1)  # towards the camera
        right = torch.zeros_like(foot)
        right[..., 0] = 1.0  # the image's x axis, made perpendicular to the normal
        x = torch.nn.functional.normalize(right - (right * normal).sum(-1, keepdim=True) * normal,
                                          dim=-1)  # fmt: skip
        return torch.stack([x, torch.linalg.cross(normal, x, dim=-1), normal], -1)


variants = {
    "search (as shipped)": stage_like({}),
    "no centre offsets": stage_like({"offsets": 0}),
    "gravity: the mean up direction": stage_like({}, FixedGravity),
    "no ground plane: a plane facing the camera": stage_like({}, FacingPlane),
    "no object mask": stage_like({"object_threshold": 2.0}),
}
VIEWS, SEQUENCES = (3, 5, 9), 1  # the log's C; 1 sequence per held-out category (it: 8)
ablation = {}
t0 = time.perf_counter()
for name, stage in variants.items():
    pipeline = PosePipeline(model.paper, stage)
    sets = search_pose_sets(pipeline, refine=False)
    m = heldout_metrics(lambda batch, gen, s=sets: {"": s(batch, gen)["init"]}, views=VIEWS,
                        sequences=SEQUENCES, image_size=64, full_frames=True)  # fmt: skip
    ablation[name] = m
    print(f"{name:>44s}: RRA@15 {100 * m['rra@15']:5.1f} %  RRA@30 {100 * m['rra@30']:5.1f} %  "
          f"CC@0.2 {100 * m['cc@0.2']:5.1f} %")  # fmt: skip
print(f"{len(variants)} variants in {time.perf_counter() - t0:.0f} s")

# %% [markdown]
# The research log ran the same comparison on more sequences (8 per held-out category, C = 3,
# 5, 9; section 17 (k)), with the view head as it was before its fine-tuning on downsampled and
# photo-like renders (section 18 (d)). Its RRA@15, beside the live one:

# %%
log_rra15 = {  # docs/learnability.md, section 17 (k), the view head before section 18 (d)
    "search (as shipped)": 72.9,
    "no centre offsets": 56.5,
    "gravity: the mean up direction": 54.2,  # the log's constant: 22° down, no roll
    "no ground plane: a plane facing the camera": 27.5,
    "no object mask": 46.9,
}
n_pairs = SEQUENCES * len(TEST_CATEGORIES) * sum(c * (c - 1) // 2 for c in VIEWS)
shipped_live = 100 * ablation["search (as shipped)"]["rra@15"]
for name, m in ablation.items():
    live = 100 * m["rra@15"]
    print(f"{name:>44s}: live {live:5.1f}  log {log_rra15[name]:5.1f}  "
          f"cost live {live - shipped_live:+6.1f}, "
          f"log {log_rra15[name] - log_rra15['search (as shipped)']:+6.1f}")  # fmt: skip
# a proportion of p over n pairs has a standard error of about sqrt(p (1 - p) / n)
se = 100 * math.sqrt(0.25 / n_pairs)
print(f"live sample: {n_pairs} pairs, a standard error of at most {se:.1f} points")
assert abs(shipped_live - log_rra15["search (as shipped)"]) < 2 * se  # the same, within noise
for name in log_rra15:
    if name != "search (as shipped)":
        assert 100 * ablation[name]["rra@15"] < shipped_live, name  # every prior carries weight
worst = min(ablation, key=lambda k: ablation[k]["rra@15"])
assert worst == "no ground plane: a plane facing the camera"  # the ground matters most

# %% [markdown]
# Every prior carries weight, and the ground plane the most: without it the grid no longer turns
# with the camera, and the search has nothing to shift. The live numbers come from
# few pairs, so they wander by several points around the log's (its standard error is printed
# above); the order of the costs is what to take away.

# %% [markdown]
# ## 7. What breaks without a ground, and the score that warns
#
# The world can render the same objects and orbits on a **plain** background, one colour with
# no ground texture (`make_sequence(..., background="plain")`). The search still places every
# camera: the joint inference always returns some yaws. But nothing supports them. Its own
# measure of support is the **agreement** of each view: the mean NCC of its pairs at the yaws
# found (`view_agreement`); the stage returns it. Near 1, the view's ground matched the
# others'; near 0 or -1, it matched nothing (a shift whose common samples barely vary scores
# -1: a ground of one colour has no yaw). The package's `predict` warns below two floors
# measured in the log: a photo set whose mean is under `SET_AGREEMENT_FLOOR`, a photo under
# `VIEW_AGREEMENT_FLOOR`.

# %%
print(f"floors: a set {SET_AGREEMENT_FLOOR}, a view {VIEW_AGREEMENT_FLOOR}")
by_background = {}
for background in ("world", "plain"):
    rows = []
    for category in TEST_CATEGORIES:  # one sequence of each held-out category
        s = make_sequence(category, 2000, 100, 64, background=background)
        out = s.render(frames)
        f = search(out["rgb"], out["K"])
        assert torch.allclose(f["agreement"], view_agreement(f["scores"], f["yaw_bins"]))
        m = camera_metrics(f["R"], f["t"], out["R"].double(), out["t"].double())
        below = int((f["agreement"] < VIEW_AGREEMENT_FLOOR).sum())
        rows.append({"rra@15": m["rra@15"], "agreement": float(f["agreement"].mean()),
                     "views below": below})  # fmt: skip
    by_background[background] = rows
    print(f"{background:>5s}: RRA@15 per set {[round(100 * r['rra@15']) for r in rows]} %, "
          f"mean agreement {[round(r['agreement'], 2) for r in rows]}, "
          f"views below {VIEW_AGREEMENT_FLOOR}: {[r['views below'] for r in rows]}")  # fmt: skip
world_rra = np.mean([r["rra@15"] for r in by_background["world"]])
plain_rra = np.mean([r["rra@15"] for r in by_background["plain"]])
flagged = {k: sum(r["agreement"] < SET_AGREEMENT_FLOOR for r in rows)
           for k, rows in by_background.items()}  # fmt: skip
n_sets = len(TEST_CATEGORIES)
print(f"RRA@15: world {100 * world_rra:.0f} %, plain {100 * plain_rra:.0f} %; "
      f"sets below {SET_AGREEMENT_FLOOR}: world {flagged['world']} of {n_sets}, "
      f"plain {flagged['plain']} of {n_sets}")  # fmt: skip
assert plain_rra < world_rra / 2 and flagged["world"] <= 1 < flagged["plain"] < n_sets
# a world set below the floor is one the search got partly wrong
assert all(r["rra@15"] < 1 for r in by_background["world"] if r["agreement"] < SET_AGREEMENT_FLOOR)

# %% [markdown]
# Without a ground the search's poses are guesses, and the agreement drops with them. The set
# floor flags at most one of the world's sets, one the search got partly wrong, and most of the
# plain ones, not every one (the counts above): where the object's outline, left in at the
# mask's edges, matches across views, a set can keep a fair agreement. The log's larger sample
# (section 17 (m), 16 sequences, the view head before section 18 (d)) flagged none of the
# world's sets and 10 of the plain ones. The lesson is general: a method built on a
# prior should measure, on each input, whether the prior held. On real photos with no visible
# ground this search has nothing to match, and the paper's regression, or a feature matcher,
# is the better start.

# %%
print(f"notebook: {time.perf_counter() - notebook_start:.0f} s")

# %% [markdown]
# ## Summary
#
# * The search is a departure from the paper: it replaces the regressed initial estimate with
#   one found from the ground each view sees, and SparsePose's refiner may start from it.
# * Each view's ground, resampled on a polar grid about the object's foot in a frame that
#   turns with the camera, is the other views' ground circularly shifted by the relative yaw.
# * The circular NCC of two warps scores all 180 yaws at once with FFTs; with the true geometry
#   its peak is the true yaw.
# * The predicted foot is off, so the search also moves one grid's centre (7 × 7 offsets) and
#   keeps the best; joint inference over every view's yaw lets the pairs outvote a false peak.
# * The up direction, foot and mask come from one frame, from a small CNN trained on labels the
#   synthetic world gives for free.
# * Every prior carries weight, the ground plane the most. Without a ground the search fails,
#   and its agreement score says so on many such photo sets, not all.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** Write `ncc_at_shift(A, WA, B, WB, s)`: the masked NCC of one shift, directly, without
# FFTs: the samples where both `WA[:, k + s]` and `WB[:, k]` are 1 (indices mod NA), and the
# Pearson correlation of `A[:, k + s]` and `B[:, k]` over them. It must agree with
# `circular_ncc` at every shift (on warps whose weights are 0 or 1).

# %%
ncc_at_shift = None  # your function here
ncc_at_shift = reference_solution("09", "ncc_at_shift", ncc_at_shift)


def check_exercise_1(fn):
    fft_curve = circular_ncc(warp[0], valid[0], warp[1], valid[1])
    for s in (0, 17, 52, int(fft_curve.argmax()), 179):
        mine = float(fn(warp[0], valid[0], warp[1], valid[1], s))
        assert math.isclose(mine, float(fft_curve[s]), abs_tol=1e-4), (s, mine)
    print("exercise 1: correct")


if ncc_at_shift is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(ncc_at_shift)

# %% [markdown]
# **2.** Is coordinate ascent's answer the best one? For C = 3 the objective has only 180²
# configurations. Write `brute_force_bins(L)`: for log-scores `L (3, 3, NA)`, the yaw bins
# `(0, θ1, θ2)` that maximise `total_score` over all of them (vectorise: two nested loops of
# 180 in Python are slow). The check compares it with `joint_yaw_bins` on the first three
# views of every sequence of section 3.

# %%
brute_force_bins = None  # your function here
brute_force_bins = reference_solution("09", "brute_force_bins", brute_force_bins)


def check_exercise_2(fn):
    same = 0
    for v in test_views:
        f = search(v["rgb"][:3], v["K"][:3])
        L = torch.log_softmax(f["scores"] / cfg.temperature, dim=-1)
        best = fn(L)
        assert int(best[0]) == 0
        assert total_score(L, best) >= total_score(L, joint_yaw_bins(L)) - 1e-6
        same += bool(torch.equal(best.long(), joint_yaw_bins(L)))
    print(f"the brute force and coordinate ascent agree on {same} of {len(test_views)} sets")
    print("exercise 2: correct")


if brute_force_bins is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(brute_force_bins)

# %% [markdown]
# **3.** Which error in the up direction can the search bear? Write `tilt(up, degrees)`: the
# up directions `up (C, 3)` (camera coordinates) turned by `degrees` about the camera's `x`
# axis, a pitch error. The check builds section 1's warps with the true up tilted by 2, 4 and
# 8° (the true foot and mask kept) and prints the pairs' yaw errors. Why does a pitch error
# hurt the far rings most?

# %%
tilt = None  # your function here
tilt = reference_solution("09", "tilt", tilt)


def check_exercise_3(fn):
    for deg in (2.0, 4.0, 8.0):
        up0 = truth["up"].double()
        up = fn(up0, deg)
        assert torch.allclose(up.norm(dim=-1), up0.norm(dim=-1), atol=1e-9)
        assert torch.allclose(up[:, 0], up0[:, 0], atol=1e-9)  # a turn about x keeps x
        turn = torch.atan2(up[:, 2], up[:, 1]) - torch.atan2(up0[:, 2], up0[:, 1])
        assert torch.allclose(torch.rad2deg(turn).abs(), torch.full_like(turn, deg), atol=1e-6)
        w, ok = polar_warps(up, truth["foot"], views["mask"].float())
        errs = []
        for i in range(4):
            for j in range(i + 1, 4):
                s = circular_ncc(w[i], ok[i], w[j], ok[j])
                e = (float(s.argmax()) * deg_per_bin - rel_yaw(yaw_true, i, j) + 180) % 360 - 180
                errs.append(round(abs(e), 1))
        print(f"pitch off by {deg:.0f}°: the pairs' yaw errors {errs} (deg)")
    print("exercise 3: correct")


if tilt is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(tilt)
