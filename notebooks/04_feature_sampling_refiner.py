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
# # 04 · Feature sampling and the refiner
#
# SparsePose's second stage (paper, Sec. 3.2) refines the initial poses in T steps. Each step
# draws 3D points in a ball where the cameras look, projects them into every image, reads the
# image features there and lets a transformer and an LSTM turn what it read into a small pose
# update. This notebook builds one step from the package's pieces, checks each piece by hand,
# and then measures what the shipped model's refiner does with it, and what a refiner trained
# to correct poses does.
#
# **What you will learn**
#
# 1. Where the sample ball comes from: the least-squares intersection of the principal rays,
#    and a radius from the camera distances.
# 2. How the sampled points land in every image, and which of them a camera can see.
# 3. Bilinear feature reads, checked against the feature map at a pixel by hand.
# 4. The per-point vector: feature, visibility, and Fourier encodings of the point and the pose.
# 5. `T_refine`, the LSTM and the update `R ← R·ΔR`: which side it composes on, and what that
#    does to a world-to-camera pose. Why the points are drawn anew every step.
# 6. The shipped refiner at work from perturbed true poses: it barely moves them.
# 7. A refiner trained to correct poses (a second shipped checkpoint): the error falling over
#    the steps on short arcs, and where it stops helping: views that do not overlap.
# 8. The paper's first ablation, initial estimate alone against initial estimate plus
#    refinement, with a refiner trained live from the initializer's own output.
#
# > **Departures from the paper.** The shipped checkpoint (`sparsepose_lite/checkpoints/
# > MODEL_CARD.md`) is the package's `quick` model, trained in about two CPU hours. Where this
# > notebook uses it, it differs from the paper in five ways, each read from its config below:
# > each view is stacked with the reference view as one 6-channel input (`encoder_input=
# > "paired"`; the paper encodes each image alone); the robust kernel was off in training
# > (`robust_loss=False`); a 64-pixel CNN trained from scratch replaces DINO ViT-B/8 at 224
# > pixels; the refiner samples P = 64 points over T = 4 steps (the paper: 1,000 points, 10
# > steps); and the initial translation is an offset from the camera that looks at the
# > canonical centre (`init_translation="look_at"`). The refiner itself departs in one more
# > place: the flattened P · 32 vector is projected to 256 channels before `T_refine`
# > (section 4). Section 6 starts the refiner from perturbed true poses (`start=` of the
# > model), which the paper does not do: it always starts from the initial estimate.
#
# Everything comes from the installed package; about three minutes of CPU time.

# %%
import copy
import math
import time

import matplotlib.pyplot as plt
import numpy as np
import torch

from sparsepose_lite import viz
from sparsepose_lite.cameras import camera_centers, principal_ray_intersection, project
from sparsepose_lite.data.dataset import collate, to_model_batch
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.encoding import fourier_encode, fourier_encoding_dim
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.model import get_preset, load_model, load_with_refiner, shipped_checkpoint
from sparsepose_lite.model.losses import SparsePoseLoss
from sparsepose_lite.model.refiner import ball_center_and_radius, sample_ball, sample_features
from sparsepose_lite.model.start_poses import perturb_poses
from sparsepose_lite.rotations import axis_angle_to_matrix, geodesic_angle, matrix_to_axis_angle

torch.set_num_threads(2)
torch.manual_seed(0)
plt.rcParams["figure.dpi"] = 80

model = load_model(shipped_checkpoint()).eval()
cfg = model.cfg
paper = get_preset("paper")
for name in (
    "encoder_input",
    "robust_loss",
    "encoder",
    "image_size",
    "n_points",
    "refine_steps",
    "init_translation",
    "refine_dim",
):
    print(
        f"{name:18s} shipped {str(getattr(cfg, name)):>8s}   paper {str(getattr(paper, name)):>8s}"
    )
assert (cfg.encoder_input, cfg.robust_loss, cfg.encoder) == ("paired", False, "cnn")
assert (cfg.n_points, cfg.refine_steps, cfg.init_translation) == (64, 4, "look_at")

# %% [markdown]
# (The `paper` preset keeps the `look_at` offset, so the last two rows do not show the paper's
# plain `t = N_init(g)`; its `refine_dim` is the package's choice too, since the paper's
# transformer runs at the full width P · 32.)
#
# ## 1. The sample ball
#
# The refiner needs 3D points that every camera can see. It takes them near where the cameras
# look: `c`, the point closest in the least-squares sense to all the principal rays (each
# camera's centre and its optical axis, `principal_ray_intersection`), and `r`, the mean
# distance from the camera centres to `c`. The points are drawn uniformly in the ball
# `B(c, r/2)` (`ball_center_and_radius`, `sample_ball`).
#
# The test sequence: five views of one held-out object (a category the model never saw), from
# the whole orbit, with their true poses in the canonical frame (camera 0 at the identity,
# looking at the centre of the object from distance 1; notebook 01).

