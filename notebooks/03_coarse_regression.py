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
# # 03 · The initial estimate: regressing poses from global features
#
# SparsePose works in two stages. The first (paper, Sec. 3.1) looks at each image once, turns
# it into one vector, lets the C vectors exchange information in a transformer, and regresses a
# rotation and a translation for every view. The second stage (notebook 04) refines that
# estimate. This notebook builds the first stage piece by piece and trains one live, on the
# synthetic world, in under a CPU minute, then repeats that run with the controls that say
# where its accuracy comes from.
#
# **What you will learn**
#
# 1. The path from C images to C poses, with the shape of every tensor on the way: the
#    encoder's global vectors, the per-view index embedding, `T_init` and its skip connection,
#    the quaternion and translation heads.
# 2. Why the first view is the reference: camera 0 is the identity by definition, and the
#    loss compares the other cameras in that canonical frame.
# 3. How to train the initializer on short arcs of the world, and how to tell whether it has
#    learned anything: its held-out accuracy against two floors that never look at the images,
#    and against the same run on a random encoder, and on each view encoded alone.
# 4. What it gets wrong as the views spread beyond what it was trained on: the signed angle of
#    the turn between two views.
#
# > **Departures from the paper.** The model here is built from the package's shipped `quick`
# > configuration, which departs from the paper in five ways (section 1 reads each from the
# > checkpoint's config): a 64-pixel CNN trained from scratch replaces DINO ViT-B/8 at 224
# > pixels; each view is stacked with the reference view as one 6-channel input
# > (`encoder_input="paired"`; the paper encodes each image alone); the robust kernel is off
# > (`robust_loss=False`); the refiner samples P = 64 points over T = 4 steps (the paper: 1,000
# > points, 10 steps; the refiner is not used in this notebook); and the translation head's
# > output is read as an offset from the camera that looks at the canonical centre
# > (`init_translation="look_at"`, section 1). `T_init` is also smaller than the paper's (2
# > layers of width 256; the paper's table: 4 of 768, DINO's width). The live model reuses
# > the shipped checkpoint's encoder, frozen, and trains only `T_init`, the index embedding
# > and the heads, on short arcs. That is *not* the paper's frozen DINO: DINO was pretrained
# > elsewhere, without poses, while this encoder was trained end to end with the pose loss,
# > on this world's train categories, beside the shipped model's own `T_init` (the model
# > card, `sparsepose_lite/checkpoints/MODEL_CARD.md`). Its global vectors already carry each
# > view's pose relative to the reference, and the live run learns to read them out; the
# > controls of section 3 measure how much of its accuracy is the encoder's.
#
# Everything comes from the installed package; about two minutes on a 2-core CPU.

# %%
import math
import time

import matplotlib.pyplot as plt
import numpy as np
import torch

from sparsepose_lite.baselines import PoseProblem, get_method
from sparsepose_lite.cameras import camera_centers, canonicalize
from sparsepose_lite.data.dataset import (
    OnTheFlyDataset,
    collate,
    sample_frame_indices,
    to_model_batch,
)
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.metrics import aggregate_metrics, camera_metrics
from sparsepose_lite.model import SparsePose, get_preset, load_model, shipped_checkpoint
from sparsepose_lite.model.initializer import free_cameras
from sparsepose_lite.rotations import (
    geodesic_angle,
    quaternion_to_matrix,
    random_rotations,
    rotation_axes,
    signed_yaw,
)
from sparsepose_lite.world import TEST_CATEGORIES, TRAIN_CATEGORIES, sample_orbit

torch.set_num_threads(1)  # small batches: one thread is as fast, and fair to a shared machine
torch.manual_seed(0)
plt.rcParams["figure.dpi"] = 80
notebook_start = time.perf_counter()

# %% [markdown]
# ## 1. From C images to C poses, shape by shape
#
# The model config comes from the shipped checkpoint. Switching the refiner off
# (`init_only=True`, the paper's ablation 1) leaves the initial estimate alone. Its encoder is
# the checkpoint's, frozen; everything after the encoder starts from random weights.

