"""A PNG grid of every category, to look at the synthetic world.

    python -m sparsepose_lite.world.preview --out world.png --size 128 --views 2 --seed 0

One row per category pair, ``--views`` frames of one orbit per category (evenly spaced),
held-out categories marked. The file is written atomically.
"""

from __future__ import annotations

import argparse
import os
import sys

import matplotlib
import matplotlib.pyplot as plt
import torch

from . import BACKGROUNDS, CATEGORIES, TEST_CATEGORIES, make_sequence


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="PNG file to write")
    parser.add_argument("--size", type=int, default=128, help="image size (pixels)")
    parser.add_argument("--views", type=int, default=2, help="frames per category")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--background", default="world", help="world | plain | random")
    parser.add_argument("--supersample", type=int, default=1)
    parser.add_argument("--categories", nargs="*", default=None, help="default: all")


def main(args: argparse.Namespace) -> int:
    matplotlib.use("Agg")

    if args.background not in BACKGROUNDS:
        raise ValueError(f"--background must be one of {BACKGROUNDS}, got {args.background!r}")
    if args.size < 8 or args.views < 1:
        raise ValueError("--size must be >= 8 and --views >= 1")
    cats = args.categories or list(CATEGORIES)
    unknown = [c for c in cats if c not in CATEGORIES]
    if unknown:
        raise ValueError(f"unknown categories {unknown}; known: {list(CATEGORIES)}")
    torch.set_num_threads(min(2, os.cpu_count() or 1))
    per_row = max(1, 8 // args.views) * args.views
    n = len(cats) * args.views
    rows = (n + per_row - 1) // per_row
    fig, axs = plt.subplots(rows, per_row, figsize=(2 * per_row, 2.1 * rows), squeeze=False)
    for ax in axs.flat:
        ax.axis("off")
    frames = [int(i * 99 / max(1, args.views)) for i in range(args.views)]
    for i, cat in enumerate(cats):
        seq = make_sequence(
            cat, args.seed + i, n_frames=100, image_size=args.size, background=args.background
        )
        out = seq.render(frames, supersample=args.supersample)
        for j in range(args.views):
            ax = axs.flat[i * args.views + j]
            ax.imshow(out["rgb"][j].permute(1, 2, 0).numpy())
            ax.set_title(cat + (" (test)" if cat in TEST_CATEGORIES else ""), fontsize=8)
    fig.tight_layout()
    out_path = os.path.abspath(args.out)
    tmp = os.path.join(os.path.dirname(out_path), f".{os.path.basename(out_path)}.tmp.png")
    fig.savefig(tmp, dpi=72)
    plt.close(fig)
    os.replace(tmp, out_path)
    print(f"wrote {out_path} ({len(cats)} categories x {args.views} views, {args.size}px)")
    return 0


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(
        prog="python -m sparsepose_lite.world.preview", description=__doc__.split("\n")[0]
    )
    configure_parser(_parser)
    try:
        sys.exit(main(_parser.parse_args()))
    except (ValueError, FileNotFoundError) as err:
        print(f"world preview: error: {err}", file=sys.stderr)
        sys.exit(2)