# %%
ds = heldout_dataset(5, 1, cfg.image_size, seed=3)
one = to_model_batch(collate([ds[0]]), "cpu")
print("category:", collate([ds[0]])["category"][0])
images, K, mask = one["images"], one["K"], one["mask"]
R_true, t_true = one["R"], one["t"]  # (1, 5, 3, 3), (1, 5, 3)
c, r = ball_center_and_radius(R_true, t_true, mask)
print(f"ball centre c = {np.round(c[0].tolist(), 3)}, camera distance r = {float(r[0]):.3f}")
gen = torch.Generator().manual_seed(0)
points = sample_ball(c, r / 2, cfg.n_points, gen)  # (1, 64, 3)
dist = (points - c[:, None]).norm(dim=-1)
print(
    f"{points.shape[1]} points, mean distance to c {float(dist.mean()):.3f} "
    f"(3/4 of r/2 = {0.75 * float(r[0]) / 2:.3f})"
)
assert float(dist.max()) <= float(r[0]) / 2 + 1e-6

# %% [markdown]
# In the canonical frame the object's centre is at (0, 0, 1), and the true cameras all look at
# it, so `c` lands there. For a uniform ball the distance `s` from the centre has density
# `3 s² / R³` (the volume within `s` grows as `s³`), so its mean is `3/4` of the radius: the
# 64 points above are close to that. The check below is the least-squares intersection by hand,
# for two rays that meet: cameras at (±1, 0, 0) both looking at (0, 0, 1).

# %%
assert torch.allclose(c[0], torch.tensor([0.0, 0.0, 1.0]), atol=0.05)
s2 = math.sqrt(0.5)
R_two = torch.stack(  # rows: the cameras' x, y, z axes in world coordinates
    [
        torch.tensor([[s2, 0, -s2], [0, 1, 0], [s2, 0, s2]]),  # at (-1, 0, 0), looking +x+z
        torch.tensor([[s2, 0, s2], [0, 1, 0], [-s2, 0, s2]]),  # at (+1, 0, 0), looking -x+z
    ]
)
centres_two = torch.tensor([[-1.0, 0, 0], [1.0, 0, 0]])
t_two = -(R_two @ centres_two[..., None])[..., 0]
assert torch.allclose(camera_centers(R_two, t_two), centres_two, atol=1e-6)
print("two rays meet at", principal_ray_intersection(R_two, t_two).tolist())
assert torch.allclose(principal_ray_intersection(R_two, t_two), torch.tensor([0.0, 0, 1]))

# %% [markdown]
# The five cameras, their principal rays (dashed, drawn to `c`), the ball `B(c, r/2)` and its
# 64 points, seen with camera 0's image-up on top:


# %%
def draw_ball(ax, centre, radius, color="tab:green"):
    """A wire sphere: three great circles of ``radius`` about ``centre``."""
    a = np.linspace(0, 2 * np.pi, 100)
    cs, sn, z = np.cos(a), np.sin(a), np.zeros_like(a)
    for circle in ((cs, sn, z), (cs, z, sn), (z, cs, sn)):
        xyz = centre[:, None] + radius * np.stack(circle)
        ax.plot(*xyz, color=color, lw=0.8)


centres = camera_centers(R_true[0], t_true[0])
fig, (ax,) = viz.subplots_3d(1, size=5.0)
viz.plot_frustums(ax, R_true[0], t_true[0], K[0, 0], (64, 64), scale=0.25, annotate=True)
for ci in centres.numpy():
    ax.plot(*np.stack([ci, c[0].numpy()], 1), color="0.4", lw=0.8, ls="--")
draw_ball(ax, c[0].numpy(), float(r[0]) / 2)
viz.plot_points(ax, points[0], color="tab:green", size=6)
viz.set_axes_equal(ax, torch.cat([centres, points[0]]))
viz.view_camera_frame(ax, elev=-65, azim=-95)
ax.set_xlabel("x")
ax.set_ylabel("y")
ax.set_zlabel("z")
ax.set_title("cameras, principal rays and the sample ball", fontsize=10)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 2. The points in every image
#
# Each point is projected into each view with `u ~ K (R x + t)` (`project`). A point counts
# as *visible* in a view when it is in front of the camera and inside the image; a point
# outside gets zero features and a flag 0. With the true poses, a point lands on the same
# place of the scene in every image that sees it: that is what makes what the refiner reads
# comparable across views. But no view sees the whole ball: each sees only part of the P
# points (counted below), so most points are read in some views and not in others.

# %%
uv, depth = project(points[0][None], K[0], R_true[0], t_true[0])  # (5, 64, 2), (5, 64)
inside = (depth > 0) & (uv >= -0.5).all(-1) & (uv <= 63.5).all(-1)
fig, axs = viz.image_grid(images[0], size=1.8, titles=[f"view {i}" for i in range(5)])
for i, a in enumerate(axs):
    a.scatter(*uv[i].T, s=10, c="yellow", edgecolors="k", linewidths=0.4)
    a.set_xlim(-0.5, 63.5)
    a.set_ylim(63.5, -0.5)
plt.show()
print(f"visible points per view, of P = {inside.shape[-1]}:", inside.sum(-1).tolist())
assert (inside.sum(-1) < inside.shape[-1]).all()  # no view sees every point
_, valid = sample_features(torch.zeros(1, 5, 1, 16, 16), points, K, R_true, t_true, (64, 64))
assert torch.equal(valid[0], inside)

# %% [markdown]
# Why so few? Compare the ball with what each crop sees. A 64-pixel crop with focal length `f`
# (pixels) sees, at distance `d` from its camera, a square of half-side `32 d / f`. Seen from
# above (the x–z plane of the canonical frame), each camera's field of view is a wedge; the
# ball `B(c, r/2)` is drawn in green and the object's centre is where the wedges cross:

