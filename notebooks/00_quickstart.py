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
# # 00 · Quickstart
#
# SparsePose (Sinha et al., CVPR 2023) takes a few photos of one object, taken from far
# apart, and returns the camera that took each one: its rotation and its translation. This
# notebook runs the model that ships with the package on one sequence of the synthetic world,
# draws its cameras in 3D beside the true ones, and scores them, in under a minute on a CPU.
#
# **What you will learn**
#
# 1. How to load the shipped checkpoint, and how it departs from the paper's model.
# 2. How to predict the poses of C images with known intrinsics.
# 3. What the prediction looks like in 3D beside the truth, and how it is scored.
# 4. How to run it on plain image files, and on a folder of photos with `predict`.
# 5. Where to go next: the other notebooks and the commands.
#
# Everything comes from the installed package and the repository's committed sample
# (`data/synthetic/sample`); nothing is downloaded.

# %%
import shutil
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import Image as IPythonImage
from IPython.display import display
from PIL import Image

from sparsepose_lite import viz
from sparsepose_lite.cameras import camera_centers
from sparsepose_lite.data import CO3DDataset
from sparsepose_lite.data.co3d import load_category
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.metrics import camera_metrics, pairwise_rotation_errors
from sparsepose_lite.model import get_preset, load_model, predict_poses, shipped_checkpoint
from sparsepose_lite.predict import predict_folder
from sparsepose_lite.rotations import geodesic_angle

torch.set_num_threads(2)
torch.manual_seed(0)
plt.rcParams["figure.dpi"] = 80
REPO = Path("..").resolve()  # the notebooks run from notebooks/ in the repository
SAMPLE = REPO / "data/synthetic/sample"

# %% [markdown]
# ## 1. The shipped checkpoint
#
# `load_model` rebuilds the model from the file: its configuration is stored inside, and the
# file loads with `weights_only=True` (no code in it runs).

# %%
model = load_model(shipped_checkpoint())
cfg = model.cfg
print(f"{sum(p.numel() for p in model.parameters()) / 1e6:.2f} M parameters, {cfg.image_size} px")

# %% [markdown]
# > **Departures from the paper.** The shipped checkpoint was trained by this package in about
# > two hours on a 2-core CPU, not for days on GPUs, and it is not the paper's model:
# >
# > * **paired input**: each view is stacked with the reference view 0 as one 6-channel image
# >   (`encoder_input="paired"`), so the encoder compares the two pixel by pixel; the paper
# >   encodes each image alone;
# > * **robust loss off**: the residuals were averaged plainly (`robust_loss=False`), without
# >   Barron's adaptive kernel (notebook 05);
# > * **a 64-pixel CNN instead of DINO**: a small convolutional encoder trained from scratch on
# >   64 × 64 crops replaces the paper's frozen DINO ViT-B/8 at 224 pixels;
# > * **P and T**: the refiner samples P = 64 points per step over T = 4 steps (the paper:
# >   1,000 points, 10 steps);
# > * **the translation offset**: the initial translation is read as an offset from the camera
# >   that looks at the canonical centre (`init_translation="look_at"`); the paper regresses it
# >   directly.
# >
# > `sparsepose_lite/checkpoints/MODEL_CARD.md` says how it was trained and what it scores.
# > The cell below reads each departure from the checkpoint's own configuration, beside the
# > package's `paper` preset (the paper's hyperparameter table).

# %%
paper = get_preset("paper")
departures = {
    "encoder_input": "single",  # the paper: each image alone
    "robust_loss": True,
    "encoder": "dino",
    "image_size": 224,
    "n_points": 1000,
    "refine_steps": 10,
    "init_translation": "direct",  # the paper's t = N_init(g); the preset keeps the offset
}
print(f"{'setting':18s} {'shipped':>9s} {'paper':>9s}")
for name, in_paper in departures.items():
    print(f"{name:18s} {str(getattr(cfg, name)):>9s} {str(in_paper):>9s}")
    assert getattr(cfg, name) != in_paper, name
    if name != "init_translation":
        assert getattr(paper, name) == in_paper, name  # the preset follows the paper here

# %% [markdown]
# ## 2. One sequence
#
# The committed sample holds one short orbit (9 frames) of every category of the synthetic
# world. `robot` is one of the held-out categories: the model never saw a robot. `CO3DDataset`
# draws C = 5 of its frames with the evaluation's protocol (spread over the orbit, in a fixed
# shuffled order), crops each around the object and adjusts its intrinsics `K` to the crop.

