"""Features trained to match: a small CNN trained contrastively on the world's correspondences.

A lever of log section 18. The world gives exact correspondences for free (every frame's depth
and camera): for a pixel of view a, the pixel of view b that sees the same 3D point. A small
CNN (the shape of the encoder's feature branch: two stride-2 stages, a feature map at 1/4 of
the crop) is trained so that the feature of a pixel is nearer, by cosine similarity, to its
correspondence's feature than to any other pixel of view b (InfoNCE over all pixels of b,
both directions), on pairs of train-category views up to the whole orbit apart, with
photometric augmentation of each view. It is then scored by the probe of
``correspondence_probe.py`` on the same development sequences of the held-out categories,
beside the shipped encoder.

    python docs/experiments/matching_features.py [--minutes 20] [--pool 96] [--out FILE]

Quoted in ``docs/learnability.md`` section 18.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

sys.path.insert(0, str(Path(__file__).parent))
from correspondence_probe import (  # noqa: E402
    correspondences,
    crop_views,
    model_encoders,
    probe_table,
)

from sparsepose_lite.data.dataset import stable_hash  # noqa: E402
from sparsepose_lite.model import shipped_checkpoint  # noqa: E402
from sparsepose_lite.world import TRAIN_CATEGORIES, make_sequence  # noqa: E402

#: Seeds of the training pool (train categories only; disjoint from the probe's).
TRAIN_SEED = 47_011


class MatchNet(nn.Module):
    """``images (N, 3, S, S)`` -> ``features (N, D, S/4, S/4)`` (and ``None`` for the global
    vector, so that the probe reads it as it reads an encoder)."""

    def __init__(self, dim: int = 64, width: int = 64) -> None:
        super().__init__()

        def block(i: int, o: int, stride: int) -> nn.Sequential:
            return nn.Sequential(nn.Conv2d(i, o, 3, stride, 1), nn.GroupNorm(8, o), nn.GELU())

        self.net = nn.Sequential(
            block(3, width // 2, 1), block(width // 2, width, 2), block(width, width, 1),
            block(width, 2 * width, 2), block(2 * width, 2 * width, 1),
            nn.Conv2d(2 * width, dim, 1),
        )  # fmt: skip

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, None]:
        return self.net(images), None


def photometric(images: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Per-view brightness, contrast, colour gain and noise (each view on its own)."""
    N = images.shape[0]
    u = lambda *s: torch.rand(*s, generator=gen)
    gain = (0.7 + 0.6 * u(N, 1, 1, 1)) * (0.85 + 0.3 * u(N, 3, 1, 1))
    mean = images.mean((1, 2, 3), keepdim=True)
    out = (images - mean) * (0.7 + 0.6 * u(N, 1, 1, 1)) + mean
    out = out * gain + 0.1 * (u(N, 1, 1, 1) - 0.5)
    out = out + 0.02 * u(N, 1, 1, 1) * torch.randn(images.shape, generator=gen)
    return out.clamp(0, 1)


def training_pool(sequences: int, frames: int, size: int) -> list[dict]:
    """``sequences`` train-category sequences, ``frames`` views of each spread over the orbit."""
    pool = []
    for i in range(sequences):
        cat = TRAIN_CATEGORIES[i % len(TRAIN_CATEGORIES)]
        seq = make_sequence(cat, stable_hash(f"{TRAIN_SEED}/{cat}/{i}") & 0x7FFFFFFF)
        start = (7 * i) % 100
        pool.append(
            crop_views(seq, [(start + k * 100 // frames) % 100 for k in range(frames)], size)
        )
    return pool


def info_nce(fa, fb, ia, uv_b, tau: float) -> torch.Tensor:
    """Cross-entropy of each query of ``fa (D, h, w)`` over every pixel of ``fb``, upsampled to
    the crop, with the pixel nearest to its correspondence as the target."""
    S = int(math.isqrt(fb.numel() // fb.shape[0])) * 4
    up = lambda f: F.interpolate(f[None], size=(S, S), mode="bilinear", align_corners=False)[0]
    qa = F.normalize(up(fa).reshape(fa.shape[0], -1)[:, ia], dim=0)
    kb = F.normalize(up(fb).reshape(fb.shape[0], -1), dim=0)
    target = uv_b.round().long().clamp(0, S - 1)
    return F.cross_entropy((qa.T @ kb) / tau, target[:, 1] * S + target[:, 0])


def train(net: MatchNet, pool: list[dict], minutes: float, lr: float, queries: int) -> int:
    """Train until ``minutes`` have passed; the number of steps made."""
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    gen = torch.Generator().manual_seed(0)
    start, step = time.monotonic(), 0
    while time.monotonic() - start < 60 * minutes:
        loss = 0.0
        for _ in range(4):  # pairs per step
            v = pool[int(torch.randint(len(pool), (1,), generator=gen))]
            a, b = torch.randperm(v["rgb"].shape[0], generator=gen)[:2].tolist()
            feats = net(photometric(v["rgb"][[a, b]], gen))[0]
            for x, y, fx, fy in ((a, b, feats[0], feats[1]), (b, a, feats[1], feats[0])):
                ix, uv, _ = correspondences(v, x, y, queries, gen)
                if ix.numel():
                    loss = loss + info_nce(fx, fy, ix, uv, 0.07) / 8
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        if step % 100 == 0:
            print(f"step {step}: loss {float(loss.detach()):.3f}", flush=True)
    return step


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=20.0, help="training time")
    p.add_argument("--pool", type=int, default=96, help="training sequences rendered")
    p.add_argument("--frames", type=int, default=12, help="views per training sequence")
    p.add_argument("--size", type=int, default=64, help="crop side, pixels")
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--queries", type=int, default=256, help="correspondences per view pair")
    p.add_argument("--sequences", type=int, default=3, help="probe: per held-out category")
    p.add_argument("--out", default=None, help="save the trained network's state dict here")
    args = p.parse_args(argv)
    torch.manual_seed(0)
    t0 = time.monotonic()
    pool = training_pool(args.pool, args.frames, args.size)
    print(f"rendered {len(pool)} training sequences in {time.monotonic() - t0:.0f} s", flush=True)
    net = MatchNet()
    steps = train(net, pool, args.minutes, args.lr, args.queries)
    print(f"trained {steps} steps in {args.minutes:g} min")
    if args.out:
        torch.save(net.state_dict(), args.out)
    net.eval()
    encoders = {"shipped": model_encoders(shipped_checkpoint())["shipped"], "matching": net}
    for radius in (2.0, 4.0):
        probe_table(encoders, args.sequences, args.size, radius, 400)


if __name__ == "__main__":
    main()