# %%
half_fov = [float(32.0 / K[0, i, 0, 0]) for i in range(5)]  # tan of the half field of view
dist_c = (centres - c[0]).norm(dim=-1)
fig, ax = plt.subplots(figsize=(4.6, 4.6))
for i in range(5):
    Rt = R_true[0, i].T  # camera-to-world rotation
    for side in (-1.0, 1.0):
        edge = Rt @ torch.tensor([side * half_fov[i], 0.0, 1.0])
        end = centres[i] + 1.6 * float(dist_c[i]) * edge / edge.norm()
        ax.plot([centres[i, 0], end[0]], [centres[i, 2], end[2]], color=f"C{i}", lw=0.9)
    ax.plot(centres[i, 0], centres[i, 2], "o", color=f"C{i}")
    ax.annotate(f" {i}", (float(centres[i, 0]), float(centres[i, 2])))
ax.add_patch(plt.Circle((float(c[0, 0]), float(c[0, 2])), float(r[0]) / 2, fill=False,
                        color="tab:green", lw=1.5))  # fmt: skip
ax.plot(points[0, :, 0], points[0, :, 2], ".", color="tab:green", ms=3)
ax.set_aspect("equal")
ax.set_xlabel("x")
ax.set_ylabel("z")
ax.set_title("fields of view (from above) and the sample ball", fontsize=10)
fig.tight_layout()
plt.show()
crop_half = [h * float(d) for h, d in zip(half_fov, dist_c, strict=True)]
print(f"ball radius r/2 = {float(r[0]) / 2:.2f}")
print("half-side each crop sees at the ball's centre:", [round(x, 2) for x in crop_half])
assert all(2 * x < float(r[0]) / 2 for x in crop_half)  # the ball: over twice as wide

# %% [markdown]
# The ball is more than twice as wide as what any crop sees at its centre, and the crops look
# at it from different sides: a point far from the centre falls outside some of the views, and
# the points that land inside a view but off the object read ground or backdrop. Exercise 1
# counts the points every view sees.

# %% [markdown]
# ## 3. Bilinear feature reads
#
# The encoder gives each view a feature map of D = 64 channels at a quarter of the image's
# resolution (16 × 16 for 64 × 64 images). A projected point rarely lands on a cell centre,
# so `sample_features` interpolates bilinearly between the four nearest cells (`grid_sample`
# with `align_corners=False`: the map covers the same extent as the image, pixel centres at
# half-integers of its grid).
#
# Two checks by hand. Feature cell `(j, i)` (row, column) has its centre at image pixel
# `(4 i + 1.5, 4 j + 1.5)`: a point that projects there reads that cell exactly. Half way
# between four cell centres it reads their mean.

# %%
with torch.no_grad():
    fmap, _ = model.encode(images, mask)  # (1, 5, 64, 16, 16)
print("feature maps:", tuple(fmap.shape))


def point_at_pixel(u, v, depth=1.0):
    """The world point that view 0 (at the identity) sees at pixel (u, v), at ``depth``."""
    ray = torch.linalg.solve(K[0, 0], torch.tensor([u, v, 1.0]))
    return (ray * depth)[None, None]  # (1, 1, 3)


i, j = 5, 9  # column, row of a feature cell
f_centre, _ = sample_features(
    fmap, point_at_pixel(4 * i + 1.5, 4 * j + 1.5), K, R_true, t_true, (64, 64)
)
f_between, _ = sample_features(
    fmap, point_at_pixel(4 * i + 3.5, 4 * j + 3.5), K, R_true, t_true, (64, 64)
)
four = fmap[0, 0, :, j : j + 2, i : i + 2].mean((-1, -2))
gap_centre = float((f_centre[0, 0, 0] - fmap[0, 0, :, j, i]).abs().max())
gap_between = float((f_between[0, 0, 0] - four).abs().max())
print(f"at a cell centre: largest difference {gap_centre:.1e}")
print(f"between four centres: largest difference {gap_between:.1e}")
assert torch.allclose(f_centre[0, 0, 0], fmap[0, 0, :, j, i], atol=1e-5)
assert torch.allclose(f_between[0, 0, 0], four, atol=1e-5)

# %% [markdown]
# ## 4. The per-point vector and its positional encoding
#
# For each view and point, the refiner concatenates the sampled feature, the visibility flag and
# Fourier encodings (NeRF's `γ`, `fourier_encode`) of the point `x`, of
# the view's current rotation `R` (its 9 entries) and of its translation `t`:
# `γ(v) = [v, sin(2⁰πv), cos(2⁰πv), …, sin(2^(L-1)πv), cos(2^(L-1)πv)]` per coordinate, with
# L = 6 octaves for the point and L = 4 for the pose. One linear layer, `E_refine`, maps each
# point's vector to 32 channels; the P vectors of a view are then flattened into one.

# %%
ref = model.refiner
width_x = fourier_encoding_dim(3, cfg.n_freqs_point)
width_pose = fourier_encoding_dim(9 + 3, cfg.n_freqs_pose)
per_point = 64 + 1 + width_x + width_pose
print(f"feature 64 + flag 1 + gamma(x) {width_x} + gamma(R, t) {width_pose} = {per_point}")
print(
    f"E_refine: {ref.e_refine.in_features} -> {ref.e_refine.out_features} per point; "
    f"flattened P x 32 = {cfg.n_points * cfg.point_dim} -> {ref.to_token.out_features}"
)
assert ref.e_refine.in_features == per_point
assert fourier_encode(points, cfg.n_freqs_point).shape[-1] == width_x
g = fourier_encode(
    torch.tensor([[0.25]]), 2
)  # by hand: [x, sin(pi x), cos(pi x), sin(2 pi x), ...]
assert torch.allclose(g, torch.tensor([[0.25, s2, s2, 1.0, 0.0]]), atol=1e-6)

