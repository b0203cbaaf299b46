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
# # 06 · Evaluation and baselines
#
# How good is a set of predicted camera poses? This notebook computes the metrics of the
# paper and its peers by hand on a small example, checks them against the package, and then
# runs the reference points every result is reported beside: two *floors* that never look
# at the images, and two classical pipelines (COLMAP and OpenCV), which work on dense video
# and often fail to place cameras on the sparse, wide-baseline views SparsePose is made for.
#
# **What you will learn**
#
# 1. RRA@θ (relative rotation accuracy), by hand.
# 2. CC@τ (camera-centre accuracy after a similarity alignment), by hand, with Umeyama's method.
# 3. t@0.2 (the paper's translation accuracy in the canonical frame), by hand.
# 4. How failures (unregistered cameras) and the averaging over categories are counted.
# 5. The floors: what a method scores by knowing the camera prior and nothing else.
# 6. COLMAP and OpenCV on dense and on sparse views of one sequence, and what they score on the
#    whole test set, beside the shipped model.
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
from sparsepose_lite.baselines import PoseProblem, get_method
from sparsepose_lite.cameras import camera_centers, canonicalize
from sparsepose_lite.data.dataset import sample_frame_indices
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.metrics import aggregate_metrics, camera_center_errors, camera_metrics
from sparsepose_lite.rotations import axis_angle_to_matrix, geodesic_angle, random_rotations
from sparsepose_lite.world import make_sequence, sample_orbit

torch.set_num_threads(2)
plt.rcParams["figure.dpi"] = 80
plt.rcParams.update({"axes.labelsize": 9, "xtick.labelsize": 8, "ytick.labelsize": 8})
REPO = Path("..").resolve()  # the notebooks run from notebooks/ in the repository
gen = torch.Generator().manual_seed(0)

# %% [markdown]
# ## 1. A small example
#
# Five cameras of a synthetic orbit (every 20th frame) are the ground truth. The "prediction"
# is the same cameras written in *another world frame* (rotated, shifted, scaled: notebook 01
# showed that this must not matter), with a few degrees of rotation noise, camera 3 turned by
# 40° more, and noisy centres.


# %%
def transform_world(R, t, a, Q, u):
    """Poses of the same cameras after the world moves by x -> a Q x + u (notebook 01)."""
    R_new = R @ Q.T
    return R_new, a * t - (R_new @ u[..., None])[..., 0]


orbit = sample_orbit(seed=4, n_frames=100)
frames = [0, 20, 40, 60, 80]
R_gt, t_gt = orbit.R[frames].double(), orbit.t[frames].double()
C = len(frames)

noise_deg = torch.tensor([3.0, 4.0, 2.0, 40.0, 5.0])
axes = torch.nn.functional.normalize(torch.randn(C, 3, generator=gen, dtype=torch.float64), dim=-1)
R_noisy = axis_angle_to_matrix(torch.deg2rad(noise_deg)[:, None] * axes) @ R_gt
c_noisy = camera_centers(R_gt, t_gt) + 0.25 * torch.randn(C, 3, generator=gen, dtype=torch.float64)
t_noisy = -(R_noisy @ c_noisy[..., None])[..., 0]  # the camera at its noisy centre
Q = random_rotations(1, generator=gen, dtype=torch.float64)[0]
R_pred, t_pred = transform_world(
    R_noisy, t_noisy, 0.3, Q, torch.tensor([2.0, -1.0, 5.0], dtype=torch.float64)
)

# %% [markdown]
# ## 2. RRA@θ: relative rotation accuracy
#
# A rotation in the world frame is meaningless, a rotation *between two cameras* is not. For
# every unordered pair `i < j`, compare the predicted relative rotation `R_i R_j^T` with the
# true one by their geodesic angle; RRA@θ is the fraction of pairs within θ degrees.
# C cameras give C(C-1)/2 pairs (here 10). The paper's headline is θ = 15°.

# %%
pair_err = torch.full((C, C), float("nan"))
for i in range(C):
    for j in range(i + 1, C):
        rel_pred = R_pred[i] @ R_pred[j].T
        rel_gt = R_gt[i] @ R_gt[j].T
        pair_err[i, j] = torch.rad2deg(geodesic_angle(rel_pred, rel_gt))
errors = pair_err[~pair_err.isnan()]
rra_by_hand = {f"rra@{th}": float((errors < th).double().mean()) for th in (10, 15, 30)}
print("pairwise errors (deg):", errors.numpy().round(1))
print("by hand:", rra_by_hand)

