"""The ``sparsepose-lite`` command line.

Each subcommand lives in the module that does the work; this file only maps names to modules,
so importing the CLI stays fast (torch is imported only by the subcommand that runs). A module
named here provides ``configure_parser(parser)`` and ``main(args) -> int``.

Bad input -- a wrong option, a missing file, an unwritable folder, a file that is not what it
should be -- gives one line ``sparsepose-lite COMMAND: error: ...`` and exit code 2; an
interrupt gives 130. Warnings raised during a command print as one line each,
``sparsepose-lite COMMAND: warning: ...``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import pickle
import sys
import warnings
from collections.abc import Iterator

from . import __version__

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
    "nvs": (
        "sparsepose_lite.nvs",
        "novel views from each method's cameras: a voxel field fit with pose refinement, PSNR "
        "and SSIM of held-out frames",
    ),
    "predict": (
        "sparsepose_lite.predict",
        "camera poses for your own photos of one object: cameras.json, COLMAP, nerfstudio, a "
        "picture",
    ),
    "reproduce": (
        "sparsepose_lite.reproduce",
        "generate, evaluate, plot and report in one command (--quick: 10 CPU minutes)",
    ),
}


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line that points to ``--help``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sparsepose-lite",
        description="SparsePose (CVPR 2023), sparse-view camera pose regression and refinement.",
    )
    parser.add_argument("--version", action="version", version=f"sparsepose-lite {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        module = importlib.import_module(module_name)
        module.configure_parser(p)
        p.set_defaults(_module=module)
    return parser


def _describe_error(err: BaseException) -> str:
    """One line for an error of bad input: the message, or for an ``OSError`` of the system
    the path and the problem (``out/run: Not a directory``).

    >>> _describe_error(NotADirectoryError(20, "Not a directory", "afile/run"))
    'afile/run: Not a directory'
    >>> _describe_error(ValueError("K: expected shape (3, 3, 3), got (2, 3, 3)"))
    'K: expected shape (3, 3, 3), got (2, 3, 3)'
    """
    if isinstance(err, OSError) and err.strerror:
        where = " -> ".join(str(f) for f in (err.filename, err.filename2) if f is not None)
        return f"{where}: {err.strerror}" if where else err.strerror
    if isinstance(err, pickle.UnpicklingError):  # a torch.load outside load_torch_file
        return "a file is not what it should be; PyTorch's safe loader refused it"
    return " ".join(str(err).split()) or type(err).__name__


@contextlib.contextmanager
def _one_line_warnings(command: str) -> Iterator[None]:
    """Within the block, print each warning as ``sparsepose-lite COMMAND: warning: MESSAGE``
    (one line, no source line)."""

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        text = " ".join(str(message).split())
        print(f"sparsepose-lite {command}: warning: {text}", file=file or sys.stderr)

    old = warnings.showwarning
    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = old


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, --version (0) or a bad option (2, one line printed)
        return int(stop.code or 0)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        with _one_line_warnings(args.command):
            return int(args._module.main(args) or 0)
    except (ValueError, OSError, pickle.UnpicklingError) as err:  # bad input: one clear line
        print(f"sparsepose-lite {args.command}: error: {_describe_error(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"sparsepose-lite {args.command}: interrupted; finished work is kept", file=sys.stderr
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