# %% [markdown]
# The paper's per-point vector has 134 entries (its DINO features, and encodings it does not
# spell out); this model's has 212. The paper then feeds the flattened P · 32 = 32,000 numbers
# per view to `T_refine`. Here one linear layer (`to_token`) first projects the 2,048 numbers to
# 256 channels: a departure, since attention at the paper's width would need billions of
# weights.
#
# ## 5. One step by hand: `T_refine`, the LSTM and the update
#
# The tokens of all views go through `T_refine`, a transformer across the views with a skip
# connection (so each view's update can depend on what the others read). An LSTM cell, whose
# state is carried from step to step, turns each view's token into a hidden state; `N_pose`,
# an MLP, reads `ΔR` (in the 6D parametrisation, notebook 01, shifted so that 0 is the
# identity) and `Δt` from it. The update is
#
# `R ← R · ΔR`,  `t ← t + Δt`
#
# with `ΔR` on the **right**, as the paper writes it (`PoseRefiner.forward`: `R = R @ dR`).
# Camera 0 is never updated: it defines the frame.
#
# The package's `R` maps the world to the camera. The cell below runs every step with the
# refiner's own pieces, in the order `PoseRefiner.forward` runs them, and checks that it gives
# the refiner's poses exactly. It starts from the true poses turned by about 15°.

# %%
R0, t0 = perturb_poses(R_true, t_true, mask, 15.0, 0.0, torch.Generator().manual_seed(1))
free = torch.tensor([[False, True, True, True, True]])
by_hand, drawn, state = [], [], None
R_k, t_k = R0, t0
gen = torch.Generator().manual_seed(5)
with torch.no_grad():
    for _ in range(cfg.refine_steps):
        c_k, r_k = ball_center_and_radius(R_k, t_k, mask)
        pts = sample_ball(c_k, r_k / 2, cfg.n_points, gen)  # drawn anew every step
        token = ref.point_features(fmap, pts, K, R_k, t_k, (64, 64))  # (1, 5, 256)
        token = ref.t_refine(token, mask).reshape(5, -1)  # attention across the views
        state = ref.recurrent(token, state)  # the LSTM cell: (hidden, cell)
        dR, dt = ref.delta_pose(ref.n_pose(state[0]).reshape(1, 5, -1))
        dR = torch.where(free[..., None, None], dR, torch.eye(3))
        R_k, t_k = R_k @ dR, t_k + dt * free[..., None]
        by_hand.append((R_k, t_k, dR))
        drawn.append((c_k, pts))
    steps = ref(fmap, K, (64, 64), mask, R0, t0, torch.Generator().manual_seed(5))
assert all(torch.allclose(a[0], b[0], atol=1e-6) for a, b in zip(by_hand, steps, strict=True))
for k, (R_k, _, dR) in enumerate(by_hand):
    turn = torch.rad2deg(geodesic_angle(dR[0, 1:], torch.eye(3)))
    err = torch.rad2deg(geodesic_angle(R_k[0, 1:], R_true[0, 1:]))
    print(
        f"step {k + 1}: |dR| {np.round(turn.tolist(), 2)}, error {np.round(err.tolist(), 1)} (deg)"
    )
print("start error:", np.round(torch.rad2deg(geodesic_angle(R0[0, 1:], R_true[0, 1:])).tolist(), 1))

# %% [markdown]
# What does `R · ΔR` do to a camera? With `x_cam = R x + t` and `t` kept, the new pose maps
# `x` to `R (ΔR x) + t`: it is the old camera looking at the world turned by `ΔR`. So the whole
# camera, its centre `-Rᵀt` and its axes (the rows of `R`), turns by `ΔRᵀ` about the canonical
# origin, which is camera 0's centre, about `ΔR`'s axis as written in the canonical frame.
# `t ← t + Δt` then moves it. (`ΔR · R` on the left also turns the whole camera about the
# canonical origin, but about the axis `Rᵀa` for `ΔR`'s axis `a`: the axis read in the camera's
# own frame.) The check, for the first step's update of view 1:

# %%
dR1 = by_hand[0][2][0, 1]
R_a, t_a = R0[0, 1], t0[0, 1]
centre_before = camera_centers(R_a, t_a)
centre_after = camera_centers(R_a @ dR1, t_a)
assert torch.allclose(centre_after, dR1.T @ centre_before, atol=1e-6)
a1 = matrix_to_axis_angle(dR1)  # on the left: the same turn about the axis R^T a
centre_left = camera_centers(dR1 @ R_a, t_a)
assert torch.allclose(centre_left, axis_angle_to_matrix(R_a.T @ a1).T @ centre_before, atol=1e-6)
print(
    f"centre moved by {float((centre_after - centre_before).norm()):.4f}; "
    f"|c| kept: {float(centre_before.norm()):.4f} -> {float(centre_after.norm()):.4f}"
)

