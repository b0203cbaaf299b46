"""A learned comparison in place of the search's NCC: train it, then score it like the search
(``docs/learnability.md``, section 17, "a learned cross-view scorer"; measured, not kept).

    python docs/experiments/learned_yaw_scorer.py [MODEL] [--minutes 25] [--sequences 8]

``MODEL`` has a trained search stage (default: the shipped checkpoint); its view head gives every
frame's geometry and object mask, exactly as the search uses them. Each view's polar ground warp
(RGB and the valid-sample flag, :mod:`sparsepose_lite.search.polar`) goes through a small CNN with
circular padding along the angle axis (so its features turn with the ground); the pair's score at
every yaw hypothesis is the correlation of the two feature maps over that circular shift, divided
by the overlap. It is trained with cross-entropy on soft labels (a von Mises bump of 4 degrees
around the true relative yaw) on ordered pairs of 6 frames of new train-category sequences, for
``--minutes`` on one thread; then its log-scores replace the NCC's in the same joint inference,
and both are scored on the held-out sequences (full frames, RRA@15 / RRA@30 / CC@0.2, means over
C = 3, 5, 9). No centre-offset search for the learned scores: its features would have to be
recomputed at every offset (49 times the cost).
"""

from __future__ import annotations

import argparse
import math
import time

import torch
import torch.nn.functional as F
from torch import nn

from sparsepose_lite.data.views import view_batch
from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.search.joint import joint_yaw_bins
from sparsepose_lite.search.polar import (
    camera_yaw,
    ground_frames,
    polar_ground_points,
    poses_from_yaw,
    sample_polar,
)
from sparsepose_lite.world import TRAIN_CATEGORIES


class CircularConv(nn.Module):
    """3x3 convolution, circular along the angle axis, replicated along the radius."""

    def __init__(self, ci: int, co: int, dilation: int = 1) -> None:
        super().__init__()
        self.conv, self.pad = nn.Conv2d(ci, co, 3, dilation=dilation), dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.pad(x, (self.pad, self.pad, 0, 0), mode="circular")
        return self.conv(F.pad(x, (0, 0, self.pad, self.pad), mode="replicate"))