# %%
shipped = load_model(shipped_checkpoint())
ship_cfg = shipped.cfg
print(
    f"shipped config: encoder {ship_cfg.encoder} at {ship_cfg.image_size} px "
    f"({ship_cfg.encoder_input} input), robust loss {ship_cfg.robust_loss}, "
    f"P = {ship_cfg.n_points} points, T = {ship_cfg.refine_steps} steps, "
    f"translation {ship_cfg.init_translation}"
)
assert (ship_cfg.encoder, ship_cfg.image_size, ship_cfg.encoder_input) == ("cnn", 64, "paired")
assert (ship_cfg.robust_loss, ship_cfg.n_points, ship_cfg.refine_steps) == (False, 64, 4)
assert ship_cfg.init_translation == "look_at"  # the departures box, read from the config
paper = get_preset("paper")
print(
    f"T_init: {ship_cfg.init_layers} layers of width {ship_cfg.init_dim} "
    f"(the package's `paper` preset: {paper.init_layers} of {paper.init_dim})"
)
assert (ship_cfg.init_layers, ship_cfg.init_dim, paper.init_layers, paper.init_dim) == (
    2,
    256,
    4,
    768,
)

cfg = ship_cfg.replace(init_only=True, freeze_encoder=True)
# the init-only encoder has no feature-map head (nothing samples the map)
encoder_state = {
    k: v for k, v in shipped.encoder.state_dict().items() if not k.startswith("to_features.")
}


def live_model(seed=0):
    """The shipped encoder, frozen, and a freshly initialised ``T_init`` and heads."""
    torch.manual_seed(seed)
    m = SparsePose(cfg, load_encoder_weights=False)
    m.encoder.load_state_dict(encoder_state)
    return m


model = live_model()
init = model.initializer
n_trained = sum(p.numel() for p in model.parameters() if p.requires_grad)
n_frozen = sum(p.numel() for p in model.encoder.parameters())
print(f"trained here: {n_trained / 1e6:.2f} M parameters; frozen encoder: {n_frozen / 1e6:.2f} M")

# %% [markdown]
# The test images come from the world's held-out categories, which no part of the model has
# seen, and from *short arcs*: each sequence's C = 7 views are drawn from 15 consecutive frames
# of its 100-frame orbit (the widest turn between two of its views is printed below). The same
# sequences serve every measurement here and the choices the research log made (there is no
# separate validation split), so they are held out from training, not from tuning.
# `heldout_dataset` renders the same sequences every time; `to_model_batch` gives the poses in
# the canonical frame (notebook 01).

# %%
print("train categories:", ", ".join(TRAIN_CATEGORIES))
print("held-out categories:", ", ".join(TEST_CATEGORIES))
assert not set(TRAIN_CATEGORIES) & set(TEST_CATEGORIES)


def heldout_batch(window, sequences=4, C=7):
    """The held-out sequences of ``window`` frames (``None``: the whole orbit), as one
    model batch, with their categories."""
    ds = heldout_dataset(C, sequences, cfg.image_size, frame_window=window)
    samples = collate([ds[i] for i in range(len(ds))])
    return to_model_batch(samples, "cpu"), samples["category"]


test15, test15_cats = heldout_batch(15)
images, mask = test15["images"][:2], test15["mask"][:2]  # two sequences to follow by hand
B, C = mask.shape
print("images", tuple(images.shape), " mask", tuple(mask.shape))
spread = geodesic_angle(test15["R"][:, :, None], test15["R"][:, None]).flatten(1).amax(1)
spread = torch.rad2deg(spread)  # per sequence, the widest angle between two of its views
print(f"widest turn within a sequence: {float(spread.min()):.0f}–{float(spread.max()):.0f}°")

# %% [markdown]
# **The encoder.** Each view is stacked with view 0 as a 6-channel image (the paired input;
# the paper feeds each image alone) and reduced to one *global* vector. Then a learnable
# **index embedding** `p_i` is added, one vector per position in the list: the only way
# `T_init` can tell the reference (position 0) from the other views, since attention itself
# ignores order.

# %%
with torch.no_grad():
    paired = torch.cat([images, images[:, :1].expand_as(images)], dim=2)
    print("paired input", tuple(paired.shape), "-> flattened", tuple(paired[mask].shape))
    _, glob = model.encoder(paired[mask])
    print("global vectors", tuple(glob.shape))
    f_glob = glob.reshape(B, C, -1)  # E(I_i): (B, C, 256)
    p = init.index_embedding[:C]
    print("index embedding p", tuple(p.shape))
    f = init.proj(f_glob) + p  # f_i = E(I_i) + p_i
    print("tokens f", tuple(f.shape))

# %% [markdown]
# **`T_init` and its skip connection.** A transformer lets every token attend to the others,
# so each view's vector can be compared with the reference's. The skip, `g_i = T_init(f)_i +
# f_i` (paper, Eq. 2), keeps each view's own vector in the output.

# %%
with torch.no_grad():
    attended = init.transformer.norm(
        init.transformer.encoder(f, src_key_padding_mask=~mask)
    )  # T_init(f)
    g = attended + f
    print("T_init(f)", tuple(attended.shape), " g = T_init(f) + f", tuple(g.shape))
    assert torch.allclose(g, init.transformer(f, mask), atol=1e-6)