# %%
test = CO3DDataset(SAMPLE, categories=["robot"], num_views=5, image_size=64, mode="eval")
views = test[0]
images, K = views["images"], views["K"]  # (5, 3, 64, 64) in [0, 1]; (5, 3, 3) in pixels
print(tuple(images.shape), "frames", views["frame_indices"].tolist())
fig, _ = viz.image_grid(images, titles=[f"view {i}" for i in range(5)], size=1.4)
plt.show()

# %% [markdown]
# ## 3. Predict
#
# `predict_poses` takes the C images and their pixel intrinsics and returns OpenCV
# world-to-camera rotations `R (C, 3, 3)` and translations `t (C, 3)` (`x_cam = R x + t`), in
# the **canonical frame**: camera 0 at the identity, the object's centre about one unit in
# front of it (notebook 01). `synchronise=True` runs the model once with every view as the
# reference and reconciles the answers (notebook 07): C times the work, usually better.

# %%
out = predict_poses(model, images, K)
sync = predict_poses(model, images, K, synchronise=True)
for name, pred in (("one pass", out), ("synchronised", sync)):
    m = camera_metrics(pred["R"], pred["t"], views["R"], views["t"])
    print(f"{name:13s}", {k: round(v, 2) for k, v in m.items()})

# %% [markdown]
# Few of these are right. Five views spread over a whole orbit are the paper's setting and
# the hardest case for this model: it is accurate on short arcs and weak on wide baselines
# (notebook 07, and the model card's table).

# %% [markdown]
# ## 4. The cameras in 3D, beside the truth
#
# The dataset gives the true poses in the same canonical frame (`R_canonical`,
# `t_canonical`), so the two sets can be drawn together as they are: truth in black,
# prediction in colour, a line from each true centre to its predicted one. The view is camera
# 0's, image-up on top.

# %%
R_true, t_true = views["R_canonical"].double(), views["t_canonical"].double()
colors = plt.cm.viridis(np.linspace(0, 0.9, 5))
fig, axs = viz.subplots_3d(2, size=4.2)
for ax, (name, pred) in zip(axs, (("one pass", out), ("synchronised", sync)), strict=True):
    R_pred, t_pred = pred["R"].double(), pred["t"].double()
    viz.plot_frustums(ax, R_true, t_true, scale=0.25, color="k", label="truth", annotate=True)
    viz.plot_frustums(ax, R_pred, t_pred, scale=0.25, color=colors, annotate=True)
    c_true, c_pred = camera_centers(R_true, t_true), camera_centers(R_pred, t_pred)
    for a, b in zip(c_true, c_pred, strict=True):
        ax.plot(*torch.stack([a, b], 1).numpy(), color="tab:red", lw=0.8)
    viz.set_axes_equal(ax, torch.cat([c_true, c_pred, torch.tensor([[0.0, 0.0, 1.0]])]))
    viz.view_camera_frame(ax)
    rra = camera_metrics(R_pred, t_pred, R_true, t_true)["rra@15"]
    ax.set_title(f"{name}: RRA@15 {rra:.2f}", fontsize=10)
    ax.set_xlabel("x"), ax.set_ylabel("y"), ax.set_zlabel("z")
    ax.tick_params(labelsize=7)
    ax.locator_params(nbins=4)
axs[0].legend(fontsize=8, loc="upper left")
fig.tight_layout()
plt.show()

# %% [markdown]
# What the metrics compare (notebook 06 computes each by hand). RRA@15 is the fraction of
# camera *pairs* whose relative rotation is within 15°. In the canonical frame camera 0 is the
# identity in both sets, so the error of pair (0, i) is exactly the angle between camera i's
# predicted and true canonical rotations: the colour frustum against the black one above. And
# because every metric is relative, scoring against the world-frame truth (`views["R"]`) or
# the canonical truth gives the same numbers.

