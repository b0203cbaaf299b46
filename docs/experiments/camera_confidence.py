"""Which of a learned method's own signals says that a camera is right: the candidates of the
per-camera confidence, scored on development sequences of the held-out categories
(``docs/learnability.md``, section 19, "How sure is a learned method of each camera").

    python docs/experiments/camera_confidence.py [MODEL] [--sequences 3] [--views 3,5,9]

``MODEL`` is a ``model.pt`` with a search stage (default: the shipped checkpoint). Sequences:
:func:`sparsepose_lite.data.heldout.heldout_dataset` with the seed ``31337 + C`` (no test set
uses it), ``--sequences`` per held-out category, views over the whole orbit and from 15-frame
windows. A camera is *right* when its rotation relative to at least half of the other cameras
is within 15 degrees of the truth (and, the second label, relative to camera 0, for cameras
1..C-1). For each method and candidate signal it prints the AUROC of the signal for both
labels, and for the first candidate (the confidence each method reports,
:mod:`sparsepose_lite.model.confidence`) the share of cameras above each threshold, the accuracy
above and below, and the threshold chosen: the lowest with at least 75 % of the cameras above
it right and under 50 % of those below.
"""

from __future__ import annotations

import argparse
import math

import torch

from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.model import load_model, predict_poses, shipped_checkpoint
from sparsepose_lite.model.confidence import (
    ground_confidence,
    last_step_update,
    reference_agreement,
    reference_angle_confidence,
)
from sparsepose_lite.model.searched_poses import search_poses
from sparsepose_lite.model.synchronise import all_reference_poses, synchronise_rotations
from sparsepose_lite.rotations import geodesic_angle

DEV_SEED = 31_337
WINDOWS = (None, 15)  # the whole orbit, 15-frame windows
THRESHOLDS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: The calibrated threshold: the lowest of THRESHOLDS with at least ABOVE of the cameras at or
#: above it right, and under BELOW of those below it.
ABOVE, BELOW = 0.75, 0.5


def pair_errors(R: torch.Tensor, R_gt: torch.Tensor) -> torch.Tensor:
    """``(C, C)`` degrees: the error of each relative rotation ``R_i R_j^T``."""
    rel = R[:, None] @ R[None].transpose(-1, -2)
    rel_gt = R_gt[:, None] @ R_gt[None].transpose(-1, -2)
    return torch.rad2deg(geodesic_angle(rel.double(), rel_gt.double()))


