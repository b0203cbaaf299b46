"""Held-out evaluation during training (:func:`evaluate_model`, the ``metrics.csv`` rows) and
the learning-curve plot."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

from ..data.files import atomic_write_bytes
from .config import RunConfig


def to_model_batch(sample: dict[str, Any], device) -> dict[str, Any]:
    """A collated dataset batch -> the model's batch dict (canonical poses, ``mask``)."""
    return {
        "images": sample["images"].to(device, non_blocking=True),
        "K": sample["K"].to(device),
        "R": sample["R_canonical"].to(device),
        "t": sample["t_canonical"].to(device),
        "mask": sample["view_mask"].to(device),
    }


# ----------------------------------------------------------------------------- evaluation


def heldout_dataset(
    C: int,
    sequences: int,
    image_size: int = 64,
    n_frames: int = 100,
    split: str = "test",
    frame_window: int | None = None,
    seed: int | None = None,
):
    """The sequences :func:`evaluate_model` scores: ``sequences`` per category of ``split``, C
    views each, rendered on the fly with a fixed seed (``10_000 + C`` unless given).

    Views span the whole orbit (RelPose's uniform protocol), or, with ``frame_window``, are a
    fixed-seed random subset of that many consecutive orbit frames.
    """
    from ..data.dataset import OnTheFlyDataset
    from ..world import TEST_CATEGORIES, TRAIN_CATEGORIES

    cats = TEST_CATEGORIES if split == "test" else TRAIN_CATEGORIES
    return OnTheFlyDataset(
        split=split,
        num_views=C,
        image_size=image_size,
        length=sequences * len(cats),
        n_frames=n_frames,
        mode="eval",
        seed=10_000 + C if seed is None else seed,
        frame_window=frame_window,
        protocol="random" if frame_window else "uniform",
    )


def evaluate_model(
    model,
    cfg: RunConfig,
    device,
    views=None,
    sequences=None,
    split="test",
    frame_window: int | None = None,
    synchronise: bool = False,
) -> dict[str, float]:
    """Held-out metrics of ``model`` on the world's test categories (uniform protocol).

    For each C in ``views`` and each category, ``sequences`` sequences; metrics per sequence by
    :func:`sparsepose_lite.metrics.camera_metrics`, then averaged per category, then over
    categories, at the model's input side (``model.cfg.image_size``). Returns
    ``{"rra@15/C=3": ..., "rra@15": mean over C, ...}`` for the refined
    output and the initial estimate (``init_`` prefix). ``frame_window`` restricts the views to
    that many consecutive orbit frames (how a curriculum's current stage is scored).
    ``synchronise`` adds the metrics of multi-reference synchronisation (``sync_`` prefix;
    :mod:`sparsepose_lite.model.synchronise`).
    """
    import torch

    from ..data.dataset import collate
    from ..metrics import METRIC_KEYS, aggregate_metrics, camera_metrics
    from ..model.synchronise import synchronised_poses

    views = tuple(views or cfg.eval_views)
    sequences = int(sequences or cfg.eval_sequences)
    model_was_training = model.training
    model.eval()
    results: dict[str, float] = {}
    per_c: dict[str, list[float]] = {}
    # at the model's own input side (a RunConfig's default of 64 must not shrink a 96-px model)
    size = int(getattr(getattr(model, "cfg", None), "image_size", cfg.image_size))
    for C in views:
        ds = heldout_dataset(C, sequences, size, cfg.n_frames, split, frame_window)
        n = len(ds)
        records: dict[str, list] = {"final": [], "init": []}
        if synchronise:
            records["sync"] = []
        gen = torch.Generator(device="cpu").manual_seed(1234 + C)
        for start in range(0, n, 8):
            batch = collate([ds[i] for i in range(start, min(n, start + 8))])
            mb = to_model_batch(batch, device)
            with torch.no_grad():
                out = model(mb["images"], mb["K"], mb["mask"], generator=gen)
                poses = {"final": (out["R"], out["t"]), "init": (out["R_init"], out["t_init"])}
                if synchronise:
                    sync = synchronised_poses(model, mb["images"], mb["K"], mb["mask"], gen)
                    poses["sync"] = (sync["R"], sync["t"])
            for b in range(len(batch["category"])):
                for name, (R, t) in poses.items():
                    m = camera_metrics(
                        R[b].double().cpu(),
                        t[b].double().cpu(),
                        mb["R"][b].double().cpu(),
                        mb["t"][b].double().cpu(),
                    )
                    records[name].append({"category": batch["category"][b], **m})
        for name, recs in records.items():
            agg = aggregate_metrics(recs)["mean"]
            prefix = "" if name == "final" else f"{name}_"
            for k in METRIC_KEYS:
                results[f"{prefix}{k}/C={C}"] = agg[k]
                per_c.setdefault(f"{prefix}{k}", []).append(agg[k])
    for k, v in per_c.items():
        results[k] = sum(v) / len(v)
    model.train(model_was_training)
    return results