fig, ax = plt.subplots(figsize=(3.6, 3.0))
im = ax.imshow(pair_err, cmap="magma_r", vmin=0, vmax=60)
for i in range(C):
    for j in range(i + 1, C):
        ax.text(
            j,
            i,
            f"{float(pair_err[i, j]):.0f}",
            ha="center",
            va="center",
            fontsize=8,
            color="w" if pair_err[i, j] > 30 else "k",
        )
ax.set_xlabel("camera j")
ax.set_ylabel("camera i")
ax.set_title("relative rotation error (deg)", fontsize=9)
fig.colorbar(im, ax=ax, fraction=0.046)
fig.tight_layout()
plt.show()

# %% [markdown]
# Every pair that involves camera 3 is wrong by about 40°, the others by a few degrees: one
# bad camera costs C-1 of the C(C-1)/2 pairs. The rotation of the world frame (Q) cancels
# in `R_i R_j^T`.

# %% [markdown]
# ## 3. CC@τ: camera-centre accuracy
#
# Centres can only be compared after undoing the unknown world frame: find the similarity
# `x -> s A x + b` (scale, rotation, shift) that best maps the predicted centres onto the true
# ones (least squares: Umeyama's closed form via an SVD), then measure each camera's distance
# to its true centre, divided by the *scene scale* (the largest distance from the true
# centroid to a true centre). CC@τ is the fraction of cameras within τ (0.1 and 0.2).
#
# Umeyama by hand, in numpy:


# %%
def umeyama_by_hand(src, dst):
    """s, A, b minimizing sum ||dst_i - (s A src_i + b)||^2 (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(xd.T @ xs / len(src))
    D = np.diag(
        [1.0, 1.0, np.sign(np.linalg.det(U) * np.linalg.det(Vt))]
    )  # a rotation, not a mirror
    A = U @ D @ Vt
    s = np.trace(np.diag(S) @ D) / (xs**2).sum(1).mean()
    return s, A, mu_d - s * A @ mu_s


c_pred = camera_centers(R_pred, t_pred).numpy()
c_true = camera_centers(R_gt, t_gt).numpy()
s, A, b = umeyama_by_hand(c_pred, c_true)
aligned = s * c_pred @ A.T + b
scene_scale = np.linalg.norm(c_true - c_true.mean(0), axis=1).max()
cc_err = np.linalg.norm(aligned - c_true, axis=1) / scene_scale
cc_by_hand = {f"cc@{tau}": float((cc_err < tau).mean()) for tau in (0.1, 0.2)}
print(f"similarity: scale {s:.3f} (the prediction's world was scaled by 0.3, so about 1/0.3)")
print("relative centre errors:", cc_err.round(3), " by hand:", cc_by_hand)

# the package's umeyama gives the same transform
s_pkg, A_pkg, b_pkg = umeyama(torch.from_numpy(c_pred), torch.from_numpy(c_true))
assert (
    np.isclose(float(s_pkg), s) and np.allclose(A_pkg.numpy(), A) and np.allclose(b_pkg.numpy(), b)
)

fig, axs = plt.subplots(1, 2, figsize=(8, 3.4))
viz.plot_centers_xy(axs[0], c_true, color="k", label="ground truth")
viz.plot_centers_xy(axs[0], c_pred, color="tab:orange", label="predicted, its own frame")
axs[0].set_title("before alignment", fontsize=9)
axs[0].legend(fontsize=7)
viz.plot_center_errors_xy(axs[1], aligned, c_true, title="after the similarity alignment")
axs[1].legend(fontsize=7)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 4. t@0.2: translations in the canonical frame
#
# The paper's translation metric compares the translations of the cameras `i >= 1` with
# camera 0 at the identity, and counts those within 0.2 of the scene's scale. How the
# translations are normalised is this package's choice, not taken from the paper: both pose
# sets are put in the package's canonical frame (camera 0 at the identity, at unit distance
# from the principal-ray intersection; notebook 01), and each error is divided by the scene
# scale of the canonical ground truth (the largest distance from the centres' centroid to a
# centre, as for `cc`). Another normalisation would give other numbers. There is no alignment
# step: camera 0 *is* the alignment, so an error in camera 0 shows up in every other camera.

# %%
Rg_c, tg_c = canonicalize(R_gt, t_gt)
Rp_c, tp_c = canonicalize(R_pred, t_pred)
scale_c = (camera_centers(Rg_c, tg_c) - camera_centers(Rg_c, tg_c).mean(0)).norm(dim=-1).max()
t_err = ((tp_c - tg_c).norm(dim=-1) / scale_c)[1:]
t_by_hand = {"t@0.2": float((t_err < 0.2).double().mean())}
print(
    "canonical translation errors of cameras 1..4:", t_err.numpy().round(3), " by hand:", t_by_hand
)

# %% [markdown]
# All three, against the package:

# %%
package = camera_metrics(R_pred, t_pred, R_gt, t_gt)
by_hand = {**rra_by_hand, **cc_by_hand, **t_by_hand}
print("package:", {k: round(v, 3) for k, v in package.items()})
for k, v in by_hand.items():
    assert math.isclose(package[k], v), (k, package[k], v)

# %% [markdown]
# ## 5. Failures and averaging
#
# A classical method may fail to place a camera. Skipping it would reward failing on the hard
# ones, so the package counts an unregistered camera as wrong, and every pair it is in:
# denominators are always all pairs and all cameras. (With fewer than 3 registered cameras no
# similarity is defined and every camera fails CC; without camera 0 every camera fails t.)

# %%
registered = torch.tensor([True, True, True, True, False])
failed = camera_metrics(R_pred, t_pred, R_gt, t_gt, registered)
ok_pairs = [(i, j) for i in range(C) for j in range(i + 1, C) if registered[i] and registered[j]]
rra15_by_hand = sum(float(pair_err[i, j]) < 15 for i, j in ok_pairs) / (C * (C - 1) / 2)
print(
    f"camera 4 unregistered: rra@15 = {failed['rra@15']:.2f} (by hand {rra15_by_hand:.2f}), "
    f"cc@0.2 = {failed['cc@0.2']:.2f} (at most 4/5), t@0.2 = {failed['t@0.2']:.2f} (at most 3/4)"
)
assert math.isclose(failed["rra@15"], rra15_by_hand)
assert failed["cc@0.2"] <= 4 / 5 and failed["t@0.2"] <= 3 / 4

# %% [markdown]
# Results are averaged per category first, then over categories, so a category with many
# sequences does not outweigh one with few (`aggregate_metrics`):

# %%
records = [
    {"category": "mug", "rra@15": 1.0},
    {"category": "mug", "rra@15": 0.8},
    {"category": "mug", "rra@15": 0.9},
    {"category": "robot", "rra@15": 0.2},
]
agg = aggregate_metrics(records, keys=("rra@15",))
print(agg["per_category"], "->", agg["mean"])
assert math.isclose(agg["mean"]["rra@15"], ((1.0 + 0.8 + 0.9) / 3 + 0.2) / 2)

# %% [markdown]
# ## 6. The floors
#
# Two methods that never look at the images (`needs_images = False`):
#
# * `identity`: every camera at the same pose, the constant a regressor collapses to when it
#   learns nothing;
# * `random`: each camera drawn from the world's camera prior (upper hemisphere, 5-45°
#   elevation, looking at the object), what a model scores by learning the prior alone.
#
# We score them on 30 orbits for each C from 3 to 9, with RelPose's uniform frame protocol
# (evenly spaced frame indices, random offset, fixed seed).

# %%
floors = {name: get_method(name) for name in ("identity", "random")}
Cs = list(range(3, 10))
scores = {name: {"rra@15": [], "cc@0.2": []} for name in floors}
for n_views in Cs:
    per = {name: [] for name in floors}
    for k in range(30):
        o = sample_orbit(1000 + k, n_frames=100)
        idx = sample_frame_indices(100, n_views, np.random.default_rng(k)).tolist()
        problem = PoseProblem(images=torch.zeros(n_views, 3, 8, 8), K=o.K[idx], seed=k)
        for name, method in floors.items():
            res = method(problem)
            per[name].append(camera_metrics(res.R, res.t, o.R[idx], o.t[idx], res.registered))
    for name in floors:
        for key in ("rra@15", "cc@0.2"):
            scores[name][key].append(float(np.mean([m[key] for m in per[name]])))

fig, axs = plt.subplots(1, 2, figsize=(8, 2.8))
for name in floors:
    for ax, key in zip(axs, ("rra@15", "cc@0.2"), strict=True):
        ax.plot(Cs, [100 * v for v in scores[name][key]], "o-", label=name)
        ax.set_title(f"{key.upper()} of the floors (30 orbits per C)", fontsize=10)
        ax.set_xlabel("number of views C")
        ax.set_ylabel(f"{key.upper()} (%)")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
axs[0].legend(fontsize=8)
fig.tight_layout()
plt.show()
for name in floors:
    print(
        f"{name:8s} rra@15 {np.round(scores[name]['rra@15'], 3)}  "
        f"cc@0.2 {np.round(scores[name]['cc@0.2'], 3)}"
    )

# %% [markdown]
# Uniformly spaced frames of an orbit make almost no pairs narrower than 15°, so identity's
# RRA is near 0, and random rotations rarely land within 15° of the truth. The camera-centre
# metric, though, is lenient when C is small: a similarity has 7 degrees of freedom, and
# aligning 3 centres (9 numbers) with it leaves little to get wrong, so *random* centres pass
# CC@0.2 several times more often at C = 3 than at C = 9. The identity's C copies of one point
# are aligned to the true centroid, which on an orbit is far from every camera (exercise 2).
# Every result in this package is reported beside these floors.

# %%
assert scores["random"]["cc@0.2"][0] > 3 * scores["random"]["cc@0.2"][-1]  # lenient at C = 3
assert max(scores["identity"]["rra@15"]) < 0.05 and max(scores["random"]["rra@15"]) < 0.1

# %% [markdown]
# ## 7. COLMAP and OpenCV on dense and sparse views
#
# The classical answer to camera poses is structure from motion: detect SIFT features,
# match them between images, estimate two-view geometry with RANSAC, and (COLMAP) grow a
# reconstruction by bundle adjustment. It needs many shared, well-textured features between
# views, so it shines on a video and often fails on a few views far apart. The package wraps both
# behind the same interface as every other method (`get_method("colmap")`,
# `get_method("opencv")`; the known intrinsics are held fixed).
#
# One chair sequence at 384×384: a *dense* set (8 frames, every 3rd frame of the video) and a
# *sparse* set (5 frames spread over the whole orbit).

# %%
seq = make_sequence("chair", seed=3, n_frames=100, image_size=384)
dense, sparse = list(range(0, 24, 3)), [0, 20, 40, 60, 80]
views = {"dense": seq.render(dense), "sparse": seq.render(sparse)}
for label, v in views.items():
    R_v = v["R"].double()
    step = torch.rad2deg(geodesic_angle(R_v[1:], R_v[:-1]))
    print(
        f"{label:6s}: {len(v['R'])} views, rotation between neighbours {step.numpy().round(0)} deg"
    )
fig, _ = viz.image_grid(
    torch.cat([views["dense"]["rgb"][::2], views["sparse"]["rgb"][:4]]),
    ncols=8,
    size=1.0,
    titles=[f"dense {i}" for i in dense[::2]] + [f"sparse {i}" for i in sparse[:4]],
)
plt.show()

# %%
# COLMAP and OpenCV are optional extras: pip install -e ".[colmap,opencv]"
methods = {}
for method_name in ("colmap", "opencv"):
    try:
        methods[method_name] = get_method(method_name)
    except ValueError as err:  # not installed: say so and go on without it
        print(f"{method_name}: skipped, {err}")

results = {}
for method_name, method in methods.items():
    for label, v in views.items():
        res = method(PoseProblem(images=v["rgb"], K=v["K"], seed=0))
        m = camera_metrics(res.R, res.t, v["R"], v["t"], res.registered)
        results[method_name, label] = (res, m)
        print(
            f"{method_name:6s} {label:6s}: "
            f"registered {int(res.registered.sum())}/{len(res.registered)}, "
            f"rra@15 {m['rra@15']:.2f}, cc@0.2 {m['cc@0.2']:.2f}, t@0.2 {m['t@0.2']:.2f} "
            f"({res.seconds:.1f} s)"
        )

# %% [markdown]
# Where the methods put the cameras, seen from above after the similarity alignment of the CC
# metric (cameras a method did not register are left out of its panel; with fewer than 3 there
# is nothing to align):

# %%
fig, axs = plt.subplots(
    1, max(1, len(results)), figsize=(3 * max(1, len(results)), 3.0), squeeze=False
)
for ax, ((method_name, label), (res, _)) in zip(axs[0], results.items(), strict=False):
    v = views[label]
    reg = res.registered
    c_gt = camera_centers(v["R"].double(), v["t"].double())
    title = f"{method_name}, {label}: {int(reg.sum())}/{len(reg)} registered"
    if int(reg.sum()) >= 3:
        c_est = camera_centers(res.R, res.t)
        s_, A_, b_ = umeyama(c_est, c_gt, weights=reg)
        viz.plot_center_errors_xy(
            ax, apply_similarity(s_, A_, b_, c_est)[reg], c_gt[reg], title=title
        )
    else:
        viz.plot_centers_xy(ax, c_gt, color="k", label="ground truth")
        ax.set_title(title, fontsize=10)
    ax.legend(fontsize=6)
fig.tight_layout()
plt.show()

# %% [markdown]
# Checked: on dense views both pipelines place every camera, with rotations within 15°; on
# the sparse views of this sequence they register few cameras or none. (COLMAP is given a fair
# chance: its textures are non-periodic photographs, its images 384 px, its intrinsics exact;
# the dense control shows that the pipeline and the conventions are right.)

# %%
for method_name in methods:
    res, m = results[method_name, "dense"]
    assert res.registered.all() and m["rra@15"] >= 0.9, (method_name, m)
    res, m = results[method_name, "sparse"]
    assert m["rra@15"] < 0.5, (method_name, m)

# %% [markdown]
# One sequence is one draw. The package's full evaluation protocol (`results/full`: 104
# held-out sequences for each C, the learned methods with the shipped checkpoint) shows what
# happens on average. The methods do not see the same pixels: the classical methods get the
# whole 512² frames, the regression (`sparsepose`, `sparsepose-sync`) 64² crops centred on the
# object, and the `search` reads the ground from whole frames at its own size. These held-out
# sequences also served the research log's choices (there is no separate validation split).
# Its committed summary:
#
# > The learned rows come from the shipped checkpoint, which departs from the paper's model:
# > paired input, the robust loss off, a 64-pixel CNN instead of DINO, P = 64 points and
# > T = 4 steps, and the initial translation as an offset (notebook 00 lists each). The
# > `search` row departs further: its initial poses come from the ground yaw search
# > (`sparsepose_lite.search`), not from the regression.

# %%
summary = json.loads((REPO / "results/full/eval/summary.json").read_text())["results"]
shown = [
    m
    for m in ("identity", "colmap", "opencv", "sparsepose", "sparsepose-sync", "search")
    if m in summary
]
views_full = sorted(int(c) for c in summary[shown[0]])
print("RRA@15 (%), and the cameras registered (%) in brackets")
print(f"{'method':16s}" + "".join(f"{f'C={c}':>12s}" for c in views_full))
for name in shown:
    cells = []
    for c in views_full:
        mean = summary[name][str(c)]["mean"]
        cells.append(f"{100 * mean['rra@15']:5.1f} ({100 * mean['registered']:3.0f})")
    print(f"{name:16s}" + "".join(f"{x:>12s}" for x in cells))
for name in ("colmap", "opencv"):
    if name in summary and "sparsepose" in summary:
        ahead = [
            c
            for c in views_full
            if summary[name][str(c)]["mean"]["rra@15"]
            > summary["sparsepose"][str(c)]["mean"]["rra@15"]
        ]
        print(f"{name} above the shipped model (one pass) in RRA@15 at C = {ahead}")

# %% [markdown]
# So "classical methods fail on sparse views" is only half true (and the classical methods
# read 512² full frames where the regression reads 64² crops). They *fail often*: COLMAP
# registers a fifth of the cameras or fewer at C ≤ 5, OpenCV about a third at C = 3. But what
# they register they mostly get right: a pair can only be right if both of its cameras are
# registered, so RRA@15 stays below the registered share, and COLMAP's almost reaches it. On
# these synthetic scenes, with exact intrinsics and well-textured objects, that is enough for
# OpenCV to score above the shipped model's regression (`sparsepose`) at every C, and COLMAP
# from C = 5 or 6 on. The paper's claim that SparsePose beats them is *not* reproduced by this
# package's CPU-trained regression; the `search` row, a departure that reads each view's yaw
# from the ground it sees, is ahead of both up to C = 8. Notebook 08 sets every figure of the
# paper beside ours.

# %%
for name in ("colmap", "opencv"):
    for c in views_full:
        mean = summary[name][str(c)]["mean"]
        assert mean["rra@15"] <= mean["registered"] + 1e-9  # no pair without both cameras

# %% [markdown]
# ## Summary
#
# * **RRA@θ** compares relative rotations `R_i R_j^T` over all C(C-1)/2 pairs; one bad camera
#   spoils C-1 pairs.
# * **CC@τ** aligns predicted centres to the truth by the least-squares similarity (Umeyama),
#   then divides errors by the scene scale; it is lenient at small C.
# * **t@0.2** compares translations in the canonical frame, with camera 0 as the alignment.
# * Unregistered cameras count as wrong; results are averaged per category, then over
#   categories.
# * The floors (`identity`, `random`) are reported beside every method.
# * COLMAP and OpenCV recover dense views. On sparse wide-baseline views they often fail to
#   register cameras, but what they register is mostly right: on the full protocol OpenCV
#   scores above the shipped model's regression at every C (not above its search stage).
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** Write `my_rra(R_pred, R_gt, theta_deg)` for `(C, 3, 3)` inputs without loops over
# pairs (hint: `torch.triu_indices`). The check compares with `camera_metrics` on random
# predictions.

# %%
my_rra = None  # your function here
my_rra = reference_solution("06", "my_rra", my_rra)


def check_exercise_1(fn):
    g = torch.Generator().manual_seed(2)
    for n in (3, 6, 9):
        Rg = random_rotations(n, generator=g, dtype=torch.float64)
        noise = axis_angle_to_matrix(0.3 * torch.randn(n, 3, generator=g, dtype=torch.float64))
        Rp = noise @ Rg
        t = torch.randn(n, 3, generator=g, dtype=torch.float64)
        for th in (10, 15, 30):
            assert math.isclose(float(fn(Rp, Rg, th)), camera_metrics(Rp, t, Rg, t)[f"rra@{th}"])
    print("exercise 1: correct")


if my_rra is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(my_rra)

# %% [markdown]
# **2.** Why does the identity floor score CC@0.2 = 0 here? The similarity alignment maps
# C copies of one point onto the true centroid, so a camera passes only if it is within 0.2
# scene scales of the centroid. For the 30 orbits of section 6 at C = 3 (orbit `1000 + k`,
# frames `sample_frame_indices(100, 3, np.random.default_rng(k))`), compute the smallest
# distance from the true centroid to a true centre, divided by the scene scale, and store the
# 30 values as `centroid_distances`. Are they all above 0.2?

# %%
centroid_distances = None  # your result here
centroid_distances = reference_solution("06", "centroid_distances", centroid_distances)


def check_exercise_2(values):
    # the CC metric's own errors of the identity floor: each camera's distance from where the
    # alignment puts the floor's one point, in scene scales
    identity, ref = get_method("identity"), []
    for k in range(30):
        o = sample_orbit(1000 + k, n_frames=100)
        idx = sample_frame_indices(100, 3, np.random.default_rng(k)).tolist()
        res = identity(PoseProblem(images=torch.zeros(3, 3, 8, 8), K=o.K[idx], seed=k))
        R_true, t_true = o.R[idx].double(), o.t[idx].double()
        ref.append(
            float(camera_center_errors(res.R.double(), res.t.double(), R_true, t_true).min())
        )
    assert len(values) == 30
    assert np.allclose(np.asarray(values, dtype=float), ref, atol=1e-5)
    print("exercise 2: correct")


if centroid_distances is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(centroid_distances)

# %% [markdown]
# **3.** t@0.2 depends on which camera is camera 0, RRA does not. For the example of
# section 1, build `t_by_reference`: a list of C values, the t@0.2 obtained when camera k is
# moved to the front (the same permutation applied to prediction and truth), k = 0..C-1.
# Which reference camera gives the worst t@0.2, and why that one?

# %%
t_by_reference = None  # your result here
t_by_reference = reference_solution(
    "06", "t_by_reference", t_by_reference, R_pred=R_pred, t_pred=t_pred, R_gt=R_gt, t_gt=t_gt
)


def check_exercise_3(values):
    assert len(values) == C
    for k in range(C):
        # section 4 by hand, with camera k as the reference
        order = [k] + [i for i in range(C) if i != k]
        Rg_k, tg_k = canonicalize(R_gt[order], t_gt[order])
        Rp_k, tp_k = canonicalize(R_pred[order], t_pred[order])
        centres = camera_centers(Rg_k, tg_k)
        scale_k = (centres - centres.mean(0)).norm(dim=-1).max()
        by_hand = float((((tp_k - tg_k).norm(dim=-1) / scale_k)[1:] < 0.2).double().mean())
        assert math.isclose(float(values[k]), by_hand), k
    print("exercise 3: correct")


if t_by_reference is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(t_by_reference)