# %% [markdown]
# **Resampling.** The ball is recomputed from the current poses and new points are drawn at
# every step, so that over T steps the refiner reads features at T · P different places
# (ablation 2 of the paper, `resample_points=False`, reuses the first draw). Here the ball
# centre of each step, and how far the points of step 2 are from those of step 1:

# %%
for k, (c_k, _) in enumerate(drawn):
    print(f"step {k + 1}: ball centre {np.round(c_k[0].tolist(), 3)}")
gap = torch.cdist(drawn[1][1][0], drawn[0][1][0]).min(-1).values
print(f"nearest step-1 point to each step-2 point: median {float(gap.quantile(0.5)):.3f}")
assert float(gap.min()) > 1e-4  # no point is reused

# %% [markdown]
# The updates of this refiner are small: tenths of a degree per step, where the start is 2–24°
# off. Section 6 measures that on many sequences.
#
# ## 6. The shipped refiner at work
#
# The paper shows the error falling over the LSTM steps (its Fig. "LSTM steps"). Here the
# refiner starts from the true poses of held-out sequences (held out from training; they also
# served the research log's choices, as there is no separate validation split), each free
# camera turned about its centre by an angle drawn from `|N(0, σ)|` (`perturb_poses`; the
# median angle is about `0.67 σ`, checked below), and from the model's own initial estimate.
# For each sequence the score of a step is the median rotation error over its free cameras
# (with 4 free cameras, the mean of the middle two: `torch.median` would return the lower one,
# the second-best camera, so the notebook uses `quantile(0.5)`). Two kinds of sequences: views
# within 6 consecutive orbit frames (about 11–22° apart, where the model is accurate) and the
# whole orbit. 8 test categories × 4 sequences, C = 5.

# %%
sigmas = [10.0, 17.5, 25.0, 40.0, 60.0]
WINDOWS = {6: "within 6 frames", 15: "within 15 frames", None: "from the whole orbit"}
batches = {}
for window in WINDOWS:
    ds_w = heldout_dataset(5, 4, cfg.image_size, frame_window=window, seed=21)
    batches[window] = to_model_batch(collate([ds_w[i] for i in range(len(ds_w))]), "cpu")
batch = batches[6]  # the 6-frame batch (exercise 3)


def errors_over_steps(batch, sigma, seed=0, net=None):
    """``(T + 1, B)`` median rotation error (degrees) over the free cameras, per step and
    sequence, from the true poses perturbed by ``sigma`` (``None``: the initial estimate), for
    the model ``net`` (the shipped one unless given)."""
    net = model if net is None else net
    kw = {}
    if sigma is not None:
        kw["start"] = perturb_poses(
            batch["R"], batch["t"], batch["mask"], sigma, 0.0, torch.Generator().manual_seed(seed)
        )
    with torch.no_grad():
        out = net(
            batch["images"],
            batch["K"],
            batch["mask"],
            generator=torch.Generator().manual_seed(seed + 1),
            **kw,
        )
    err = torch.rad2deg(geodesic_angle(out["R_steps"], batch["R"][None]))  # (T+1, B, C)
    return err[:, :, 1:].quantile(0.5, dim=-1)  # the true median, also for an even count


def score(net, windows):
    """Per (window, start): the median over the sequences at each step, and the fraction of
    sequences whose error is lower after the last step than at the start."""
    curves, lowered = {}, {}
    for window in windows:
        for sigma in [None] + sigmas:
            med = errors_over_steps(batches[window], sigma, net=net)
            curves[window, sigma] = med.quantile(0.5, dim=-1)  # (T + 1,)
            lowered[window, sigma] = float((med[-1] < med[0]).double().mean())
    return curves, lowered


def report(curves, lowered, windows):
    for window in windows:
        print("views", WINDOWS[window])
        for sigma in [None] + sigmas:
            cv = curves[window, sigma]
            start = "initial estimate" if sigma is None else f"sigma {sigma:4.1f} deg"
            print(
                f"  {start:17s}: median error {float(cv[0]):5.2f} -> {float(cv[-1]):5.2f} deg, "
                f"lowered on {100 * lowered[window, sigma]:3.0f} % of the sequences"
            )


curves, lowered = score(model, (6, None))
report(curves, lowered, (6, None))
ratios = [float(curves[w, s][0]) / s for w in (6, None) for s in sigmas]
print(f"median start / σ: {min(ratios):.2f}–{max(ratios):.2f} (|N(0, σ)|: 0.67)")
assert all(0.5 < x < 0.85 for x in ratios)  # the starts are as wide as the text says

# %% [markdown]
# The median error moves by tenths of a degree, from every start: the paper's refiner removes
# a large part of the initial error over its steps, this one barely moves. On the short arcs it
# lowers the error on more sequences than it raises it, by so little that the median over the
# sequences hardly changes; on the whole orbit it makes the perturbed starts *worse* on about
# half of the sequences. In training, the loss on the last step was one of two terms and the
# initial estimate's term dominated it, so the refiner's updates stayed at their initial scale
# (the model card, "The refiner adds nothing here"; `docs/learnability.md`, section 7).

# %%
moves = [abs(float(curves[w, s][-1] - curves[w, s][0])) for w in (6, None) for s in sigmas]
assert max(moves) < 2.5  # nearly flat from every start
assert all(curves[None, s][-1] > curves[None, s][0] for s in sigmas[:3])  # worse: whole orbit

