"""The resample gap: the ground yaw search and its view head on frames rendered at the head's
size against frames rendered larger and downsampled to it (``docs/learnability.md``, section
18(d)).

    python docs/experiments/resample_gap.py [MODEL ...] [--sequences 4] [--views 3,5,9]
        [--scales 1,2,4] [--photo]

Each ``MODEL`` is a ``model.pt`` with a search stage (default: the shipped checkpoint). For
each render scale ``s`` the development sequences of the held-out categories (dataset seed
``31337 + C``, which no test set uses) are rendered at ``64 * s`` pixels and downsampled to 64
by :func:`sparsepose_lite.data.crops.resize_frames` (antialiased; ``K`` follows), the way a
photo reaches the model; ``--photo`` adds frames rendered at 128, downsampled, blurred and
saved as JPEG (:func:`sparsepose_lite.data.views.photo_frames`). The search's poses
(``search_pose_sets(model, refine=False)``, ``"init"``) are scored on these full frames
(:func:`sparsepose_lite.evaluation.heldout_metrics`): RRA@15, RRA@30 and CC@0.2, means over
C. The view head's own medians (:func:`sparsepose_lite.train.view_head.view_head_metrics`:
the up direction's error, the foot's at 64 px, the mask IoU) on frames of new held-out
sequences drawn the same way show where a gap comes from. Prints markdown tables.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from sparsepose_lite.data.crops import resize_frames
from sparsepose_lite.data.views import photo_frames
from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.evaluation.heldout import search_pose_sets
from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.train.view_head import view_head_metrics

SEED = 31_337
"""The development sequences' dataset seed is ``SEED + C`` (the test sets use ``10_000 + C``)."""
HEAD_SEED = 31_337
"""The view head metrics' batch seed (training evaluates with 5_000)."""


def downsampled(pose_sets, size: int, photo: bool):
    """``pose_sets`` on the batch's frames downsampled to ``size`` (and, with ``photo``,
    through :func:`photo_frames` with a fixed seed)."""

    def run(batch, generator):
        B, C, _, H, W = batch["images"].shape
        images, K = resize_frames(batch["images"].reshape(B * C, 3, H, W), batch["K"], (size, size))
        if photo:
            images = photo_frames(images, np.random.default_rng([SEED, B, C]))
        images = images.reshape(B, C, 3, size, size).float()
        return pose_sets({**batch, "images": images, "K": K.float()}, generator)

    return run


def search_scores(model, scale: int, photo: bool, views, sequences: int) -> dict[str, float]:
    """RRA@15, RRA@30, CC@0.2 of the search (means over ``views``) at one render scale."""
    size = model.search.head.image_size
    inner = search_pose_sets(model, refine=False)
    sets = downsampled(lambda b, g: {"": inner(b, g)["init"]}, size, photo)
    per_c = [
        heldout_metrics(sets, (C,), sequences, size * scale, seed=SEED + C, full_frames=True)
        for C in views
    ]
    return {k: sum(m[k] for m in per_c) / len(per_c) for k in ("rra@15", "rra@30", "cc@0.2")}


def conditions(scales, photo: bool) -> list[tuple[str, int, bool]]:
    """``(name, render scale, photo)`` of each row."""
    rows = [
        ("rendered at 64" if s == 1 else f"rendered at {64 * s}, downsampled", s, False)
        for s in scales
    ]
    return rows + ([("rendered at 128, downsampled, blur + JPEG", 2, True)] if photo else [])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("models", nargs="*", default=[str(shipped_checkpoint())])
    ap.add_argument("--sequences", type=int, default=4, help="sequences per held-out category")
    ap.add_argument("--views", default="3,5,9")
    ap.add_argument("--scales", default="1,2,4", help="render scales (times 64)")
    ap.add_argument("--photo", action="store_true", help="add blurred JPEG frames")
    ap.add_argument("--head-sequences", type=int, default=64, help="for the view head metrics")
    args = ap.parse_args(argv)
    views = tuple(int(v) for v in args.views.split(","))
    rows = conditions([int(s) for s in args.scales.split(",")], args.photo)
    for path in args.models:
        model = load_model(path)
        if model.search is None:
            raise SystemExit(f"{path}: no search stage (sparsepose-lite train --stage view-head)")
        model.eval()
        print(f"\n{path}\n")
        print("| frames | RRA@15 | RRA@30 | CC@0.2 | up° | foot px | mask IoU |")
        print("|---|---:|---:|---:|---:|---:|---:|")
        for name, scale, photo in rows:
            head = view_head_metrics(
                model.search.head, args.head_sequences, HEAD_SEED, (scale,), float(photo)
            )
            m = search_scores(model, scale, photo, views, args.sequences)
            cells = [f"{100 * m[k]:.1f}" for k in ("rra@15", "rra@30", "cc@0.2")]
            cells += [
                f"{head[k]:.{d}f}" for k, d in (("up_deg", 2), ("foot_px64", 2), ("mask_iou", 3))
            ]
            print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