# %% [markdown]
# **The heads.** One MLP, `N_init`, maps each `g_i` to 7 numbers: 4 for a quaternion, 3 for a
# translation. The quaternion is offset by the identity `(1, 0, 0, 0)` before it is normalised
# (a small departure: an untrained head then predicts rotations near `I`, a harmless start)
# and turned into a rotation matrix. The translation is read as an offset from `e_z - R e_z`,
# the camera with rotation `R` that looks at the canonical centre `(0, 0, 1)` from distance 1
# (`init_translation="look_at"`; the paper regresses `t` directly). Camera 0 is not
# predicted at all: in the canonical frame it is `R = I, t = 0` by definition.

# %%
with torch.no_grad():
    out7 = init.head(g)
    print("N_init(g)", tuple(out7.shape))
    q = torch.nn.functional.normalize(out7[..., :4] + torch.tensor([1.0, 0, 0, 0]), dim=-1)
    R = quaternion_to_matrix(q)
    print("quaternion q", tuple(q.shape), " rotation R", tuple(R.shape))
    e_z = torch.tensor([0.0, 0.0, 1.0])
    t = out7[..., 4:] + e_z - R[..., :, 2]
    print("translation t", tuple(t.shape))
    free = free_cameras(mask)  # camera 0 (and padding) are not free
    R = torch.where(free[..., None, None], R, torch.eye(3))
    t = torch.where(free[..., None], t, torch.zeros(3))
    R_pkg, t_pkg, _ = init(f_glob, mask)
assert torch.allclose(R, R_pkg, atol=1e-5) and torch.allclose(t, t_pkg, atol=1e-5)
assert torch.equal(R_pkg[:, 0], torch.eye(3).expand(B, 3, 3))  # the reference: the identity
print("by hand = PoseInitializer; camera 0 of each sequence is the identity")

# %% [markdown]
# Each step above is one line of `PoseInitializer.forward`; the assertion checks that the
# package computes exactly this. With `t` read as an offset, even an untrained model's
# cameras sit at distance 1 from `(0, 0, 1)` when the offset is 0 (exercise 1 proves it).

# %% [markdown]
# ## 2. The reference view and the loss in the canonical frame
#
# Poses are only defined up to a choice of world frame, so SparsePose predicts them in a frame
# fixed by the images: camera 0's frame, scaled so that camera 0 is at distance 1 from the
# point nearest all principal rays (`canonicalize`, notebook 01). Any list of views has its
# own canonical frame, and changing which view comes first changes every target.

# %%
ds1 = heldout_dataset(5, 1, cfg.image_size, frame_window=15)
one = ds1[0]  # world-frame poses R, t of one held-out sequence
Rc, tc = canonicalize(one["R"].double(), one["t"].double())
assert torch.allclose(Rc.float(), one["R_canonical"], atol=1e-5)
order = [2, 0, 1, 3, 4]  # view 2 as the reference
Rc2, tc2 = canonicalize(one["R"][order].double(), one["t"][order].double())
I3 = torch.eye(3, dtype=Rc.dtype)
assert torch.allclose(Rc[0], I3, atol=1e-6) and float(tc[0].norm()) < 1e-6
print("camera 0 in its own canonical frame: R = I, t = 0")
print(
    f"angle of view 1 from the reference: {math.degrees(float(geodesic_angle(Rc[1], I3))):.1f}° "
    f"with view 0 first, {math.degrees(float(geodesic_angle(Rc2[2], I3))):.1f}° with view 2 first"
)

# %% [markdown]
# The loss (notebook 05) compares each free camera's prediction with its canonical target:
# the distance between unit quaternions for the rotation, `||t - t_gt||²` for the translation,
# averaged over the free cameras (camera 0 and padded views are excluded). With the robust
# kernel off, as in the shipped config, the residuals are averaged as they are.

# %%
with torch.no_grad():
    out = model(test15)  # the whole model (encoder, initializer), untrained after the encoder
    loss, logs = model.loss_fn(out, test15)
print(
    f"untrained: loss {float(loss):.3f} (rotation {logs['rot_init']:.3f}, translation "
    f"{logs['trans_init']:.3f}); mean rotation error {logs['rot_deg_init']:.1f}°"
)

# %% [markdown]
# ## 3. Training it live
#
# **The data.** 192 training sequences, rendered once, from the 16 train categories: each a new
# object with 9 views from a 15-frame arc. The encoder is frozen, so its output for a given
# pair of images never changes; it is computed once, for three choices of reference per
# sequence, and training reads those vectors. Each step draws 16 sequences, a reference, and
# C in 3..9 other views in random order; their targets are canonicalised for that list.
# `cache_features` also serves the controls below, which feed the encoder each view alone.

