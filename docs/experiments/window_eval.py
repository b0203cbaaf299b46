"""Held-out accuracy by frame window, one pass and synchronised: the tables of the model card
(``sparsepose_lite/checkpoints/MODEL_CARD.md``, "Held-out metrics" and "With every view as the
reference once").

    python docs/experiments/window_eval.py [MODEL] [--sequences 8] [--views 3,5,9]

``MODEL`` defaults to the shipped checkpoint. For each set of views (drawn from 6, 15 or 40
consecutive frames of the 100-frame orbit, or the whole orbit with RelPose's uniform protocol)
it scores the model on the world's fixed held-out sequences with
:func:`sparsepose_lite.train.evaluate_model` (``sequences`` per test category, each C of
``views``), and the identity floor on the same sequences; means over C, and the largest C
alone. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time

import torch

from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.train import RunConfig, evaluate_model

WINDOWS = (6, 15, 40, None)  # None: the whole orbit
COLUMNS = (
    "views drawn from | RRA@10 | RRA@15 | RRA@30 | CC@0.2 | initial RRA@15 | identity RRA@15 "
    "| sync RRA@15 | sync CC@0.2 | at the largest C: RRA@15 / CC@0.2 / sync RRA@15 / sync CC@0.2 "
    "| seconds"
)


def identity_poses(batch, generator):
    """Every camera at the identity, the floor of the short windows."""
    B, C = batch["mask"].shape
    return {"": (torch.eye(3).expand(B, C, 3, 3), torch.zeros(B, C, 3))}


def window_row(model, cfg: RunConfig, window) -> str:
    """One table row: the model's scores and the identity floor on ``window``."""
    t0 = time.perf_counter()
    r = evaluate_model(model, cfg, "cpu", frame_window=window, synchronise=True)
    floor = heldout_metrics(
        identity_poses,
        cfg.eval_views,
        cfg.eval_sequences,
        image_size=model.cfg.image_size,
        n_frames=cfg.n_frames,
        frame_window=window,
    )
    pct = {k: f"{100 * v:.1f} %" for k, v in r.items()}
    name = "whole orbit" if window is None else f"{window} frames"
    at_c = [f"{k}/C={max(cfg.eval_views)}" for k in ("rra@15", "cc@0.2")]
    cells = [
        name,
        *(pct[k] for k in ("rra@10", "rra@15", "rra@30", "cc@0.2", "init_rra@15")),
        f"{100 * floor['rra@15']:.1f} %",
        pct["sync_rra@15"],
        pct["sync_cc@0.2"],
        " / ".join(pct[k] for k in [*at_c, *(f"sync_{k}" for k in at_c)]),
        f"{time.perf_counter() - t0:.0f}",
    ]
    return "| " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model", nargs="?", help="a model.pt (default: the shipped checkpoint)")
    p.add_argument("--sequences", type=int, default=8, help="held-out sequences per category")
    p.add_argument("--views", default="3,5,9", help="the numbers of views C, e.g. 3,5,9")
    a = p.parse_args(argv)
    model = load_model(a.model or shipped_checkpoint())
    views = tuple(int(v) for v in a.views.split(","))
    cfg = RunConfig(eval_sequences=a.sequences, eval_views=views)
    print(f"| {COLUMNS} |")
    print("|" + "---|" * (COLUMNS.count("|") + 1))
    for window in WINDOWS:
        print(window_row(model, cfg, window), flush=True)


if __name__ == "__main__":
    main()