# %%
pair_err, pairs = pairwise_rotation_errors(out["R"].double(), R_true)
with_0 = pairs[:, 0] == 0
camera_err = torch.rad2deg(geodesic_angle(out["R"].double(), R_true))
print("pair (0, i) errors (deg):", pair_err[with_0].numpy().round(1))
assert torch.allclose(pair_err[with_0], camera_err[1:], atol=1e-4)
world = camera_metrics(out["R"], out["t"], views["R"], views["t"])
canonical = camera_metrics(out["R"], out["t"], R_true, t_true)
assert all(abs(world[k] - canonical[k]) < 1e-9 for k in world)

# %% [markdown]
# ## 5. Plain image files
#
# `predict_poses` takes any C images: a `(C, 3, H, W)` tensor or a list of images of any
# size (it resizes each to the model's 64 pixels and adjusts `K` exactly), with their pixel
# intrinsics. The model was trained on square crops centred on the object, so crop yours the
# same way. Here the five crops go out to PNG files and come back in, as photos would.

# %%
folder = Path(tempfile.mkdtemp())
for i, img in enumerate(images):
    Image.fromarray((img.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)).save(
        folder / f"view{i}.png"
    )
photos = [np.array(Image.open(p)) for p in sorted(folder.glob("view*.png"))]  # (64, 64, 3)
from_files = predict_poses(model, photos, K)
moved = torch.rad2deg(geodesic_angle(from_files["R"], out["R"]))
print(f"{len(photos)} files; rotations within {float(moved.max()):.2f}° of section 3's")
assert float(moved.max()) < 1.0  # only the 8-bit rounding of the files differs

# %% [markdown]
# ### A folder of photos: `predict`
#
# Before trying your own photos, know what the model has seen: only the synthetic renders of
# notebook 02 (procedural objects with photo textures, standing on a ground before a backdrop,
# rendered without noise or blur), never a real photograph. Real photos are outside all it was
# trained on, and its poses may be far off there; every score in these notebooks is measured
# on synthetic views.
#
# For photos as they come (whole frames of any size, no crops, no `K` at hand),
# `sparsepose-lite predict PHOTOS --out DIR` (in Python `sparsepose_lite.predict.
# predict_folder`) does the rest: it reads the files, finds each photo's `K` (from its EXIF,
# or from `--fov`, `--focal-px` or `--intrinsics`), crops around the object (from `--masks`,
# or the centred square, which it reports as a guess) and writes the poses as `cameras.json`,
# a COLMAP text model, nerfstudio's `transforms.json` and a picture, `cameras.png`. Its
# default method is the synchronised model. Here on five whole frames of the robot's
# sequence, copied as plain files with their masks, and the focal length the annotations
# give:

# %%
sequence_dir = SAMPLE / "robot/robot_s0_0000"
photo_dir, mask_dir = folder / "photos", folder / "masks"
photo_dir.mkdir(), mask_dir.mkdir()
chosen = [1, 3, 5, 7, 9]  # frame numbers
for n in chosen:
    shutil.copy(sequence_dir / f"images/frame{n:06d}.jpg", photo_dir)
    shutil.copy(sequence_dir / f"masks/frame{n:06d}.png", mask_dir)
annotated = load_category(SAMPLE, "robot")[0]
rows = [[f.frame_number for f in annotated.frames].index(n) for n in chosen]
focal = float(annotated.K[rows[0], 0, 0])
poses = predict_folder(photo_dir, focal_px=focal, masks=mask_dir, out=folder / "poses")
print(poses.method, [c.file.name for c in poses.cameras])
print("written:", sorted(p.name for p in (folder / "poses").iterdir()))
m = camera_metrics(poses.R, poses.t, annotated.R[rows], annotated.t[rows])
print("against the annotations:", {k: round(v, 2) for k, v in m.items()})
display(IPythonImage(filename=str(folder / "poses/cameras.png"), width=640))

# %% [markdown]
# As in section 3, few pairs are right: the model, not the tool, is what limits them here
# (notebook 07). The poses it reports are those of the photos as stored: each `K` is the photo's
# own, in its pixels, and `R`, `t` are in the canonical frame of photo 0, as in section 3.
# Checked: photo 0 is the identity, and its `K` is the focal length given with the principal
# point at the photo's centre.

# %%
first = poses.cameras[0]
assert torch.allclose(
    torch.as_tensor(first.R, dtype=torch.float64), torch.eye(3, dtype=torch.float64), atol=1e-6
)
H, W = np.asarray(Image.open(first.file)).shape[:2]
assert np.allclose(
    np.asarray(first.K), [[focal, 0, (W - 1) / 2], [0, focal, (H - 1) / 2], [0, 0, 1]]
)

