"""``sparsepose-lite nvs``'s command line: ``configure_parser`` and ``main``."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from ..command_options import (
    add_force_option,
    add_run_options,
    apply_run_options,
    parse_methods,
    parse_views,
)
from ..folders import output_folder
from .methods import DEFAULT_METHODS
from .settings import FitSettings

#: :data:`~.methods.DEFAULT_METHODS` as ``--methods`` takes them.
DEFAULT_OPTION = ",".join(DEFAULT_METHODS)
#: The fit's defaults, which ``--steps``, ``--pose-lr`` and ``--pose-warmup`` default to.
FIT = FitSettings()


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, help="a CO3D-format root with masks")
    parser.add_argument(
        "--checkpoint", default=None, help="weights of the learned methods (default: shipped)"
    )
    parser.add_argument(
        "--views", default="3,9", help="numbers of input views C: 3,9 or 3-9 (default: %(default)s)"
    )
    parser.add_argument("--out", required=True, help="output folder; an existing one is resumed")
    parser.add_argument(
        "--methods",
        nargs="+",
        default=[DEFAULT_OPTION],
        help=f"starting cameras: gt (the truth) and pose methods (default: {DEFAULT_OPTION}; "
        "the search methods left out where the checkpoint has no search stage)",
    )
    parser.add_argument(
        "--sequences",
        type=int,
        default=3,
        metavar="N",
        help="sequences in all (categories in turn; default: %(default)s)",
    )
    parser.add_argument(
        "--categories", nargs="+", default=None, help="a subset of the root's categories"
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=FIT.steps,
        help="optimisation steps per fit (default: %(default)s)",
    )
    parser.add_argument(
        "--seconds", type=float, default=None, help="time budget per fit (default: none)"
    )
    parser.add_argument(
        "--image-size",
        type=int,
        default=64,
        help="side of the crops in pixels (default: %(default)s)",
    )
    parser.add_argument(
        "--heldout", type=int, default=4, help="held-out frames per sequence (default: %(default)s)"
    )
    parser.add_argument(
        "--pose-lr",
        type=float,
        default=FIT.pose_lr,
        help="pose refinement's learning rate (0: off; default: %(default)s)",
    )
    parser.add_argument(
        "--pose-warmup",
        type=float,
        default=FIT.pose_warmup,
        metavar="SHARE",
        help="share of the steps at the start during which the poses are held while the grid "
        "takes shape: 0.25 keeps accurate cameras from drifting, but cameras 10 degrees off "
        "are then not pulled in (0 to under 1; default: %(default)s)",
    )
    parser.add_argument(
        "--device", default="cpu", help="torch device (only cpu is supported; default: %(default)s)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="evaluation seed (views, order; default: %(default)s)"
    )
    add_force_option(parser)
    add_run_options(parser)


def main(args: argparse.Namespace) -> int:
    if args.device != "cpu":
        raise ValueError(f"--device: only cpu is supported, got {args.device!r}")
    if args.steps < 1:
        raise ValueError(f"--steps must be at least 1, got {args.steps}")
    if not args.pose_lr >= 0:  # NaN too
        raise ValueError(f"--pose-lr must be 0 (no pose refinement) or more, got {args.pose_lr}")
    if not 0 <= args.pose_warmup < 1:  # NaN too
        raise ValueError(
            f"--pose-warmup must be at least 0 and under 1 (a share of the steps), "
            f"got {args.pose_warmup}"
        )
    if args.seconds is not None and not args.seconds > 0:
        raise ValueError(
            f"--seconds must be more than 0 (or left out: no limit), got {args.seconds}"
        )
    # lazy: --help and argument errors answer without torch (so, after the checks)
    from ..baselines.base import without_search_methods
    from ..model import shipped_checkpoint
    from .report import CSV, FIGURE, method_means
    from .run import CONFIG, novel_views

    output_folder(args.out, made_by=CONFIG, force=args.force)  # CONFIG: written first
    apply_run_options(args, plotting=True)
    settings = replace(
        FIT,
        steps=args.steps,
        seconds=args.seconds,
        pose_lr=args.pose_lr,
        pose_warmup=args.pose_warmup,
    )
    methods = parse_methods(args.methods)
    if args.methods == [DEFAULT_OPTION]:
        methods, why = without_search_methods(methods, args.checkpoint or shipped_checkpoint())
        if why:
            print(f"nvs: skipped: {why}")
    records = novel_views(
        args.data,
        methods,
        parse_views(args.views),
        args.sequences,
        args.out,
        checkpoint=args.checkpoint,
        categories=args.categories,
        settings=settings,
        image_size=args.image_size,
        heldout=args.heldout,
        seed=args.seed,
        progress=not args.quiet,
    )
    for key in ("psnr", "ssim"):
        for m, by_c in method_means(records, key).items():
            print(f"{key} {m}: " + ", ".join(f"C={C} {v:.3f}" for C, v in by_c.items()))
    print(f"wrote {Path(args.out) / CSV}, {FIGURE}, records.jsonl, renders/")
    return 0