# %% [markdown]
# ## 7. A refiner trained to correct poses
#
# The package ships a second checkpoint beside the first, `sparsepose-quick-refiner-w6.pt`
# (its card: `sparsepose_lite/checkpoints/REFINER_W6_CARD.md`). Its encoder and initializer
# are the shipped model's, unchanged; only the refiner was trained again, alone, for 150 steps
# (about a minute of training steps on a CPU), with the loss on every refinement step, from
# true poses perturbed by σ = 20°, on views from 6 consecutive frames of the training
# categories:
#
# ```
# sparsepose-lite train --preset quick --out runs/refiner_w6 \
#     --init-from sparsepose_lite/checkpoints/sparsepose-quick.pt \
#     --set encoder_input=paired --set robust_loss=false --set loss_on_all_steps=true \
#     --train-only refiner --curriculum 0:6 --lr 1e-3 --steps 150 \
#     --refine-start perturbed:20:0 --workers 0
# ```
#
# > **Departures from the paper.** Besides those of the shipped model (the box at the top),
# > this refiner was trained apart from the initializer and from perturbed true poses, not end
# > to end from the initial estimates, and only on short arcs.
#
# The same starts as in section 6, on the same sequences, and on views from 15 frames too:

# %%
# a refiner-only file: the shipped weights with this refiner in place of theirs
refined = load_with_refiner(shipped_checkpoint().with_name("sparsepose-quick-refiner-w6.pt"))
assert refined.cfg.loss_on_all_steps and refined.cfg.refine_steps == cfg.refine_steps
curves_w6, lowered_w6 = score(refined, WINDOWS)
report(curves_w6, lowered_w6, WINDOWS)

# %%
fig, axs = plt.subplots(1, 3, figsize=(11, 3.4), sharey=True)
colors = plt.cm.viridis(np.linspace(0, 0.9, len(sigmas)))
for ax, window in zip(axs, WINDOWS, strict=True):
    for sigma, col in zip(sigmas, colors, strict=True):
        ax.plot(curves_w6[window, sigma], marker="o", color=col, label=f"σ = {sigma:g}°")
        if window in (6, None):  # the shipped refiner from the same starts
            ax.plot(curves[window, sigma], color=col, ls=":", lw=1)
    ax.plot(curves_w6[window, None], marker="s", color="tab:red", ls="--", label="initial estimate")
    ax.set_title(f"views {WINDOWS[window]}", fontsize=10)
    ax.set_xlabel("refinement step (0: the start)")
    ax.set_xticks(range(cfg.refine_steps + 1))
axs[0].set_ylabel("median rotation error (deg)")
axs[0].text(0.03, 0.97, "dotted: the shipped refiner", transform=axs[0].transAxes, va="top")
axs[2].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))
fig.tight_layout()
plt.show()

# %% [markdown]
# On the short arcs this refiner does what the paper's does: the error falls over the steps,
# most of it in the first two, from the 10–25° starts it was trained for and from wider ones
# too: its basin on short arcs, the starts it pulls in, is wider than its training starts.
# From the starts it was trained for it settles near one error, from wider ones it still ends
# within a few degrees, and from the initial estimate, already about there, it gains nothing
# (it raises the error a little). On the whole orbit it fails, and not because the starts are
# far: from the narrowest perturbed starts, a few degrees off, it drives the error as high as
# from the widest. That is not a start outside a basin in pose space but views
# that do not overlap: trained only where they do, it trusts feature matches that across the
# whole orbit are not there. The numbers, from the runs above:


# %%
def span(keys, values):
    """``lo–hi`` of ``values[k]`` over ``keys``, one decimal."""
    vals = [float(values[k]) for k in keys]
    return f"{min(vals):.1f}–{max(vals):.1f}"


trained_for = [s for s in sigmas if s <= 25.0]
wider = [s for s in sigmas if s > 25.0]
first = {k: v[0] for k, v in curves_w6.items()}
last = {k: v[-1] for k, v in curves_w6.items()}
print(
    f"6 frames, σ = 10–25°: {span([(6, s) for s in trained_for], first)} -> "
    f"{span([(6, s) for s in trained_for], last)}°, lowered on "
    f"{span([(6, s) for s in trained_for], {k: 100 * v for k, v in lowered_w6.items()})} %"
)
print(
    f"6 frames, σ = 40–60°: {span([(6, s) for s in wider], first)} -> "
    f"{span([(6, s) for s in wider], last)}°"
)
for w in (6, 15):
    print(
        f"{w} frames, from the initial estimate: {float(first[w, None]):.2f} -> "
        f"{float(last[w, None]):.2f}°; after the steps from the perturbed starts: "
        f"{span([(w, s) for s in sigmas], last)}°"
    )
print(
    f"whole orbit, σ = 10–60°: from {span([(None, s) for s in sigmas], first)}° "
    f"to {span([(None, s) for s in sigmas], last)}°"
)
for s in sigmas:  # 6-frame arcs: lower on at least 80 % of the sequences, from every start
    assert lowered_w6[6, s] >= 0.8, (s, lowered_w6[6, s])
    assert curves_w6[6, s][-1] < (3.0 if s in trained_for else 5.0)  # a few degrees
assert curves_w6[6, None][-1] > curves_w6[6, None][0]  # no gain from the initial estimate
# the whole orbit: it fails from every start, the closest ones included
assert all(curves_w6[None, s][-1] > 30.0 for s in sigmas)
assert float(curves_w6[None, sigmas[0]][0]) < 10.0  # the narrowest starts were close

