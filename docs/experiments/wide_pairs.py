"""Two levers for the wide baselines, fine-tuned from the shipped weights (log section 14).

    python docs/experiments/wide_pairs.py OUT --init MODEL [--clusters] [--image-size 96]
        [--mix 6+40+0+0] [--lr 1e-4] [--steps 40000] [--minutes 40] [--resume]

``--clusters`` adds a sampling mode to the curriculum's mixes, the window ``-1``: the C views
come in two tight clusters (each within 6 consecutive frames), the second 15-45 frames after
the first (about 30-160 degrees of orbit), so every draw pairs easy short baselines with a wide
one between the clusters. It is patched into the data sampler here, for the experiment only;
DataLoader workers inherit the patch (fork). ``--image-size`` trains (and scores) at another
input side; the weights come from MODEL through ``convert.py`` first.
"""

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

import sparsepose_lite.data.dataset as dataset
from sparsepose_lite.train import get_run_preset, train
from sparsepose_lite.train.config import parse_curriculum

CLUSTER = -1
WIDTH, GAP = 6, (15, 45)
_original = dataset.sample_frame_indices


def cluster_indices(num_frames: int, C: int, rng: np.random.Generator) -> np.ndarray:
    """Sorted frames of two clusters of ``WIDTH`` frames, ``GAP`` frames apart."""
    k = int(rng.integers(max(1, C - WIDTH), min(C - 1, WIDTH) + 1))  # views in cluster 1
    gap = int(rng.integers(GAP[0], GAP[1] + 1))
    start = int(rng.integers(0, num_frames - gap - WIDTH + 1))
    a = start + rng.choice(WIDTH, size=k, replace=False)
    b = start + gap + rng.choice(WIDTH, size=C - k, replace=False)
    return np.sort(np.concatenate([a, b])).astype(np.int64)


def sample_frame_indices(num_frames, num_views, rng, protocol="uniform", frame_window=None):
    if protocol == "random" and isinstance(frame_window, tuple) and CLUSTER in frame_window:
        w = frame_window[int(rng.integers(len(frame_window)))]
        if w == CLUSTER:
            return cluster_indices(num_frames, num_views, rng)
        return _original(num_frames, num_views, rng, protocol, w or None)
    return _original(num_frames, num_views, rng, protocol, frame_window)


p = argparse.ArgumentParser()
p.add_argument("out")
p.add_argument("--init", required=True)
p.add_argument("--clusters", action="store_true")
p.add_argument("--image-size", type=int, default=64)
p.add_argument("--mix", default="6+40+0+0")
p.add_argument("--lr", type=float, default=1e-4)
p.add_argument("--steps", type=int, default=40000)
p.add_argument("--minutes", type=float, default=40)
p.add_argument("--resume", action="store_true")
a = p.parse_args()

out = Path(a.out)
init = a.init
if a.image_size != 64 and not a.resume:
    out.mkdir(parents=True, exist_ok=True)
    init = str(out / "init.pt")
    if not Path(init).exists():
        cmd = ["docs/experiments/convert.py", a.init, init, f"image_size={a.image_size}"]
        subprocess.run([sys.executable, *cmd], check=True)
if a.clusters:
    dataset.sample_frame_indices = sample_frame_indices
    mix = a.mix.replace("C", str(CLUSTER))  # "6+40+0+C": C = the cluster draw
else:
    mix = a.mix
curriculum = (
    ((0, tuple(int(v) for v in mix.split("+"))),) if "+" in mix else parse_curriculum(f"0:{mix}")
)
cfg = get_run_preset(
    "quick",
    model_overrides={"encoder_input": "paired", "robust_loss": False, "robust_scale_init": "auto"},
    steps=a.steps,
    lr=a.lr,
    lr_decay_step=a.steps,
    curriculum=curriculum,
    image_size=a.image_size,
    init_from=None if a.resume else init,
    eval_every=200,
    checkpoint_every=250,
)
if a.resume:  # the run's own config, as saved
    import json

    from sparsepose_lite.train import RunConfig

    cfg = RunConfig.from_dict(json.loads((out / "config.json").read_text()))
train(cfg, out, resume=a.resume, max_minutes=a.minutes, progress=False)