# %%
N_SEQ, N_REF, V = 192, 3, 9
t0 = time.perf_counter()
train_ds = OnTheFlyDataset(
    split="train", num_views=V, image_size=cfg.image_size, length=N_SEQ, mode="train",
    seed=0, frame_window=15,
)  # fmt: skip
train = [train_ds[i] for i in range(N_SEQ)]


def encoder_input(images, pairing, ref=0):
    """The encoder's input for the views ``images (V, 3, H, W)``: each stacked with view
    ``ref`` (``"paired"``, as the model does), alone (``"single"``, 3 channels, the paper's
    input) or stacked with itself (``"self"``: each view alone, through a 6-channel encoder)."""
    if pairing == "single":
        return images
    other = images if pairing == "self" else images[ref : ref + 1].expand_as(images)
    return torch.cat([images, other], dim=1)


def cache_features(encoder, pairing="paired"):
    """Global vectors ``(N_SEQ, N_REF, V, 256)`` of the training views, ``[n, r, i]``: view
    i of sequence n with view r as the reference (the same for every r unless paired)."""
    out = torch.zeros(N_SEQ, N_REF, V, cfg.global_dim)
    with torch.no_grad():
        for n, s in enumerate(train):
            if pairing != "paired":  # no reference in the input: the same vectors for every r
                out[n] = encoder(encoder_input(s["images"], pairing))[1]
                continue
            for r in range(N_REF):
                out[n, r] = encoder(encoder_input(s["images"], pairing, r))[1]
    return out


feats = cache_features(model.encoder)
R_world = torch.stack([s["R"] for s in train]).double()
t_world = torch.stack([s["t"] for s in train]).double()
print(f"features {tuple(feats.shape)} of {N_SEQ} sequences in {time.perf_counter() - t0:.0f} s")

# the cached vectors are what the model computes: sequence 0, view 0 as the reference
with torch.no_grad():
    _, g0 = model.encode(train[0]["images"][None], torch.ones(1, V, dtype=torch.bool))
assert torch.allclose(g0[0], feats[0, 0], atol=1e-5)


def draw_batch(feats, gen, batch_size=16):
    """Cached global vectors ``(B, 9, 256)`` and canonical targets of a random batch: per
    sequence a reference r and C - 1 other views in random order (padded to 9)."""
    n = torch.randint(N_SEQ, (batch_size,), generator=gen)
    r = torch.randint(N_REF, (batch_size,), generator=gen)
    n_views = torch.randint(3, V + 1, (batch_size,), generator=gen)
    order = torch.zeros(batch_size, V, dtype=torch.long)
    for b in range(batch_size):
        others = torch.tensor([i for i in range(V) if i != r[b]])
        order[b] = torch.cat([r[b : b + 1], others[torch.randperm(V - 1, generator=gen)]])
    m = torch.arange(V)[None] < n_views[:, None]
    x = feats[n, r][torch.arange(batch_size)[:, None], order] * m[..., None]
    Rt, tt = canonicalize(R_world[n[:, None], order], t_world[n[:, None], order], m)
    return x, {"R": Rt.float(), "t": tt.float(), "mask": m}


# %% [markdown]
# **The floors.** On the same held-out sequences, two methods that never look at the images
# (notebook 06): `identity` puts every camera at one pose, so its RRA@15 is the share of
# pairs that are already within 15° of each other; `random` draws each camera from the
# world's camera prior. A model has learned something only where it beats both. On 15-frame
# arcs the identity floor is high, which is why 6-frame arcs (where it is higher still) would
# prove nothing.


# %%
def score(batch, cats, R, t):
    """RRA@15 as ``heldout_metrics`` computes it: per sequence, per category, then the mean."""
    recs = [
        {"category": c, **camera_metrics(R[b].double(), t[b].double(),
                                         batch["R"][b].double(), batch["t"][b].double())}
        for b, c in enumerate(cats)
    ]  # fmt: skip
    return aggregate_metrics(recs)["mean"]["rra@15"]


def floors(batch, cats):
    """RRA@15 of the identity and random floors on ``batch``."""
    out = {}
    for name in ("identity", "random"):
        Rs, ts = [], []
        for b in range(len(cats)):
            n = int(batch["mask"][b].sum())
            problem = PoseProblem(images=batch["images"][b, :n], K=batch["K"][b, :n], seed=b)
            res = get_method(name)(problem)
            Rs.append(res.R.float())
            ts.append(res.t.float())
        out[name] = score(batch, cats, torch.stack(Rs), torch.stack(ts))
    return out