# %% [markdown]
# ## 6. Where to go next
#
# * `01_pose_parametrization`: rotations, quaternions, 6D, the geodesic distance, the
#   canonical frame, camera conventions;
# * `02_synthetic_scenes`: the synthetic world, its renderer and orbits, the CO3D format;
# * `03_coarse_regression`: the initial estimate piece by piece, with every shape, trained
#   live in two CPU minutes against the floors, and what it gets wrong as the views spread;
# * `04`: the second stage, the refiner;
# * `05_losses`: rotation residuals, Barron's robust loss, the loss SparsePose trains with;
# * `06_evaluation_and_baselines`: RRA, CC and t by hand, the floors, COLMAP and OpenCV;
# * `07_shipped_model_and_synchronisation`: what the shipped model can and cannot do, and
#   every view as the reference once;
# * `08_reproducing_the_paper`: each of the paper's figures beside ours, what matches, what
#   does not, and why;
# * `09_ground_yaw_search`: the ground yaw search, the package's own first stage (not the
#   paper's), built step by step, each of its priors switched off, and what breaks without a
#   ground.
#
# And the commands (`sparsepose-lite --help` lists them all):
#
# ```bash
# sparsepose-lite info                # versions, conventions, optional libraries found
# sparsepose-lite predict photos/ --fov 50 --out poses/   # your own photos (section 5)
# sparsepose-lite reproduce --quick   # test set, shipped model vs baselines, figures, report
# sparsepose-lite evaluate --data data/synthetic/sample --methods identity,sparsepose \
#     --views 3,5 --sequences 1 --out runs/eval_sample
# sparsepose-lite figures --results runs/eval_sample
# sparsepose-lite train --preset quick --out runs/quick   # train your own, on the CPU
# ```

# %% [markdown]
# ## Summary
#
# * `load_model(shipped_checkpoint())` gives the package's CPU-trained SparsePose; it departs
#   from the paper in its input pairing, its loss, its encoder, P and T, and its translation.
# * `predict_poses(model, images, K)` returns OpenCV world-to-camera poses in the canonical
#   frame (camera 0 = identity); `synchronise=True` uses every view as the reference once.
# * The metrics are relative: in the canonical frame, camera i's rotation error is the error
#   of the pair (0, i), and the world frame of the truth does not matter.
# * Any images of any size work, with their pixel intrinsics, cropped around the object;
#   `sparsepose-lite predict` (`predict_folder`) does the crops and the intrinsics for a
#   folder of photos and writes the poses in COLMAP's and nerfstudio's formats.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** Predict the poses of all 9 frames of the robot sequence (`num_views=9`) and store
# their RRA@15 against the truth as `rra_9`. Is it better or worse than with 5 views, and why
# might more views help a model that compares every view with view 0?

# %%
rra_9 = None  # your result here
rra_9 = reference_solution("00", "rra_9", rra_9, model=model, sample=SAMPLE)


def check_exercise_1(value):
    nine = CO3DDataset(SAMPLE, categories=["robot"], num_views=9, image_size=64, mode="eval")[0]
    pred = predict_poses(model, nine["images"], nine["K"])
    # RRA@15 from the pairs' errors, by hand
    err, _ = pairwise_rotation_errors(pred["R"].double(), nine["R"].double())
    assert abs(float(value) - float((err < 15).double().mean())) < 1e-9
    print("exercise 1: correct")


if rra_9 is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(rra_9)

# %% [markdown]
# **2.** Which of the five cameras of section 3 (one pass) does the model place worst? Store
# in `worst_camera` the index (1 to 4) of the camera whose canonical rotation is furthest from
# the truth, and look at its frustum in the figure of section 4.

# %%
worst_camera = None  # your answer here
worst_camera = reference_solution(
    "00", "worst_camera", worst_camera, R_pred=out["R"], R_true=R_true
)


def check_exercise_2(index):
    # from the pairs with camera 0: their errors are the cameras' errors (section 4)
    err, pairs = pairwise_rotation_errors(out["R"].double(), R_true)
    with_0 = pairs[:, 0] == 0
    assert int(index) == int(pairs[with_0][err[with_0].argmax(), 1])
    print("exercise 2: correct")


if worst_camera is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(worst_camera)
