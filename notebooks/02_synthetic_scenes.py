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
# # 02 · The synthetic world
#
# SparsePose is trained and evaluated on CO3D: videos of everyday objects, each with camera
# poses from COLMAP. CO3D is terabytes of video and needs a GPU; this package brings a synthetic
# stand-in that renders on a CPU and knows every camera, mask and depth exactly. This notebook
# tours it and writes a few sequences to disk in CO3D's own format.
#
# **What you will learn**
#
# 1. The object categories, and the fixed split into training and held-out categories.
# 2. The textures (photographs and patterns, also split) that make views distinguishable.
# 3. How the renderer works: one ray per pixel, cast against analytic primitives.
# 4. Orbits: hand-held "videos" around an object, and why their frame order says little.
# 5. Surroundings: a ground and a backdrop fixed in the world, and the ablation backgrounds.
# 6. The CO3D format on disk, written by `generate`, read back and checked against the truth.
#
# Everything comes from the installed package; no file is downloaded; about a minute on a CPU.

# %%
import gzip
import json
import math
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from sparsepose_lite import viz
from sparsepose_lite.cameras import (
    camera_centers,
    canonicalize,
    intrinsics_matrix,
    look_at,
    principal_ray_intersection,
    project,
    unproject,
)
from sparsepose_lite.data.co3d import load_category, load_depth, load_image, load_mask
from sparsepose_lite.data.dataset import CO3DDataset
from sparsepose_lite.data.generate import generate, sequence_seed
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.world import (
    BACKGROUNDS,
    CATEGORIES,
    TEST_CATEGORIES,
    TRAIN_CATEGORIES,
    make_sequence,
    render,
    sample_orbit,
    sample_scene,
)
from sparsepose_lite.world.textures import TEST_PHOTOS, TRAIN_PHOTOS, layer_names, texture_bank

torch.set_num_threads(2)
plt.rcParams["figure.dpi"] = 80


def room_for_titles(fig, per_row=0.22, fontsize=8):
    """Give each row of an image grid room for its titles, so they clear the row above."""
    rows = len({round(ax.get_position().y0, 3) for ax in fig.axes})
    fig.set_size_inches(fig.get_figwidth(), fig.get_figheight() + per_row * rows)
    for ax in fig.axes:
        ax.title.set_fontsize(fontsize)
    fig.tight_layout(pad=0.3, h_pad=0.6)


# %% [markdown]
# ## 1. Categories and their split
#
# An object is a handful (at most 12) of analytic primitives: boxes, cylinders, cones,
# spheres, ellipsoids, capsules. A *category* is a function that assembles them with random
# proportions: a mug is a body and a handle, a chair a seat, four legs and a back. Structure is
# asymmetric where it is natural (the mug's handle, the chair's back), so that views of an
# object are not ambiguous. Every object is scaled to a largest side of 1, centred at the
# origin, world **+z up**.
#
# As in CO3D's unseen-category protocol, the categories are split once and for all: 16 for
# training, 8 held out for testing. A model is only ever evaluated on shapes it has not seen.

# %%
print(f"{len(TRAIN_CATEGORIES)} train categories:", ", ".join(TRAIN_CATEGORIES))
print(f"{len(TEST_CATEGORIES)} test categories: ", ", ".join(TEST_CATEGORIES))
assert not set(TRAIN_CATEGORIES) & set(TEST_CATEGORIES)
assert set(CATEGORIES) == set(TRAIN_CATEGORIES) | set(TEST_CATEGORIES)
# every object of a category belongs to its category's side of the split (and so wears
# that side's textures, section 2), whatever the seed
for c in CATEGORIES:
    want = "test" if c in TEST_CATEGORIES else "train"
    assert {sample_scene(c, seed).split for seed in (0, 1)} == {want}, c

# the same (category, seed) is the same object; another seed, another instance
s0, s0_again, s1 = sample_scene("chair", 0), sample_scene("chair", 0), sample_scene("chair", 1)
assert torch.equal(s0.prims.lo, s0_again.prims.lo) and not torch.equal(s0.prims.lo, s1.prims.lo)
print("scene splits:", sample_scene("mug", 0).split, "/", sample_scene("robot", 0).split)

# %% [markdown]
# One instance of every category, rendered from the same camera (plain background, so only
# the object shows). Train categories first, then the held-out ones.

