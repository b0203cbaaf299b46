"""``sparsepose-lite reproduce``'s command line: ``configure_parser`` and ``main``."""

from __future__ import annotations

import argparse
import shlex
import sys

from ..command_options import (
    add_force_option,
    add_run_options,
    apply_run_options,
    parse_methods,
    parse_views,
)
from ..folders import output_folder
from .plan import (
    DEFAULT_CHECKPOINT,
    DEFAULT_DATA,
    DEFAULT_OUT,
    RECORD,
    WRITES,
    default_methods,
    make_plan,
)


def configure_parser(parser: argparse.ArgumentParser) -> None:
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick",
        action="store_true",
        help="the 10-minute plan (default): 1 sequence per category, C = 3,5,7,9",
    )
    mode.add_argument(
        "--full",
        action="store_true",
        help="the whole protocol (13 sequences per category, C = 3..9) and the ablations trained",
    )
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default results)")
    parser.add_argument(
        "--checkpoint",
        default=None,
        help=f"model weights (default: the shipped {DEFAULT_CHECKPOINT.name})",
    )
    parser.add_argument(
        "--data", default=None, help=f"test root, generated if absent (default {DEFAULT_DATA})"
    )
    parser.add_argument(
        "--methods",
        default=None,
        help=f"comma-separated methods (default: {','.join(default_methods())}; those not "
        "installed, and the search methods with a checkpoint without a search stage, are "
        "skipped)",
    )
    parser.add_argument(
        "--sequences",
        type=int,
        default=None,
        help="sequences per category (default: the plan's, see --quick and --full)",
    )
    parser.add_argument(
        "--views",
        default=None,
        help="numbers of views, e.g. 3-9 or 3,5,9 (default: the plan's, see --quick and --full)",
    )
    parser.add_argument("--categories", nargs="+", default=None, help="a subset of categories")
    parser.add_argument(
        "--ablation-steps",
        type=int,
        default=None,
        help="steps of each ablation's refiner-only run (default: 600)",
    )
    parser.add_argument("--no-ablations", action="store_true", help="with --full: skip them")
    add_force_option(parser)
    add_run_options(parser)


def main(args: argparse.Namespace) -> int:
    # lazy: --help and argument errors answer without torch
    from .run import reproduce

    output_folder(args.out, WRITES, made_by=RECORD, force=args.force)
    apply_run_options(args, plotting=True)
    plan = make_plan(
        "full" if args.full else "quick",
        checkpoint=args.checkpoint,
        data=args.data,
        methods=parse_methods(args.methods) if args.methods else None,
        sequences=args.sequences,
        views=parse_views(args.views) if args.views else None,
        categories=args.categories,
        ablation_steps=args.ablation_steps,
        ablations=False if args.no_ablations else None,
    )
    command = (
        "sparsepose-lite " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv and sys.argv[0].endswith(("sparsepose-lite", "cli.py"))
        else f"sparsepose-lite reproduce --{plan.mode}"
    )
    res = reproduce(plan, args.out, command=command, progress=not args.quiet)
    total = res["stages"]["total"]
    print(f"reproduce: wrote {res['report']} in {total / 60:.1f} min")
    if plan.mode == "quick" and total > 600:
        print(
            "reproduce: note: the quick plan took more than 10 minutes on this machine "
            "(other load on the CPU?)"
        )
    return 0