floor15 = floors(test15, test15_cats)
print({k: f"{100 * v:.1f} %" for k, v in floor15.items()})
assert floor15["identity"] < 0.6  # under 60 %: there is room to show learning

with torch.no_grad():
    test15_glob = model.encode(test15["images"], test15["mask"])[1]  # frozen: computed once


def heldout_rra(m, test_glob):
    """Held-out RRA@15 of ``m``'s initializer on the cached test vectors."""
    m.eval()
    with torch.no_grad():
        R_, t_, _ = m.initializer(test_glob, test15["mask"])
    m.train()
    return score(test15, test15_cats, R_, t_)


# %% [markdown]
# **The loop.** Adam at the paper's learning rate (1e-4), gradients clipped at norm 1 as the
# package's training does, a fixed number of steps (so the result is the same on every
# machine, however fast), and the held-out score every so often. The batches depend only on
# the generator's seed, so every run below sees the same ones.


# %%
def train_live(m, feats, test_glob, steps, eval_at, seed=0):
    """Train ``m``'s initializer on cached vectors ``feats`` for ``steps`` steps.

    Returns:
        The held-out RRA@15 at each step of ``eval_at`` (and 0), and the loss of every step.
    """
    opt = torch.optim.Adam([p for p in m.parameters() if p.requires_grad], lr=1e-4)
    gen = torch.Generator().manual_seed(seed)
    curve, losses = {0: heldout_rra(m, test_glob)}, []
    m.train()
    for step in range(1, steps + 1):
        x, target = draw_batch(feats, gen)
        R_, t_, _ = m.initializer(x, target["mask"])
        loss, _ = m.loss_fn({"R_steps": R_[None], "t_steps": t_[None]}, target)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(m.initializer.parameters(), 1.0)
        opt.step()
        losses.append(float(loss.detach()))
        if step in eval_at:
            curve[step] = heldout_rra(m, test_glob)
    return curve, losses


STEPS = 1200
eval_at = [10, 25, 50, 100, 200, 400, 600, 800, 1000, 1200]
model = live_model()  # the same start whatever ran before
init = model.initializer
t0 = time.perf_counter()
curve, losses = train_live(model, feats, test15_glob, STEPS, eval_at)
train_seconds = time.perf_counter() - t0
print(f"{STEPS} steps in {train_seconds:.0f} s; held-out RRA@15 by step:")
print({k: round(100 * v, 1) for k, v in curve.items()})

# %%
fig, axs = plt.subplots(1, 2, figsize=(9, 3.2))
axs[0].plot(np.arange(1, STEPS + 1), losses, lw=0.6, alpha=0.5, label="one batch")
smooth = np.convolve(losses, np.ones(50) / 50, mode="valid")
axs[0].plot(np.arange(50, STEPS + 1), smooth, lw=1.5, label="mean of 50")
axs[0].set_yscale("log")
axs[0].set_xlabel("training step")
axs[0].set_ylabel("training loss")
axs[0].set_title("training loss (train categories)", fontsize=10)
axs[0].legend(fontsize=8)
axs[1].plot(list(curve), [100 * v for v in curve.values()], "o-", label="live model")
for (name, v), style in zip(floor15.items(), ("--", ":"), strict=True):
    axs[1].axhline(100 * v, color="k", ls=style, lw=1, label=f"{name} floor")
axs[1].set_ylim(0, 100)
axs[1].set_xlabel("training step")
axs[1].set_ylabel("held-out RRA@15 (%)")
axs[1].set_title("held-out categories, 15-frame arcs, C = 7", fontsize=10)
axs[1].legend(fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 0.1))
fig.tight_layout()
plt.show()

# %% [markdown]
# Before training, the heads predict rotations near the identity, so the model scores about
# the identity floor. Within a few hundred steps it is far above both floors, on categories it
# never saw. The frozen encoder does much of the work: it was trained, with the shipped
# model's own initializer, to put the relative pose of each view into its global vector, and
# what is learned here is to read it out (the controls below measure how much).
#
# The package's own scorer, `heldout_metrics`, renders the same sequences again and scores
# the whole model; it must agree with the cached evaluation above.

# %%
final = heldout_metrics(model, views=(7,), sequences=4, frame_window=15)
print(
    f"held-out RRA@15 after {STEPS} steps: {100 * final['rra@15']:.1f} % "
    f"(identity floor {100 * floor15['identity']:.1f} %, random {100 * floor15['random']:.1f} %)"
)
assert math.isclose(final["rra@15"], curve[STEPS], abs_tol=1e-6)
margin = final["rra@15"] - max(floor15.values())
assert margin > 0.15, margin  # at least 15 points above both floors

