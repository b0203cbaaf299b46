"""The ``sparsepose-lite`` command line.

Each subcommand lives in the module that does the work; this file only maps names to modules,
so importing the CLI stays fast (torch is imported only by the subcommand that runs). A module
named here provides ``configure_parser(parser)`` and ``main(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help). Add a line here when a subcommand's module exists.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "info": ("sparsepose_lite.info", "print versions, conventions and what this install can do"),
    "pretrain-encoder": (
        "sparsepose_lite.train.pretrain",
        "pretrain the CNN encoder on the synthetic world (the stand-in for DINO)",
    ),
    "train": (
        "sparsepose_lite.train",
        "train a SparsePose model (CPU by default; torchrun for GPUs)",
    ),
    "generate": (
        "sparsepose_lite.data.generate",
        "write synthetic-world sequences to disk in CO3D's format",
    ),
    "evaluate": (
        "sparsepose_lite.evaluation",
        "score pose methods on the sequences of a CO3D-format root: metrics.csv, summary.json, "
        "tables",
    ),
    "figures": (
        "sparsepose_lite.figures",
        "every figure of the paper (PNG + PDF) from an evaluate folder",
    ),
    "reproduce": (
        "sparsepose_lite.reproduce",
        "generate, evaluate, plot and report in one command (--quick: 10 CPU minutes)",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sparsepose-lite",
        description="SparsePose (CVPR 2023), sparse-view camera pose regression and refinement.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        module = importlib.import_module(module_name)
        module.configure_parser(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args._module.main(args) or 0)
    except (ValueError, FileNotFoundError) as err:  # bad input: one clear line, no traceback
        print(f"sparsepose-lite {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"sparsepose-lite {args.command}: interrupted; finished work is kept", file=sys.stderr
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
