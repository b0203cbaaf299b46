"""Options and parsers that the long-running commands share (``evaluate``, ``figures``,
``nvs``, ``predict``, ``reproduce``): ``--views``, ``--methods``, ``--threads``, ``--quiet`` and
``--force``; and the check of an image side (:func:`check_image_side`) that the commands,
the photo reader and the model's config share.

Importing this module imports no torch, so that ``sparsepose-lite --help`` and argument
errors answer at once.
"""

from __future__ import annotations

import argparse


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
    (:func:`sparsepose_lite.folders.output_folder`)."""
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
        import matplotlib  # lazy: --help and argument errors answer without matplotlib

        matplotlib.use("Agg")
    import torch  # lazy: --help and argument errors answer without torch

    if args.threads:
        torch.set_num_threads(args.threads)


#: The smallest image side the model takes: its CNN encoder's four stride-2 stages leave one
#: feature cell of a 16-pixel side (the presets use 64 and 224).
MIN_IMAGE_SIDE = 16


def check_image_side(side: int, what: str) -> None:
    """Raise ``ValueError`` if ``side`` (pixels) is below :data:`MIN_IMAGE_SIDE`.

    Args:
        side: the shorter side of an image, or the side of the square crops asked for.
        what: the start of the message, naming the option or file (``"--image-size 7"``).

    >>> check_image_side(7, "--image-size 7")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: --image-size 7: below the smallest image side the model takes, 16 pixels (...)
    """
    if side < MIN_IMAGE_SIDE:
        raise ValueError(
            f"{what}: below the smallest image side the model takes, {MIN_IMAGE_SIDE} pixels "
            "(its CNN encoder's four stride-2 stages)"
        )