# %% [markdown]
# ## 8. From the pipeline's own start: the paper's first ablation
#
# The paper's refiner starts from the initial estimate, and its first ablation removes the
# refiner: initial estimate alone against initial estimate plus refinement. Sections 6 and 7
# answered it for two refiners trained otherwise (the shipped one end to end, the companion
# from perturbed poses). Here a third is trained live, for the job itself: the shipped
# refiner, trained again alone from the initializer's real output, on 6-frame arcs of the
# training categories, with the loss on every step. The encoder and the initializer are frozen,
# so their outputs (the feature maps and the start poses) are computed once and cached, and
# each training step runs the refiner alone.


# %%
def cached(batch):
    """``batch`` with the frozen encoder's feature maps and the initializer's start poses."""
    b = dict(batch)
    with torch.no_grad():
        b["fmap"], gvec = model.encode(b["images"], b["mask"])
        b["R0"], b["t0"], _ = model.initializer(gvec, b["mask"])
    return b


def refine_cached(refiner, b, idx, gen):
    """``(R_steps, t_steps)`` of ``refiner`` on the cached sequences ``idx`` of ``b``, from
    the initializer's start (step 0)."""
    steps = refiner(
        b["fmap"][idx], b["K"][idx], (64, 64), b["mask"][idx], b["R0"][idx], b["t0"][idx], gen
    )
    return (
        torch.stack([b["R0"][idx]] + [R for R, _ in steps]),
        torch.stack([b["t0"][idx]] + [t for _, t in steps]),
    )


def from_the_start(refiner, b):
    """Per sequence ``(start, final)`` median error over the free cameras (degrees)."""
    with torch.no_grad():
        Rs, _ = refine_cached(refiner, b, slice(None), torch.Generator().manual_seed(1))
    err = torch.rad2deg(geodesic_angle(Rs, b["R"][None]))[:, :, 1:].quantile(0.5, dim=-1)
    return err[0], err[-1]


t_live = time.perf_counter()
train_ds = heldout_dataset(5, 4, cfg.image_size, split="train", frame_window=6, seed=7)
train_b = cached(to_model_batch(collate([train_ds[i] for i in range(len(train_ds))]), "cpu"))
test_b = {w: cached(batches[w]) for w in (6, 15)}  # section 6's held-out sequences
live = copy.deepcopy(model.refiner).train()
loss_fn = SparsePoseLoss(cfg.replace(loss_on_all_steps=True))
opt = torch.optim.Adam(live.parameters(), lr=1e-3)
gen = torch.Generator().manual_seed(0)
LIVE_STEPS = 150
for _ in range(LIVE_STEPS):
    idx = torch.randperm(len(train_b["R"]), generator=gen)[:8]
    R_st, t_st = refine_cached(live, train_b, idx, gen)
    truth = {k: train_b[k][idx] for k in ("R", "t", "mask")}
    loss, _ = loss_fn({"R_steps": R_st, "t_steps": t_st}, truth)
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(live.parameters(), 1.0)
    opt.step()
live.eval()
print(f"{LIVE_STEPS} steps on {len(train_b['R'])} training sequences in "
      f"{time.perf_counter() - t_live:.0f} s")  # fmt: skip
rows = {}
for w, b in test_b.items():
    for name, net in (("shipped", model.refiner), ("companion (w6)", refined.refiner),
                      ("live", live)):  # fmt: skip
        start, final = from_the_start(net, b)
        rows[w, name] = (float(start.quantile(0.5)), float(final.quantile(0.5)),
                         float((final < start).double().mean()))  # fmt: skip
    print(f"views {WINDOWS[w]}: initial estimate alone {rows[w, 'live'][0]:.2f} deg")
    for name in ("shipped", "companion (w6)", "live"):
        s0, s1, low = rows[w, name]
        print(f"  + {name:15s} refiner: {s1:.2f} deg ({s1 - s0:+.2f}), "
              f"lowered on {100 * low:.0f} % of the sequences")  # fmt: skip
cell_deg = math.degrees(math.atan(64 / 16 / float(test_b[6]["K"][..., 0, 0].mean())))
print(f"one feature cell (4 pixels) spans {cell_deg:.1f} deg of view")

# %% [markdown]
# Stated plainly: in this reproduction the paper's first ablation comes out the other way.
# None of the three refiners takes the initial estimate more than a fraction of a degree
# closer, and the one trained for exactly this job ends within a fraction of a degree of
# where it started. In the paper's ablation the full model beats the initial estimate alone
# at every number of views, and the initial estimate alone is about as good as classical SfM.
# One reason is visible in the last line: on short arcs the initial estimate is already
# within about one cell of the 16 × 16 feature map the refiner reads, so the features have
# nothing finer to say; the paper reads DINO features at 224 pixels. The other is section 7's:
# on wide baselines, where the start is far off, the views hardly overlap, and what the
# refiner reads does not compare them (`docs/learnability.md`, section 18, measures both).

# %%
for w in (6, 15):
    assert abs(rows[w, "live"][1] - rows[w, "live"][0]) < 0.5  # no real change from its start
    assert all(rows[w, n][1] > rows[w, n][0] - 0.5 for n in ("shipped", "companion (w6)"))
assert rows[6, "live"][0] < 2.0 * cell_deg  # the start is within about a cell