# %% [markdown]
# ### Controls: what the encoder brings, and the paired input
#
# The live run reads out an encoder that was trained for poses. Three controls repeat it,
# from the same fresh heads, on the same batches and held-out sequences, with other vectors:
#
# * **random encoder, paired**: a randomly initialised CNN of the same shape, frozen, fed each
#   view stacked with the reference. The gap to the live run is what the shipped encoder's
#   training brings.
# * **random encoder, single**: the same, each view alone (3 channels), the paper's input.
#   Beside the previous arm it compares the two inputs with nothing learned in the encoder.
# * **shipped encoder, each view alone**: the shipped encoder fed each view stacked with
#   itself (as view 0 always is), so that `T_init` has to compare per-view vectors, as in the
#   paper.
#
# Each arm caches its vectors once and trains for `CONTROL_STEPS` steps; the live run's
# score at that step is its own arm. The comparison is at this budget, a fraction of a CPU
# minute per arm on 192 sequences, and says nothing about longer training.

# %%
CONTROL_STEPS = 200  # the budget of every arm
assert CONTROL_STEPS in curve and bool(test15["mask"].all())  # 7 real views per sequence


def control_arm(pairing, random_encoder, seed=0):
    """The live run for ``CONTROL_STEPS`` steps on other vectors: the held-out RRA@15 curve."""
    if random_encoder:  # a randomly initialised CNN, frozen, with 3 input channels if single
        torch.manual_seed(seed)
        inputs = "single" if pairing == "single" else "paired"
        m = SparsePose(cfg.replace(encoder_input=inputs), load_encoder_weights=False)
    else:
        m = live_model(seed)
    with torch.no_grad():
        test_glob = torch.stack([m.encoder(encoder_input(x, pairing))[1] for x in test15["images"]])
    return train_live(m, cache_features(m.encoder, pairing), test_glob, CONTROL_STEPS,
                      [100, CONTROL_STEPS], seed)[0]  # fmt: skip


t0 = time.perf_counter()
controls = {
    "shipped encoder, paired (the live run)": curve[CONTROL_STEPS],
    "random encoder, paired": control_arm("paired", random_encoder=True)[CONTROL_STEPS],
    "random encoder, single": control_arm("single", random_encoder=True)[CONTROL_STEPS],
    "shipped encoder, each view alone": control_arm("self", random_encoder=False)[CONTROL_STEPS],
}
control_seconds = time.perf_counter() - t0
print(f"held-out RRA@15 after {CONTROL_STEPS} steps (the controls: {control_seconds:.0f} s):")
for name, v in {**controls, **{f"{k} floor": v for k, v in floor15.items()}}.items():
    print(f"  {name:40s} {100 * v:5.1f} %")
live_at_budget = controls.pop("shipped encoder, paired (the live run)")
for name, v in controls.items():
    assert live_at_budget - v > 0.2, name  # the trained, paired encoder: 20 points above each
    assert v < floor15["identity"] + 0.1, name  # and none lifts off the identity floor

# %% [markdown]
# No control leaves the identity floor at this budget, where the live run is far above it
# after the same steps. The live model's accuracy is the shipped encoder's, read out: a
# random encoder's vectors, paired or single, give `T_init` nothing it learns to use in these
# steps, and the shipped encoder given each view alone gives nothing either. Its pose
# information comes from seeing each view beside the reference, not from per-view vectors
# that `T_init` could compare.
#
# What the controls do *not* show is that the paired input beats the paper's single input
# when each encoder is trained: with random encoders the two inputs score alike here, and
# training an encoder takes longer than a notebook. The research log (`docs/learnability.md`,
# sections 2 and 3) trained both: every single-input run stayed at the identity floor, and
# the first run that learned used the paired input, but it also changed the loss and the
# length of the arcs, so the log does not isolate the input either. The package keeps the
# paired input because it is the variant that learned on a CPU, not because a comparison at
# equal training measured it better.

# %% [markdown]
# ## 4. What it gets wrong as the views spread
#
# The live model only ever saw views within 15 frames. Score it on wider arcs of the same
# held-out categories: 40 frames (about 72–144°) and the whole orbit.

# %%
wide = {15: (test15, test15_cats)}
for window in (40, None):
    wide[window] = heldout_batch(window)
preds = {}
model.eval()
with torch.no_grad():
    for window, (batch, _) in wide.items():
        preds[window] = model(batch)
