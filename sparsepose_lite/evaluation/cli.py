"""``sparsepose-lite evaluate``'s command line: ``configure_parser`` and ``main``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..baselines.registry import default_methods, methods_help
from ..command_options import (
    add_force_option,
    add_run_options,
    apply_run_options,
    parse_methods,
    parse_views,
)
from ..folders import output_folder
from .run import CONFIG, evaluate


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data", required=True, help="a CO3D-format root (held-out categories for a test score)"
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        default=default_methods("evaluate"),
        help=f"comma- or space-separated, of: {methods_help()} "
        f"(default: {' '.join(default_methods('evaluate'))})",
    )
    parser.add_argument(
        "--checkpoint",
        default=None,
        help="weights of the learned methods (default: the shipped checkpoint)",
    )
    parser.add_argument(
        "--views",
        default="3-9",
        help="numbers of views C: a range 3-9 or a list 3,5,9 (default: %(default)s)",
    )
    parser.add_argument(
        "--sequences",
        type=int,
        default=10,
        metavar="N",
        help="sequences per category (default: %(default)s)",
    )
    parser.add_argument(
        "--frame-window",
        type=int,
        default=None,
        metavar="W",
        help="short arcs: each sequence's C views from W consecutive frames, W >= C "
        "(default: evenly spaced over the whole sequence)",
    )
    parser.add_argument("--out", required=True, help="output folder; an existing one is resumed")
    parser.add_argument(
        "--categories", nargs="+", default=None, help="a subset of the root's categories"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="evaluation seed (views, order, methods; default: %(default)s)",
    )
    add_force_option(parser)
    add_run_options(parser)


def main(args: argparse.Namespace) -> int:
    # lazy: --help and argument errors answer without torch
    from .reports import markdown_tables

    output_folder(args.out, made_by=CONFIG, force=args.force)  # CONFIG: written first
    apply_run_options(args)
    summary = evaluate(
        args.data,
        parse_methods(args.methods),
        parse_views(args.views),
        args.sequences,
        args.out,
        checkpoint=args.checkpoint,
        categories=args.categories,
        seed=args.seed,
        progress=not args.quiet,
        frame_window=args.frame_window,
    )
    print(markdown_tables(summary).split("## All metrics")[0].rstrip())
    print(f"wrote {Path(args.out) / 'metrics.csv'}, summary.json, metrics.md")
    return 0