# %%
S = 64
fov = math.radians(50)
K_one = intrinsics_matrix(
    S / 2 / math.tan(fov / 2), S / 2 / math.tan(fov / 2), (S - 1) / 2, (S - 1) / 2
)
el, az = math.radians(25), math.radians(35)
eye = 2.0 * torch.tensor([[math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]])
R_one, t_one = look_at(eye, torch.zeros(1, 3))

gallery = [
    render(sample_scene(c, 0, background="plain"), K_one[None], R_one, t_one, S)["rgb"][0]
    for c in CATEGORIES
]
titles = [f"{c}" + ("\n(held out)" if c in TEST_CATEGORIES else "") for c in CATEGORIES]
fig, _ = viz.image_grid(torch.stack(gallery), ncols=8, titles=titles, size=1.25)
room_for_titles(fig, per_row=0.3)
plt.show()

# %% [markdown]
# ## 2. Textures
#
# A pose model, and COLMAP even more, needs surfaces that look different from different
# sides. Each primitive gets its own region of a photograph (the offline images that ship with
# scikit-image) or of a procedural pattern (fractal noise, Voronoi cells, wood grain, ...),
# fixed in the object's frame, with a per-face offset and sometimes a colour tint. Patterns are
# non-periodic: repeated small tiles gave COLMAP false wide-baseline matches in an early
# prototype. Photographs and patterns are split too: held-out categories wear textures no
# training object wears.

# %%
assert not set(TRAIN_PHOTOS) & set(TEST_PHOTOS)
assert not set(layer_names("train")) & set(layer_names("test"))
bank = {split: texture_bank(split, 32)[0] for split in ("train", "test")}  # (3, L * 32, 32)
layers = {split: b.reshape(3, -1, 32, 32).permute(1, 0, 2, 3) for split, b in bank.items()}
print(
    {split: tuple(v.shape) for split, v in layers.items()}, "(layers, 3, 32, 32); finest level 512"
)
for split in ("train", "test"):
    fig, _ = viz.image_grid(layers[split], ncols=9, titles=layer_names(split), size=1.0)
    fig.suptitle(f"{split} textures", fontsize=10)
    room_for_titles(fig, fontsize=7)
    fig.tight_layout(pad=0.3, h_pad=0.6, rect=(0, 0, 1, 0.93))
    plt.show()

# %% [markdown]
# ## 3. The renderer: one ray per pixel
#
# `render(scene, K, R, t, image_size)` is a ray caster. For the pixel `(u, v)` (OpenCV pixel
# centres at integers) the ray starts at the camera centre `o = -R^T t` and runs along
# `d = R^T K^{-1} (u, v, 1)`. Because `d` has camera-frame z equal to 1, the ray parameter `s`
# of a point `o + s d` *is* its camera-frame depth. Each ray is intersected in closed form with
# every primitive (quadrics and slabs); the nearest hit is shaded (texture times a Lambertian
# light plus ambient), and misses continue to the ground plane or the backdrop. All rays of
# a batch are cast together, in chunks, with no per-pixel Python.
#
# We render one frame of a chair sequence and follow the rays of one image row: from the
# image (left) to a top view of the world (middle), where each ray ends at its hit point,
# computed from the depth map as `o + depth * d`.

# %%
seq = make_sequence("chair", seed=3, n_frames=100, image_size=S)
frame = seq.render([0])
K0, R0, t0 = frame["K"][0].double(), frame["R"][0].double(), frame["t"][0].double()
uv_obj, _ = project(torch.zeros(1, 3, dtype=torch.float64), K0, R0, t0)
row = int(round(float(uv_obj[0, 1])))  # the row through the object's centre

us = torch.arange(0, S, 2, dtype=torch.float64)
uv_row = torch.stack([us, torch.full_like(us, row)], -1)
depth_row = frame["depth"][0, 0, row, ::2].double()
hits = unproject(uv_row, depth_row, K0, R0, t0)  # o + depth * d
on_object = frame["mask"][0, 0, row, ::2]
origin = camera_centers(R0, t0)

fig, axs = plt.subplots(1, 3, figsize=(11, 3.4))
axs[0].imshow(frame["rgb"][0].permute(1, 2, 0))
axs[0].axhline(row, color="yellow", lw=1)
axs[0].set_title("frame 0, the traced row in yellow", fontsize=9)
axs[0].set_axis_off()
for h, obj in zip(hits, on_object, strict=True):
    end = h if obj else origin + 4.0 * (h - origin) / (h - origin).norm()  # cut long rays
    axs[1].plot(
        [origin[0], end[0]], [origin[1], end[1]], color="tab:orange" if obj else "0.75", lw=0.8
    )
