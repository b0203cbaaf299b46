"""Held-out evaluation during training (:func:`evaluate_model`, the ``metrics.csv`` rows) and
the learning-curve plot."""

from __future__ import annotations

import io
import os
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt

from ..evaluation.heldout import heldout_metrics
from ..files import atomic_write_bytes, read_csv
from .config import RunConfig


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
    """Held-out metrics of ``model`` on the world's test categories, as ``cfg`` asks.

    :func:`sparsepose_lite.evaluation.heldout_metrics` with the run config's evaluation
    settings (``eval_views``, ``eval_sequences``, ``n_frames``; ``views``, ``sequences``
    override them), at the model's own input side (``model.cfg.image_size``; a RunConfig's
    default of 64 must not shrink a 96-px model), ``cfg.image_size`` for a model without one.
    Returns ``{"rra@15/C=3": ..., "rra@15": mean over C, ...}`` for the refined output and the
    initial estimate (``init_`` prefix), and with ``synchronise`` the multi-reference
    synchronisation (``sync_`` prefix). ``frame_window`` restricts the views to that many
    consecutive orbit frames (how a curriculum's current stage is scored; ``None``: the whole
    orbit).
    """
    return heldout_metrics(
        model,
        tuple(views or cfg.eval_views),
        int(sequences or cfg.eval_sequences),
        image_size=int(getattr(getattr(model, "cfg", None), "image_size", cfg.image_size)),
        n_frames=cfg.n_frames,
        split=split,
        frame_window=frame_window,
        synchronise=synchronise,
        device=device,
        start=(cfg.start_rot_deg, cfg.start_trans) if cfg.refine_start == "perturbed" else None,
    )


def _save_png(fig, path: str | os.PathLike) -> None:
    """``fig`` as a PNG at ``path``, written atomically; the figure is closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_learning_curve(metrics_csv: Path, out_png: Path) -> None:
    """Held-out RRA@15 (refined and initial) against training minutes."""
    matplotlib.use("Agg")  # off-screen, here rather than at import: importing sets no backend
    rows = read_csv(metrics_csv)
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