by_window = {}
for window, (batch, cats) in wide.items():
    rra = score(batch, cats, preds[window]["R"], preds[window]["t"])
    by_window[window] = {"model": rra, **floors(batch, cats)}
    label = "the whole orbit" if window is None else f"{window} frames"
    cells = ", ".join(f"{k} {100 * v:5.1f} %" for k, v in by_window[window].items())
    print(f"{label:>15s}: {cells}")
assert by_window[None]["model"] < by_window[40]["model"] < by_window[15]["model"]

# %% [markdown]
# The score falls as the views spread. To see why, split each predicted rotation of a view
# relative to the reference into an axis and a *signed* angle, as notebook 07 does for the
# shipped model (`rotation_axes` points both axes up, so that the direction of the turn
# becomes the sign of the angle, `signed_yaw`). On an orbit, a view's rotation from the
# reference is close to a turn about the up direction, so the signed angle carries nearly all
# of it.

# %%
parts = {}  # per window: the true and predicted signed angles, and the axis error
for window, (batch, _) in wide.items():
    sel = free_cameras(batch["mask"])  # the views that are not the reference
    R_p, R_t = preds[window]["R"][sel], batch["R"][sel]
    cos = (rotation_axes(R_p) * rotation_axes(R_t)).sum(-1).clamp(-1, 1)
    parts[window] = [
        torch.rad2deg(x) for x in (signed_yaw(R_t), signed_yaw(R_p), torch.arccos(cos))
    ]
true_yaw, pred_yaw, axis_err = (torch.cat([v[k] for v in parts.values()]) for k in range(3))
# the widest turn from a reference to another view in the training data
R_rel = R_world[:, :, None] @ R_world[:, None, :N_REF].transpose(-1, -2)  # [n, i, r]
trained = float(torch.rad2deg(signed_yaw(R_rel)).abs().max())
print(f"widest turn from the reference in training: {trained:.0f}°")
bands = {
    "within the trained range": true_yaw.abs() <= trained,
    "beyond it": true_yaw.abs() > trained,
}
yaw_rows = {}
for name, sel in bands.items():
    err = (pred_yaw[sel] - true_yaw[sel] + 180) % 360 - 180
    yaw_rows[name] = {
        "views": int(sel.sum()),
        "axis within 20°": float((axis_err[sel] < 20).float().mean()),
        "signed angle within 15°": float((err.abs() < 15).float().mean()),
        "largest predicted |angle|": float(pred_yaw[sel].abs().max()),
        "turns the wrong way": float(
            (torch.sign(pred_yaw[sel]) != torch.sign(true_yaw[sel])).float().mean()
        ),
    }
    print(name, {k: round(v, 2) for k, v in yaw_rows[name].items()})

fig, ax = plt.subplots(figsize=(4.8, 4.2))
ax.scatter(true_yaw, pred_yaw, s=5, alpha=0.5, label="one view")
ax.plot([-180, 180], [-180, 180], "k--", lw=0.8, label="prediction = truth")
ax.axvspan(-trained, trained, color="C2", alpha=0.15, label="trained range")
ax.set_xlim(-180, 180)
ax.set_ylim(-180, 180)
ax.set_xlabel("true signed angle from the reference (deg)")
ax.set_ylabel("predicted signed angle (deg)")
ax.set_title("the live model, 15-frame to whole-orbit views", fontsize=10)
ax.legend(fontsize=8, loc="upper left")
fig.tight_layout()
plt.show()

# %% [markdown]
# Inside the range it was trained on, the predicted angle follows the truth. Beyond it, the
# predictions stay inside that range: the largest angle the model predicts for any view is
# about the largest it was trained on, so hardly a view past it is within 15°, and on the
# whole orbit the model scores no better than the random floor (all its cameras sit within
# about 60° of the reference, the poses of a short arc). A regressor trained on short arcs has
# no reason to output angles it was never asked for, and the evidence for a far angle (how
# the object's shape changes, rather than shared texture moving across the image) is weaker.
# The shipped model, trained on wider arcs for two hours, fails in a milder form of the same
# way (notebook 07, section 6: the axis right, the signed angle wrong). The refiner of
# notebook 04 starts from this estimate and corrects it locally, so it cannot repair a turn
# that is 100° short.

# %%
inside, beyond = yaw_rows["within the trained range"], yaw_rows["beyond it"]
assert inside["signed angle within 15°"] > 0.6  # mostly right where it was trained
assert beyond["signed angle within 15°"] < 0.1  # wrong past it
assert beyond["largest predicted |angle|"] < trained + 5  # never past the trained range
print(f"notebook so far: {time.perf_counter() - notebook_start:.0f} s")