def labels(R: torch.Tensor, R_gt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per camera: right relative to most others ``(C,)``, and relative to camera 0 (NaN for
    camera 0)."""
    err = pair_errors(R, R_gt)
    C = err.shape[0]
    off = ~torch.eye(C, dtype=torch.bool)
    share = ((err < 15) & off).sum(1).double() / (C - 1)
    to0 = (err[:, 0] < 15).double()
    to0[0] = math.nan
    return (share >= 0.5).double(), to0


def crop_signals(model, sample, seed: int) -> dict[str, dict[str, torch.Tensor]]:
    """The candidates of ``sparsepose`` and ``sparsepose-sync`` on one crop sample, with the
    poses they score."""
    images, K = sample["images"], sample["K"]
    one = predict_poses(model, images, K, return_steps=True, seed=seed)
    mask = torch.ones(1, len(images), dtype=torch.bool)
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        M, _ = all_reference_poses(model, images[None], K[None].float(), mask, generator=gen)
        R_sync = synchronise_rotations(M, mask)
    res = torch.rad2deg(geodesic_angle(M, R_sync[:, None, :] @ R_sync[:, :, None].mT))[0]
    off = ~torch.eye(len(images), dtype=torch.bool)
    per_camera = [res[:, i][off[:, i]] for i in range(len(images))]  # the other passes'
    return {
        "sparsepose": {
            "R": one["R"],
            "angle from view 0": reference_angle_confidence(one["R"]),
            "-last update": -last_step_update(one["R_steps"]),
            "-total refinement": -torch.rad2deg(
                geodesic_angle(one["R_steps"][-1], one["R_steps"][0])
            ),
        },
        "init": {
            "R": one["R_steps"][0],
            "angle from view 0": reference_angle_confidence(one["R_steps"][0]),
        },
        "sparsepose-sync": {
            "R": R_sync[0],
            "reference agreement": reference_agreement(M, R_sync, mask)[0],
            "share within 15 deg": torch.stack([(d < 15).double().mean() for d in per_camera]),
            "-median residual": -torch.stack([d.median() for d in per_camera]),
            "angle from view 0": reference_angle_confidence(R_sync[0]),
        },
    }


def frame_signals(model, sample, seed: int) -> dict[str, dict[str, torch.Tensor]]:
    """The candidates of ``search`` and ``sparsepose-search`` on one full-frame sample."""
    out = search_poses(model, sample["images"], sample["K"], refine=True, seed=seed)
    conf = ground_confidence(out["agreement"])
    return {
        "search": {"R": out["R_steps"][0], "ground agreement": conf},
        "sparsepose-search": {
            "R": out["R"],
            "ground agreement": conf,
            "-last update": -last_step_update(out["R_steps"]),
        },
    }


def collect(model, views, sequences: int) -> dict[str, dict[str, list]]:
    """Every camera's signals and labels, per method, over ``views`` and :data:`WINDOWS`."""
    table: dict[str, dict[str, list]] = {}
    for C in views:
        for window in WINDOWS:
            kw = dict(seed=DEV_SEED + C, frame_window=window, image_size=model.cfg.image_size)
            crops = heldout_dataset(C, sequences, **kw)
            frames = heldout_dataset(C, sequences, full_frames=True, **{
                **kw, "image_size": model.search.cfg.image_size})  # fmt: skip
            for n in range(len(crops)):
                crop, frame = crops[n], frames[n]
                found = [(s, crop["R"]) for s in crop_signals(model, crop, n).items()]
                found += [(s, frame["R"]) for s in frame_signals(model, frame, n).items()]
                for (method, signals), R_gt in found:
                    rows = table.setdefault(method, {})
                    right, to0 = labels(signals.pop("R"), R_gt)
                    for key, value in {"right": right, "right to 0": to0, **signals}.items():
                        rows.setdefault(key, []).extend(value.double().tolist())
                    rows.setdefault("window", []).extend([str(window)] * C)
    return table


def auroc(score: torch.Tensor, label: torch.Tensor) -> float:
    """The probability that a right camera scores above a wrong one (ties count half)."""
    keep = ~torch.isnan(label)
    score, label = score[keep], label[keep].bool()
    pos, neg = score[label], score[~label]
    if len(pos) == 0 or len(neg) == 0:
        return math.nan
    greater = (pos[:, None] > neg[None]).double().mean()
    ties = (pos[:, None] == neg[None]).double().mean()
    return float(greater + ties / 2)


def report(table: dict[str, dict[str, list]]) -> None:
    """Print each method's AUROC per signal and window, and the calibration of the first."""
    for method, rows in table.items():
        right, to0 = torch.tensor(rows["right"]), torch.tensor(rows["right to 0"])
        window = rows["window"]
        signals = [k for k in rows if k not in ("right", "right to 0", "window")]
        print(f"\n{method}: {len(right)} cameras, {100 * right.mean():.1f} % right")
        for name in signals:
            s = torch.tensor(rows[name])
            cells = []
            for w in sorted(set(window)):
                keep = torch.tensor([x == w for x in window])
                cells.append(f"{w}: {auroc(s[keep], right[keep]):.3f}")
            print(
                f"  {name:<20} AUROC {auroc(s, right):.3f} (to camera 0 "
                f"{auroc(s, to0):.3f}; by window {', '.join(cells)})"
            )
        conf = torch.tensor(rows[signals[0]])
        chosen = None
        for th in THRESHOLDS:
            above = conf >= th
            acc_above = float(right[above].mean()) if above.any() else math.nan
            acc_below = float(right[~above].mean()) if (~above).any() else math.nan
            if chosen is None and acc_above >= ABOVE and acc_below < BELOW:
                chosen = th
            print(
                f"    {signals[0]} >= {th:.1f}: {100 * above.double().mean():5.1f} % of cameras, "
                f"{100 * acc_above:5.1f} % right above, {100 * acc_below:5.1f} % below"
            )
        print(f"  threshold: {chosen}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", nargs="?", default=str(shipped_checkpoint()))
    parser.add_argument("--sequences", type=int, default=3, help="per held-out category")
    parser.add_argument("--views", default="3,5,9")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    model = load_model(args.model)
    report(collect(model, [int(v) for v in args.views.split(",")], args.sequences))


if __name__ == "__main__":
    main()
