"""``sparsepose-lite evaluate``'s command line: ``configure_parser``, ``main`` and the parsers
of ``--views`` and ``--methods``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..baselines.registry import default_methods, methods_help


def parse_views(text: str) -> list[int]:
    """``"3-9"`` -> ``[3, ..., 9]``; ``"3,5,9"`` -> ``[3, 5, 9]``; ``"5"`` -> ``[5]``.

    >>> parse_views("3-5"), parse_views("3,9"), parse_views("4")
    ([3, 4, 5], [3, 9], [4])
    """
    out: list[int] = []
    try:
        for part in str(text).split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise ValueError(
            f"--views: expected a range like 3-9 or a list like 3,5,9, got {text!r}"
        ) from None
    if not out or min(out) < 2:
        raise ValueError(f"--views: every C must be at least 2, got {text!r}")
    return sorted(set(out))


def parse_methods(text: str | list[str]) -> list[str]:
    """``"identity,random"`` (or a list of such) -> ``["identity", "random"]``, order kept.

    >>> parse_methods(["identity,random", "colmap", "random"])
    ['identity', 'random', 'colmap']
    """
    parts = text if isinstance(text, list) else [text]
    names = [n.strip() for p in parts for n in p.split(",") if n.strip()]
    if not names:
        raise ValueError("--methods: name at least one method")
    return list(dict.fromkeys(names))


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """``--threads`` and ``--quiet``, the options every long-running command shares."""
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads (default: torch's)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def add_force_option(parser: argparse.ArgumentParser) -> None:
    """``--force``: write into an ``--out`` that holds files the command did not write
    (:func:`sparsepose_lite._checks.output_folder`)."""
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into an --out folder that holds other files (those of the same names as "
        "the outputs are replaced)",
    )


def apply_run_options(args: argparse.Namespace, plotting: bool = False) -> None:
    """Act on :func:`add_run_options`' ``--threads``; with ``plotting``, draw off-screen
    (matplotlib's ``Agg`` backend: no display needed)."""
    if plotting:
        import matplotlib

        matplotlib.use("Agg")
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)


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
    from .._checks import output_folder
    from .reports import markdown_tables
    from .run import CONFIG, evaluate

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
    )
    print(markdown_tables(summary).split("## All metrics")[0].rstrip())
    print(f"wrote {Path(args.out) / 'metrics.csv'}, summary.json, metrics.md")
    return 0