# %% [markdown]
# ## Summary
#
# * The refiner samples points in the ball `B(c, r/2)` around the least-squares intersection
#   `c` of the principal rays, redrawn from the current poses at every step.
# * It projects them into every view and reads the feature maps bilinearly there; points
#   behind a camera or off its image read zeros and a flag 0.
# * Each point's vector (feature, flag, `γ(x)`, `γ(R)`, `γ(t)`) goes through `E_refine`; a
#   view's P vectors are flattened, projected, attended across the views by `T_refine`, and an
#   LSTM with state across the steps gives `ΔR`, `Δt`.
# * `R ← R·ΔR` composes on the right: for a world-to-camera `R` it turns the camera, centre and
#   axes together, about the canonical origin by `ΔRᵀ`.
# * The shipped model's refiner barely moves: tenths of a degree, from every start.
# * The companion refiner `sparsepose-quick-refiner-w6.pt`, trained alone with the loss on every
#   step, corrects perturbed poses on short arcs, most of it in the first step, from 10–25° and
#   from wider starts too; on the whole orbit it makes them worse, even from starts a few
#   degrees off. A refiner trained where views overlap fails where they do not.
# * From the pipeline's own start, no refiner here gains more than a fraction of a degree, the
#   one trained live for that job included: on short arcs the start is already within about
#   one feature cell. The paper's first ablation (refinement beats the initial estimate) is
#   not reproduced at this resolution.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** With the true poses of section 1, draw 1,000 points in the ball with
# `sample_ball(c, r / 2, 1000, torch.Generator().manual_seed(2))` and store in `all_visible`
# the fraction of them that are visible (in front and inside the image) in *all five* views.

# %%
all_visible = None  # your result here
all_visible = reference_solution(
    "04", "all_visible", all_visible, c=c, r=r, K=K, R=R_true, t=t_true
)


def check_exercise_1(value):
    pts = sample_ball(c, r / 2, 1000, torch.Generator().manual_seed(2))
    _, ok = sample_features(torch.zeros(1, 5, 1, 16, 16), pts, K, R_true, t_true, (64, 64))
    assert math.isclose(float(value), float(ok[0].all(0).double().mean()), abs_tol=1e-9)
    print("exercise 1: correct")


if all_visible is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(all_visible)

# %% [markdown]
# **2.** The update composes on the right. For view 1 of `R0, t0` (section 5) and the update
# `ΔR = axis_angle_to_matrix(torch.tensor([0.0, 0.2, 0.0]))`, store in `centre_moves` the
# distance the camera centre moves, `{"right": ..., "left": ...}`, for `R·ΔR` and for `ΔR·R`
# (with `t` kept in both). Both keep the centre's distance to camera 0: why? And why do the two
# moves differ?

# %%
centre_moves = None  # your result here
centre_moves = reference_solution("04", "centre_moves", centre_moves, R=R0[0, 1], t=t0[0, 1])


def check_exercise_2(values):
    dR = axis_angle_to_matrix(torch.tensor([0.0, 0.2, 0.0]))
    before = -(R0[0, 1].T @ t0[0, 1])
    for side, R_new in (("right", R0[0, 1] @ dR), ("left", dR @ R0[0, 1])):
        after = torch.linalg.solve(R_new, -t0[0, 1])  # where R_new x + t = 0
        assert math.isclose(float(values[side]), float((after - before).norm()), abs_tol=1e-5)
    print("exercise 2: correct")


if centre_moves is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(centre_moves)

# %% [markdown]
# **3.** The model was trained with T = 4 steps, but nothing stops it from running more. Run
# the refiner for 12 steps on the 6-frame batch of section 6 (`batch`, that is
# `heldout_dataset(5, 4, 64, frame_window=6, seed=21)`), from the starts of
# `errors_over_steps(batch, 17.5)`: set `model.refiner.cfg = cfg.replace(refine_steps=12)`,
# and restore `model.refiner.cfg = cfg` after. Store in `long_run` the 13 medians over the
# sequences (step 0 is the start) as a list of floats. Does the error keep falling?

# %%
long_run = None  # your result here
long_run = reference_solution(
    "04", "long_run", long_run, model=model, cfg=cfg, errors_over_steps=errors_over_steps
)


def check_exercise_3(values):
    ds6 = heldout_dataset(5, 4, cfg.image_size, frame_window=6, seed=21)
    b6 = to_model_batch(collate([ds6[i] for i in range(len(ds6))]), "cpu")
    R_s, t_s = perturb_poses(
        b6["R"], b6["t"], b6["mask"], 17.5, 0.0, torch.Generator().manual_seed(0)
    )
    model.refiner.cfg = cfg.replace(refine_steps=12)
    try:
        with torch.no_grad():  # the refiner alone, on the encoder's feature maps
            f6, _ = model.encode(b6["images"], b6["mask"])
            seq = model.refiner(
                f6, b6["K"], (64, 64), b6["mask"], R_s, t_s, torch.Generator().manual_seed(1)
            )
    finally:
        model.refiner.cfg = cfg
    Rs = torch.stack([R_s] + [R for R, _ in seq])
    med = torch.rad2deg(geodesic_angle(Rs, b6["R"][None]))[:, :, 1:].quantile(0.5, dim=-1)
    assert len(values) == 13
    assert np.allclose(values, med.quantile(0.5, dim=-1).numpy(), atol=1e-4)
    print("exercise 3: correct")


if long_run is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(long_run)
