"""The model's raw pairwise measurements by the true angle of the pair: how many are within
15 degrees, the angle it predicts, and whether its axis or its signed angle is wrong (the
numbers of ``docs/learnability.md`` sections 14a, 14c and 16a that the model card quotes).

    python docs/experiments/accuracy_by_angle.py [MODEL] [--views 3,5,9] [--sequences 8]

``MODEL`` defaults to the shipped checkpoint. Every pass of
:func:`sparsepose_lite.model.synchronise.all_reference_poses` measures ``M[r, i] ~ R_i R_r^T``
for every ordered pair of views; this tallies, per bin of the *true* relative angle, the
fraction of those measurements within 15 degrees, their median error, and the median
(quartiles) of the angle the model predicts. The second table splits each measurement into its
axis (turned to point up, so a flipped axis means a turn the wrong way) and its signed angle
about that axis. Held-out categories, whole orbit, uniform protocol, fixed seeds.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from sparsepose_lite.data.dataset import collate, to_model_batch
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.model.synchronise import all_reference_poses
from sparsepose_lite.rotations import geodesic_angle, rotation_axes, signed_yaw

EDGES = (0, 20, 40, 60, 90, 120, 150, 181)


def deg(Ra: torch.Tensor, Rb: torch.Tensor) -> torch.Tensor:
    return torch.rad2deg(geodesic_angle(Ra, Rb))


def pair_measurements(model, views, sequences: int) -> dict[str, np.ndarray]:
    """Per ordered pair of views ``(r, i)``, ``r != i``: the true and predicted angle, the
    error, the axis error (degrees), the signed-angle error and whether the turn's sign is
    wrong."""
    keys = ("true", "pred", "err", "axis_err", "yaw_err", "wrong_way")
    out: dict[str, list] = {k: [] for k in keys}
    for C in views:
        ds = heldout_dataset(C, sequences, model.cfg.image_size)
        gen = torch.Generator().manual_seed(1234 + C)
        for start in range(0, len(ds), 8):
            batch = collate([ds[i] for i in range(start, min(len(ds), start + 8))])
            mb = to_model_batch(batch, "cpu")
            with torch.no_grad():
                M, _ = all_reference_poses(model, mb["images"], mb["K"], mb["mask"], gen)
            R = mb["R"].float()  # (B, C, 3, 3), world-to-camera
            gt = R[:, None] @ R[:, :, None].transpose(-1, -2)  # gt[b, r, i] = R_i R_r^T
            off = ~torch.eye(C, dtype=torch.bool)
            eye = torch.eye(3).expand_as(gt)
            cos_axis = (rotation_axes(M) * rotation_axes(gt)).sum(-1).clamp(-1, 1)
            d = torch.rad2deg(signed_yaw(M) - signed_yaw(gt))
            values = {
                "true": deg(gt, eye),
                "pred": deg(M, eye),
                "err": deg(M, gt),
                "axis_err": torch.rad2deg(torch.arccos(cos_axis)),
                "yaw_err": (d + 180) % 360 - 180,
                "wrong_way": torch.sign(signed_yaw(M)) != torch.sign(signed_yaw(gt)),
            }
            for k, v in values.items():
                out[k].append(v[:, off].flatten())
    return {k: torch.cat(v).numpy() for k, v in out.items()}


def print_tables(m: dict[str, np.ndarray]) -> None:
    bins = [
        (lo, hi, (m["true"] >= lo) & (m["true"] < hi))
        for lo, hi in zip(EDGES[:-1], EDGES[1:], strict=True)
    ]
    print(
        f"{'true angle':>12} {'pairs':>6} {'<15 deg':>8} {'median err':>10}  predicted (quartiles)"
    )
    for lo, hi, sel in bins:
        if sel.any():
            q = np.percentile(m["pred"][sel], [25, 50, 75])
            print(
                f"{lo:>5}-{hi:<6} {sel.sum():>6} {100 * (m['err'][sel] < 15).mean():>7.1f}% "
                f"{np.median(m['err'][sel]):>9.1f}  {q[1]:6.1f} ({q[0]:5.1f}-{q[2]:5.1f})"
            )
    print("corr(true, predicted angle) =", round(float(np.corrcoef(m["true"], m["pred"])[0, 1]), 3))
    print()
    print("axis (pointed up) within 20 deg; signed angle within 15 deg; turns the wrong way (signs")
    print("differ; meaningless near 0 and 180 deg); signed-angle error of the right-way turns")
    print("(10/25/50/75/90 % quantiles)")
    for lo, hi, sel in bins:
        if sel.any():
            wrong = m["wrong_way"][sel]
            right = sel & ~m["wrong_way"]
            q = np.percentile(m["yaw_err"][right], [10, 25, 50, 75, 90]) if right.any() else []
            print(
                f"{lo:>5}-{hi:<6} axis {100 * (m['axis_err'][sel] < 20).mean():5.1f}%  "
                f"angle {100 * (np.abs(m['yaw_err'][sel]) < 15).mean():5.1f}%  "
                f"wrong way {100 * wrong.mean():5.1f}%  " + " ".join(f"{v:6.1f}" for v in q)
            )


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model", nargs="?", help="a model.pt (default: the shipped checkpoint)")
    p.add_argument("--views", default="3,5,9", help="the numbers of views C, e.g. 3,5,9")
    p.add_argument("--sequences", type=int, default=8, help="held-out sequences per category")
    a = p.parse_args(argv)
    model = load_model(a.model or shipped_checkpoint()).eval()
    views = [int(v) for v in a.views.split(",")]
    print_tables(pair_measurements(model, views, a.sequences))


if __name__ == "__main__":
    main()