axs[1].scatter(
    hits[on_object, 0],
    hits[on_object, 1],
    s=8,
    color="tab:red",
    zorder=3,
    label="hits on the object",
)
axs[1].scatter([origin[0]], [origin[1]], marker="^", color="k", label="camera centre")
axs[1].add_patch(
    plt.Rectangle((-0.5, -0.5), 1, 1, fill=False, ls="--", color="tab:blue", label="object's box")
)
axs[1].set_aspect("equal")
axs[1].set_xlim(-3, 3), axs[1].set_ylim(-3, 3)
axs[1].legend(fontsize=7, loc="lower left")
axs[1].set_title("top view (world x, y): rays of that row", fontsize=9)
im = axs[2].imshow(frame["depth"][0, 0], cmap="viridis")
axs[2].set_title("depth = ray parameter s (camera z)", fontsize=9)
axs[2].set_axis_off()
fig.colorbar(im, ax=axs[2], fraction=0.046)
fig.tight_layout()
plt.show()

# %% [markdown]
# What the figure shows, checked: hit points on the object lie inside its unit box and
# project back to their own pixels at their own depth; the other rays end on the ground plane
# or on the backdrop sphere.

# %%
obj_hits = hits[on_object]
assert on_object.sum() > 3 and (obj_hits.abs() <= 0.5 + 1e-3).all()
uv_back, z_back = project(obj_hits, K0, R0, t0)
assert torch.allclose(uv_back, uv_row[on_object], atol=1e-3)
assert torch.allclose(z_back, depth_row[on_object], rtol=1e-5)
surr = seq.scene.surroundings
other = hits[~on_object]
on_ground = (other[:, 2] - surr.ground_z).abs() < 1e-3
on_backdrop = (other.norm(dim=-1) - surr.radius).abs() < 1e-2 * surr.radius
assert (on_ground | on_backdrop).all()
print(
    f"row {row}: {int(on_object.sum())} rays hit the object, {int(on_ground.sum())} the ground, "
    f"{int(on_backdrop.sum())} the backdrop (radius {surr.radius:.1f})"
)

# %% [markdown]
# Exact depth means exact 3D: unprojecting the object's pixels of a few frames gives points
# of one and the same surface, in the world frame. Below, those points (from 3 frames) with the
# orbit's cameras.

# %%
views = seq.render([0, 33, 66])
cloud = []
vv, uu = torch.meshgrid(
    torch.arange(S, dtype=torch.float64), torch.arange(S, dtype=torch.float64), indexing="ij"
)
for i in range(3):
    m = views["mask"][i, 0]
    uv = torch.stack([uu[m], vv[m]], -1)
    cloud.append(
        unproject(
            uv,
            views["depth"][i, 0][m].double(),
            views["K"][i].double(),
            views["R"][i].double(),
            views["t"][i].double(),
        )
    )
cloud = torch.cat(cloud)
assert (cloud.abs() <= 0.5 + 1e-3).all()

orbit = seq.orbit
fig, (ax,) = viz.subplots_3d(1, size=4.0)
viz.plot_points(ax, cloud[::3], color="tab:red", size=1.0)
every = list(range(0, 100, 7))
viz.plot_frustums(
    ax,
    orbit.R[every],
    orbit.t[every],
    orbit.K[every],
    orbit.image_size,
    scale=0.35,
    color=plt.cm.viridis(np.linspace(0, 1, len(every))),
)
viz.set_axes_equal(ax, torch.cat([cloud, camera_centers(orbit.R, orbit.t).double()]))
ax.set_title(
    f"chair seq: every 7th camera, object from 3 depth maps ({len(cloud)} pts)", fontsize=9
)
plt.show()

# %% [markdown]
# ## 4. Orbits
#
# A CO3D video is a person walking around an object with a phone. `sample_orbit(seed)` draws
# that: an arc of 180° to 360° (either direction, random start), walked at uneven speed; an
# elevation that wanders between 5° and 45°; a distance that breathes; a look-at point jittered
# off the object's centre; a little roll; a field of view of 40° to 60°. So the *index* of a
# frame, or the spacing of two indices, says little about the poses, and a model cannot score
# by predicting "evenly spaced on a circle".