# %% [markdown]
# ## Summary
#
# * The initializer turns each image into one global vector, adds an index embedding that
#   marks the reference, mixes the C vectors with `T_init` plus a skip connection, and
#   regresses a quaternion and a translation per view. Camera 0 is the identity by definition.
# * The targets are the cameras in the canonical frame of the list of views, so the loss
#   compares like with like whatever the world frame.
# * Trained for under a CPU minute on the shipped encoder, frozen, it beats the identity and
#   random floors on held-out categories by a wide margin on the arcs it was trained on. That
#   encoder was trained for poses: on a random encoder, paired or single, or on the shipped
#   encoder fed each view alone, the same run stays at the identity floor at the same budget.
# * As the views spread beyond those arcs its accuracy falls: the angle of the turn it
#   predicts stays within the range it was trained on.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** Write `look_at_t(R)`: for rotations `R (N, 3, 3)`, the translations `(N, 3)` of the
# cameras with those rotations that look at the canonical centre `(0, 0, 1)` from distance 1,
# what the translation head predicts when its output is zero. (Hint: the camera centre is
# `c = -R^T t`, and the camera looks along its `+z` axis, the third row of `R` in world
# coordinates.)

# %%
look_at_t = None  # your function here
look_at_t = reference_solution("03", "look_at_t", look_at_t)


def check_exercise_1(fn):
    Rs = random_rotations(50, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    ts = fn(Rs)
    centres = camera_centers(Rs, ts)
    to_centre = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64) - centres
    assert torch.allclose(to_centre.norm(dim=-1), torch.ones(50, dtype=torch.float64))
    assert torch.allclose(to_centre, Rs[:, 2, :], atol=1e-9)  # along the viewing direction
    print("exercise 1: correct")


if look_at_t is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(look_at_t)

# %% [markdown]
# **2.** How high is the identity floor on arcs of 6, 15 and 40 frames? For 30 orbits
# `sample_orbit(1000 + k, n_frames=100)` and C = 5 frames each,
# `sample_frame_indices(100, 5, np.random.default_rng(k), "random", window)`, compute the
# share of view pairs whose true relative rotation is under 15°, averaged over the orbits.
# Store `identity_floor = {6: ..., 15: ..., 40: ...}`. Why would a model's score on 6-frame
# arcs say little about what it has learned?

# %%
identity_floor = None  # your result here
identity_floor = reference_solution("03", "identity_floor", identity_floor)


def check_exercise_2(values):
    method = get_method("identity")
    for window in (6, 15, 40):
        rra = []
        for k in range(30):
            orbit = sample_orbit(1000 + k, n_frames=100)
            idx = sample_frame_indices(100, 5, np.random.default_rng(k), "random", window)
            idx = idx.tolist()
            res = method(PoseProblem(images=torch.zeros(5, 3, 8, 8), K=orbit.K[idx], seed=k))
            rra.append(camera_metrics(res.R, res.t, orbit.R[idx], orbit.t[idx])["rra@15"])
        assert math.isclose(float(values[window]), float(np.mean(rra)), abs_tol=1e-6), window
    print("exercise 2: correct")


if identity_floor is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(identity_floor)

# %% [markdown]
# **3.** The model predicts every view relative to the first one. Write
# `to_view0_frame(R, order)`: given rotations `R (C, 3, 3)` of the views listed in `order`
# (`R[j]` is view `order[j]`, and `order[0]`, the reference, is the identity), return the
# rotations of the views `0..C-1`, in that order, relative to view 0 (`R_i R_0^T`). Then it
# answers the question: how much do the live model's poses of one sequence change when another
# view is its reference?

# %%
to_view0_frame = None  # your function here
to_view0_frame = reference_solution("03", "to_view0_frame", to_view0_frame)


def check_exercise_3(fn):
    order = [3, 1, 4, 0, 2]
    R_world = one["R"].double()
    # round trip: the truth canonicalised with view 3 first, brought back to view 0's frame
    R_ref3, _ = canonicalize(R_world[order], one["t"].double()[order])
    assert torch.allclose(fn(R_ref3, order), Rc, atol=1e-6)
    # the live model, with view 0 first and with view 3 first
    with torch.no_grad():
        all5 = torch.ones(1, 5, dtype=torch.bool)
        a = model(one["images"][None], one["K"][None], all5)["R"][0]
        b = model(one["images"][order][None], one["K"][order][None], all5)["R"][0]
    change = torch.rad2deg(geodesic_angle(fn(b.double(), order), a.double()))
    print(f"the reference changed: views move by {float(change.max()):.1f}° at most")
    print("exercise 3: correct")


if to_view0_frame is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(to_view0_frame)