def _save_png(fig, path: str | os.PathLike) -> None:
    """``fig`` as a PNG at ``path``, written atomically; the figure is closed."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_learning_curve(metrics_csv: Path, out_png: Path) -> None:
    """Held-out RRA@15 (refined and initial) against training minutes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(metrics_csv)))
    if not rows:
        return
    minutes = [float(r["train_seconds"]) / 60 for r in rows]
    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=100)
    for key, label in (
        ("rra@15", "RRA@15 refined"),
        ("init_rra@15", "RRA@15 initial estimate"),
        ("cc@0.2", "CC@0.2"),
        ("win_rra@15", "RRA@15 on the curriculum's window"),
    ):
        if key in rows[0]:
            ax.plot(
                minutes,
                [100 * float(r[key]) for r in rows],
                marker="o",
                ms=3,
                label=label,
                ls=":" if key.startswith("win_") else "-",
            )
    ax.set_xlabel("training time (minutes)")
    ax.set_ylabel("held-out accuracy (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("held-out test categories, mean over C", fontsize=9)
    fig.tight_layout()
    _save_png(fig, out_png)


def plot_stages(
    stages: list[tuple[str, str | os.PathLike]], out_png: str | os.PathLike
) -> dict[str, list[tuple[float, float]]]:
    """One learning curve over several runs trained one after the other (``--init-from``):
    held-out RRA@15 against the *cumulative* training minutes, a line at each stage boundary.

    Args:
        stages: ``(label, metrics.csv)`` in training order.
        out_png: the figure (written atomically).

    Returns:
        the plotted points, ``{key: [(minutes, percent), ...]}`` for ``rra@15``,
        ``init_rra@15`` and ``win_rra@15`` (the last only where a stage scored a window).
    """
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = {
        "rra@15": ("whole orbit, refined", "-"),
        "init_rra@15": ("whole orbit, initial estimate", "--"),
        "win_rra@15": ("the stage's widest window, refined", ":"),
    }
    points: dict[str, list[tuple[float, float]]] = {k: [] for k in keys}
    fig, ax = plt.subplots(figsize=(6, 3.4), dpi=100)
    offset = 0.0
    for i, (label, path) in enumerate(stages):
        rows = list(csv.DictReader(open(path)))
        if not rows:
            raise ValueError(f"{path}: no evaluation rows")
        for r in rows:
            m = offset + float(r["train_seconds"]) / 60
            for k in keys:
                v = float(r.get(k) or "nan")
                if not math.isnan(v):
                    points[k].append((m, 100 * v))
        end = offset + float(rows[-1]["train_seconds"]) / 60
        ax.axvline(end, color="0.7", lw=0.8)
        ax.text((offset + end) / 2, 75, f"{i + 1}: {label}", ha="center", va="top", fontsize=7)
        offset = end
    for k, (label, ls) in keys.items():
        if points[k]:
            xs, ys = zip(*points[k], strict=True)
            ax.plot(xs, ys, ls=ls, marker="o", ms=2.5, label=label)
    ax.set_xlabel("cumulative training time (minutes, 2 CPU cores)")
    ax.set_ylabel("held-out RRA@15 (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center right")
    fig.tight_layout()
    _save_png(fig, out_png)
    return {k: v for k, v in points.items() if v}