# %%
def orbit_stats(o):
    c = camera_centers(o.R.double(), o.t.double())
    elev = torch.rad2deg(torch.asin(c[:, 2] / c.norm(dim=-1)))
    azim = torch.atan2(c[:, 1], c[:, 0])
    steps = torch.rad2deg(torch.remainder(torch.diff(azim) + math.pi, 2 * math.pi) - math.pi)
    return c, elev, steps


fig, axs = plt.subplots(1, 3, figsize=(11, 3.2))
for seed in range(3):
    o = sample_orbit(seed, n_frames=100, image_size=S)
    c, elev, steps = orbit_stats(o)
    arc = float(steps.sum())
    viz.plot_centers_xy(
        axs[0],
        c,
        color=f"C{seed}",
        annotate=False,
        connect=True,
        size=6,
        label=f"seed {seed}: arc {arc:.0f}°",
    )
    axs[0].scatter(c[:1, 0], c[:1, 1], color=f"C{seed}", marker="*", s=120, zorder=4)
    axs[1].plot(elev, color=f"C{seed}")
    axs[2].plot(steps.abs(), color=f"C{seed}")
    p = principal_ray_intersection(o.R.double(), o.t.double())
    print(
        f"seed {seed}: arc {arc:7.1f}°, "
        f"elevation {float(elev.min()):4.1f}..{float(elev.max()):4.1f}°, "
        f"fov {o.fov_deg:.1f}°, principal rays meet {float(p.norm()):.3f} from the object's centre"
    )
    assert 180 - 1 <= abs(arc) <= 360 + 1
    assert 5 - 1e-3 <= float(elev.min()) and float(elev.max()) <= 45 + 1e-3
    assert float(p.norm()) < 0.1
axs[0].set_title("camera centres from above (★ = frame 0)", fontsize=9)
axs[0].legend(fontsize=7)
axs[1].set_title("elevation (deg) against frame index", fontsize=9)
axs[2].set_title("azimuth step between frames (deg)", fontsize=9)
for ax in axs[1:]:
    ax.set_xlabel("frame index")
fig.tight_layout()
plt.show()

# %% [markdown]
# The orbit is a function of time `τ ∈ [0, 1]`, so asking for more frames gives a denser video
# of the same motion, not a longer one:

# %%
o10, o100 = sample_orbit(7, n_frames=10), sample_orbit(7, n_frames=100)
assert torch.allclose(
    camera_centers(o10.R, o10.t)[[0, -1]], camera_centers(o100.R, o100.t)[[0, -1]], atol=1e-4
)

# %% [markdown]
# ## 5. Surroundings
#
# In CO3D the room is visible behind the object and turns in the image as the camera moves,
# a strong cue to how far it moved. The synthetic world has the same: a photo-textured ground
# plane with a soft contact shadow, and a panoramic backdrop (3 to 5 photographs on a distant
# sphere, like the walls of a room), both fixed in the world and new for every sequence.
# Two ablation backgrounds remove the cue: `"plain"` (one colour) and `"random"` (a different
# photo crop in every frame, glued to the screen).

# %%
frames = [0, 30, 60]
rows = {
    bg: make_sequence("chair", seed=3, n_frames=100, image_size=S, background=bg).render(frames)
    for bg in BACKGROUNDS
}
grid = torch.cat([rows[bg]["rgb"] for bg in BACKGROUNDS])
fig, _ = viz.image_grid(
    grid, ncols=3, titles=[f"{bg}, frame {f}" for bg in BACKGROUNDS for f in frames], size=1.5
)
room_for_titles(fig)
plt.show()

for bg, out in rows.items():
    bg_px = ~out["mask"]
    print(
        f"{bg:6s}: background depth range "
        f"{float(out['depth'][bg_px].min()):.2f}..{float(out['depth'][bg_px].max()):.2f}"
    )
assert (rows["world"]["depth"] > 0).all()  # every ray hits something in the world
for bg in ("plain", "random"):
    assert (rows[bg]["depth"][~rows[bg]["mask"]] == 0).all()  # nothing behind: CO3D's "no depth"