class LearnedYawScorer(nn.Module):
    def __init__(self, ch: int = 32, dim: int = 32) -> None:
        super().__init__()
        layers, c = [], 4
        for d in (1, 1, 2, 4):
            layers += [CircularConv(c, ch, d), nn.ReLU()]
            c = ch
        self.trunk = nn.Sequential(*layers)
        self.feat, self.conf = nn.Conv2d(ch, dim, 1), nn.Conv2d(ch, 1, 1)
        self.log_temp = nn.Parameter(torch.tensor(math.log(10.0)))

    def features(self, warp: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(N, 4, NR, NA)`` warps -> unit features weighted by a learned confidence."""
        h = self.trunk(warp)
        w = torch.sigmoid(self.conf(h)) * warp[:, 3:4]
        return F.normalize(self.feat(h), dim=1) * w, w[:, 0]

    def forward(self, fa, wa, fb, wb) -> torch.Tensor:
        """Logits ``(N, NA)`` of ``yaw_b - yaw_a``."""
        n_ang = fa.shape[-1]
        corr = torch.fft.irfft(
            torch.fft.rfft(fa, dim=-1) * torch.conj(torch.fft.rfft(fb, dim=-1)), n=n_ang, dim=-1
        )
        cnt = torch.fft.irfft(
            torch.fft.rfft(wa, dim=-1) * torch.conj(torch.fft.rfft(wb, dim=-1)), n=n_ang, dim=-1
        )
        return corr.sum((1, 2)) / cnt.sum(1).clamp_min(5.0) * self.log_temp.exp()


def warps(model, images: torch.Tensor, K: torch.Tensor) -> tuple[torch.Tensor, dict]:
    """Every view's RGB polar warp with its valid flag ``(C, 4, NR, NA)``, and the geometry."""
    cfg = model.search.cfg
    with torch.no_grad():
        geo = model.search.view_geometry(images, K)
    lo, hi, n = cfg.radii
    radii = torch.linspace(lo, hi, int(n), dtype=torch.float64)
    pts = polar_ground_points(ground_frames(geo["up"]), geo["foot"], radii, cfg.n_angles)
    chans = [
        sample_polar(images[:, c : c + 1].float(), K, pts, geo["object_prob"], cfg.object_threshold)
        for c in range(3)
    ]
    return torch.cat([torch.stack([v for v, _ in chans], 1), chans[0][1][:, None]], 1).float(), geo


def soft_labels(yaw: torch.Tensor, n_ang: int, sigma_deg: float = 4.0) -> torch.Tensor:
    c = torch.arange(n_ang, dtype=torch.float64) * (2 * math.pi / n_ang)
    return torch.softmax(
        torch.cos(yaw[:, None] - c[None]) / math.radians(sigma_deg) ** 2, -1
    ).float()


def train_scorer(model, minutes: float, seed: int = 0) -> LearnedYawScorer:
    torch.manual_seed(seed)
    scorer = LearnedYawScorer()
    opt = torch.optim.Adam(scorer.parameters(), lr=1e-3)
    t0, step = time.perf_counter(), 0
    while time.perf_counter() - t0 < 60 * minutes:
        loss = 0.0
        b = view_batch(TRAIN_CATEGORIES, model.search.cfg.image_size, 2, 6, seed, step)
        for s in range(2):
            sl = slice(6 * s, 6 * s + 6)
            w, _ = warps(model, b["images"][sl], b["K"][sl].double())
            yaw = camera_yaw(b["R"][sl].double())
            ia, ib = torch.meshgrid(torch.arange(6), torch.arange(6), indexing="ij")
            keep = ia != ib
            ia, ib = ia[keep], ib[keep]
            f, c = scorer.features(w)
            logits = scorer(f[ia], c[ia], f[ib], c[ib])
            target = soft_labels((yaw[ib] - yaw[ia]) % (2 * math.pi), logits.shape[-1])
            loss = loss - (target * torch.log_softmax(logits, -1)).sum(-1).mean() / 2
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
    print(f"trained {step} steps in {minutes} min", flush=True)
    return scorer.eval()


def learned_pose_sets(model, scorer):
    def pose_sets(batch, generator):
        B, C = batch["mask"].shape
        R_out, t_out = torch.eye(3).repeat(B, C, 1, 1), torch.zeros(B, C, 3)
        for b in range(B):
            n = int(batch["mask"][b].sum())
            w, geo = warps(model, batch["images"][b, :n], batch["K"][b, :n].double())
            with torch.no_grad():
                f, c = scorer.features(w)
                ia, ib = torch.meshgrid(torch.arange(n), torch.arange(n), indexing="ij")
                L = torch.log_softmax(
                    scorer(f[ia.flatten()], c[ia.flatten()], f[ib.flatten()], c[ib.flatten()]), -1
                )
            L = L.view(n, n, -1).double()
            L[torch.arange(n), torch.arange(n)] = 0.0
            yaw = joint_yaw_bins(L).double() * (2 * math.pi / L.shape[-1])
            R, t = poses_from_yaw(geo["up"], geo["foot"], yaw)
            R_out[b, :n], t_out[b, :n] = R.float(), t.float()
        return {"": (R_out, t_out)}

    return pose_sets


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default=str(shipped_checkpoint()))
    ap.add_argument("--minutes", type=float, default=25.0)
    ap.add_argument("--sequences", type=int, default=8)
    args = ap.parse_args()
    model = load_model(args.model)
    scorer = train_scorer(model, args.minutes)
    print("| scores | RRA@15 | RRA@30 | CC@0.2 |\n|---|---:|---:|---:|")
    for name, sets in (("learned (no offset search)", learned_pose_sets(model, scorer)),):
        m = heldout_metrics(sets, (3, 5, 9), args.sequences, image_size=64, full_frames=True)
        print(
            f"| {name} | "
            + " | ".join(f"{100 * m[k]:.1f}" for k in ("rra@15", "rra@30", "cc@0.2"))
            + " |"
        )


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
