"""``sparsepose-lite figures``' command line: ``configure_parser`` and ``main``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..command_options import add_force_option, add_run_options, apply_run_options
from ..evaluation.run import recorded_checkpoint_file
from ..folders import output_folder
from .curves import ABLATIONS
from .make import FIGURES, WRITES, make_figures


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--results",
        required=True,
        help="an `evaluate` output folder, or a `reproduce` one (then its eval/, figures/ and "
        "checkpoint are used)",
    )
    parser.add_argument("--out", default=None, help="figure folder (default RESULTS/figures)")
    parser.add_argument(
        "--checkpoint",
        default=None,
        help="model weights for lstm_steps and camera_centers (re-run there)",
    )
    parser.add_argument(
        "--data", default=None, help="test root (default: the one in RESULTS/evaluate.json)"
    )
    parser.add_argument(
        "--ablations",
        default=None,
        help="folder of ablation evaluations <name>/metrics.csv "
        f"(names: {', '.join(ABLATIONS)}; default RESULTS/../ablations)",
    )
    parser.add_argument(
        "--only", default=None, help=f"comma-separated subset of: {', '.join(FIGURES)}"
    )
    parser.add_argument(
        "--pose-sequences", type=int, default=2, help="sequences in camera_centers (default 2)"
    )
    parser.add_argument(
        "--steps-sequences",
        type=int,
        default=1,
        help="sequences per category in lstm_steps (default 1)",
    )
    add_force_option(parser)
    add_run_options(parser)


def main(args: argparse.Namespace) -> int:
    apply_run_options(args, plotting=True)
    results, out, checkpoint = Path(args.results), args.out, args.checkpoint
    settings: dict[str, Any] = {
        "pose_sequences": args.pose_sequences,
        "steps_sequences": args.steps_sequences,
    }
    if not (results / "metrics.csv").is_file() and (results / "eval" / "metrics.csv").is_file():
        # a `reproduce` folder: its evaluation, figures folder, checkpoint and figure settings
        out = out or results / "figures"
        if (results / "reproduce.json").is_file():
            plan = json.loads((results / "reproduce.json").read_text())["plan"]
            saved = plan.get("checkpoint")
            if checkpoint is None and saved:
                saved = recorded_checkpoint_file(saved, results)
                checkpoint = saved if saved.is_file() else None
            settings.update(
                {
                    k: plan[k]
                    for k in ("pose_views", "pose_sequences", "steps_views", "steps_sequences")
                    if plan.get(k)
                }
            )
            pose = [m for m in plan.get("methods", []) if m != "random"]
            settings["pose_methods"] = pose or None
        results = results / "eval"
    if checkpoint is not None and not Path(checkpoint).is_file():
        raise FileNotFoundError(f"checkpoint not found: {checkpoint}")
    out = output_folder(out if out is not None else results / "figures", WRITES, force=args.force)
    res = make_figures(
        results,
        out,
        checkpoint=checkpoint,
        data=args.data,
        ablations=args.ablations,
        **settings,
        only=[s.strip() for s in args.only.split(",")] if args.only else None,
        progress=not args.quiet,
    )
    for name, paths in res["written"].items():
        print(f"{name}: {', '.join(str(p) for p in paths)}")
    for name, why in res["skipped"].items():
        print(f"{name}: {why}")
    return 0