# the object itself is rendered identically in front of any background
m = rows["world"]["mask"]
assert torch.equal(m, rows["plain"]["mask"])
assert torch.allclose(rows["world"]["rgb"] * m, rows["plain"]["rgb"] * m, atol=1e-5)
# plain: one colour per frame
plain_bg = rows["plain"]["rgb"][0][:, ~m[0, 0]]
assert float(plain_bg.std(dim=1).max()) < 1e-5

# %% [markdown]
# ## 6. The CO3D format on disk
#
# `sparsepose-lite generate` (or `generate()` from Python) writes sequences exactly as CO3D v2
# stores them: per category a gzipped JSON list of frame annotations, one of sequence
# annotations, set lists, and per sequence folders of images, masks and depth maps. Cameras
# are stored CO3D's way (PyTorch3D row vectors, NDC intrinsics); the loader converts them back
# to OpenCV with the functions of notebook 01. So the same loader reads real CO3D.
#
# We write one held-out category, two sequences of 10 frames at 64×64, into a temporary folder.

# %%
tmp = tempfile.TemporaryDirectory()
root = Path(tmp.name) / "world"
summary = generate(
    root,
    split="test",
    sequences_per_category=2,
    frames=10,
    image_size=S,
    seed=0,
    categories=["robot"],
    workers=1,
    progress=False,
)
print(summary["sequences"], "sequences,", summary["frames"], "frames written")
files = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())
print(len(files), "files, for example:")
for f in files[:3] + [f for f in files if "frame000001" in f][:4] + files[-2:]:
    print("  ", f)

# %% [markdown]
# The annotations are plain gzipped JSON; here is the first frame's entry:

# %%
with gzip.open(root / "robot" / "frame_annotations.jgz", "rt") as fh:
    annotations = json.load(fh)
entry = annotations[0]
print(
    json.dumps(
        {k: entry[k] for k in ("sequence_name", "frame_number", "image", "mask", "depth")}, indent=1
    )
)
vp = entry["viewpoint"]
print(
    "viewpoint:",
    {k: (np.round(v, 4).tolist() if k != "intrinsics_format" else v) for k, v in vp.items()},
)
# NDC, isotropic: the principal point of a centred camera is NDC 0, and the focal length is
# in units of half the shorter image side (checked against the pixel focal below)
assert vp["intrinsics_format"] == "ndc_isotropic"
assert np.allclose(vp["principal_point"], 0.0, atol=1e-6)

# %% [markdown]
# Read it back with the loader and compare with the world's exact ground truth: the cameras
# (through the PyTorch3D conversion and back), the images (lossless PNG), the masks and the
# depth maps (16-bit float, so about 3 significant digits).

# %%
sequences = load_category(root, "robot")
print([f"{s.sequence_name}: {len(s)} frames" for s in sequences])
s_idx = sequences[0]
truth = make_sequence("robot", sequence_seed(0, "robot", 0), n_frames=10, image_size=S)
assert math.isclose(vp["focal_length"][0] * S / 2, float(truth.orbit.K[0, 0, 0]), rel_tol=1e-5)
assert torch.allclose(torch.as_tensor(s_idx.R), truth.orbit.R.double(), atol=1e-5)
assert torch.allclose(torch.as_tensor(s_idx.t), truth.orbit.t.double(), atol=1e-5)
assert torch.allclose(torch.as_tensor(s_idx.K), truth.orbit.K.double(), atol=1e-3)

rendered = truth.render([0, 5])
for j, i in enumerate([0, 5]):
    rec = s_idx.frames[i]
    img = torch.from_numpy(load_image(root / rec.image_path).astype(np.float32) / 255).permute(
        2, 0, 1
    )
    assert (img - rendered["rgb"][j]).abs().max() <= 1 / 255 + 1e-6  # 8-bit rounding only
    mask = torch.from_numpy(load_mask(root / rec.mask_path))
    assert torch.equal(mask > 0.5, rendered["mask"][j, 0])
    depth = torch.from_numpy(load_depth(root / rec.depth_path, rec.depth_scale_adjustment))
    assert torch.allclose(depth, rendered["depth"][j, 0], rtol=1e-3)
print("cameras, images, masks and depths read back match the renderer")

# %% [markdown]
# Finally the training-side view: `CO3DDataset` draws C frames of a sequence (here RelPose's
# evaluation protocol: evenly spaced indices, shuffled with a fixed seed), crops each around
# its object
# mask, adjusts `K` for the crop, and gives the poses both as stored and in the canonical
# frame of notebook 01.

# %%
dataset = CO3DDataset(root, num_views=5, image_size=S, mode="eval")
sample = dataset[0]
print({k: tuple(v.shape) for k, v in sample.items() if isinstance(v, torch.Tensor)})
print("frames drawn:", sample["frame_indices"].tolist())
assert torch.allclose(sample["R_canonical"][0], torch.eye(3), atol=1e-5)
R_c, t_c = canonicalize(sample["R"].double(), sample["t"].double())
assert torch.allclose(sample["R_canonical"].double(), R_c, atol=1e-5)
assert torch.allclose(sample["t_canonical"].double(), t_c, atol=1e-5)
fig, _ = viz.image_grid(
    sample["images"], titles=[f"frame {i}" for i in sample["frame_indices"].tolist()], size=1.3
)
room_for_titles(fig)
plt.show()
tmp.cleanup()

# %% [markdown]
# ## Summary
#
# * 24 procedural categories, 16 for training and 8 held out; held-out categories also wear
#   held-out textures. Objects have size 1, stand at the origin, world +z up.
# * The renderer casts one ray per pixel, `o + s d` with `d = R^T K^{-1}(u, v, 1)`, so `s` is
#   the camera-frame depth; depth maps unproject to exact 3D points.
# * Orbits imitate hand-held videos: 180° to 360° arcs at uneven speed, wandering elevation
#   and distance, jittered target and roll, so frame indices say little about poses.
# * Surroundings (ground and backdrop) are fixed in the world and turn with the orbit;
#   `"plain"` and `"random"` backgrounds remove that cue for ablations.
# * `generate` writes CO3D v2's layout with exact cameras; `load_category` and `CO3DDataset`
#   read it (and real CO3D) back, and the round trip is exact up to 8-bit and float16 rounding.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** Using only `K`, `R`, `t` and the depth map of `views` (section 3), compute the world
# point seen at pixel `(u, v) = (40, 30)` of view 1, as `my_world_point` (a `(3,)` tensor).
# Hint: `x_cam = depth * K^{-1} (u, v, 1)`, then undo `R` and `t`.

# %%
my_world_point = None  # your answer here
my_world_point = reference_solution("02", "my_world_point", my_world_point, views=views)


def check_exercise_1(p):
    d = views["depth"][1, 0, 30, 40].double()
    ref = unproject(
        torch.tensor([[40.0, 30.0]], dtype=torch.float64),
        d[None],
        views["K"][1].double(),
        views["R"][1].double(),
        views["t"][1].double(),
    )[0]
    assert torch.allclose(torch.as_tensor(p, dtype=torch.float64), ref, atol=1e-4)
    print("exercise 1: correct")


if my_world_point is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(my_world_point)

# %% [markdown]
# **2.** Write `arc_of(seed)`: the signed total azimuth (degrees) swept by `sample_orbit(seed)`
# with 100 frames, from its camera centres. The check compares with this notebook's
# `orbit_stats` for seeds 0..9 and checks that every arc lies in the promised range.

# %%
arc_of = None  # your function here
arc_of = reference_solution("02", "arc_of", arc_of)


def check_exercise_2(fn):
    for seed in range(10):
        _, _, steps = orbit_stats(sample_orbit(seed, n_frames=100))
        ref = float(steps.sum())
        assert abs(float(fn(seed)) - ref) < 0.5, (seed, fn(seed), ref)
        assert 179 <= abs(ref) <= 361
    print("exercise 2: correct")


if arc_of is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(arc_of)

# %% [markdown]
# **3.** The field of view is drawn per sequence. Write `fov_from_K(K, H, W)` that returns
# the field of view (degrees) across the shorter image side from an intrinsics matrix; the
# check compares with `Orbit.fov_deg` for a few orbits and image sizes.

# %%
fov_from_K = None  # your function here
fov_from_K = reference_solution("02", "fov_from_K", fov_from_K)


def check_exercise_3(fn):
    for seed, size in ((0, 64), (1, (48, 80)), (2, 128)):
        o = sample_orbit(seed, n_frames=2, image_size=size)
        H, W = o.image_size
        assert abs(float(fn(o.K[0], H, W)) - o.fov_deg) < 1e-3
    print("exercise 3: correct")


if fov_from_K is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(fov_from_K)
