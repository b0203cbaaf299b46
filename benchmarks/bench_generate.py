"""Images per second of ``sparsepose-lite generate`` (render + encode + write), at 64² and 128².

    python benchmarks/bench_generate.py          # ~2,000 frames per size
    python benchmarks/bench_generate.py --full   # the target: 10,000 at 64²

Each size is run ``--repeats`` times into a fresh temporary folder (deleted afterwards); the
table reports the median. Target: 10,000 training frames at 64² in under a minute on
a 2-core CPU, i.e. at least 167 images/s. The "render only" column is the world's renderer in
this process, one thread, for the same frames: the gap to it is the cost of encoding and
writing (spread over ``--workers`` processes in ``generate``).
"""

from __future__ import annotations

import argparse
import math
import resource
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def render_only_rate(size: int, frames: int, n_seq: int, categories: list[str]) -> float:
    import torch

    from sparsepose_lite.data.generate import sequence_seed
    from sparsepose_lite.world import make_sequence

    torch.set_num_threads(1)
    make_sequence(categories[0], 0, n_frames=2, image_size=size).render([0])  # warm caches
    t0 = time.perf_counter()
    for i in range(n_seq):
        cat = categories[i % len(categories)]
        seq = make_sequence(cat, sequence_seed(0, cat, i), n_frames=frames, image_size=size)
        with torch.no_grad():
            for s in range(0, frames, 25):
                seq.render(list(range(s, min(frames, s + 25))))
    return n_seq * frames / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128])
    ap.add_argument(
        "--frames-total", type=int, default=2000, help="frames per size and repeat (default 2000)"
    )
    ap.add_argument("--frames", type=int, default=100, help="frames per sequence")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--full", action="store_true", help="10,000 frames at 64² (the target)")
    ap.add_argument("--no-render-only", action="store_true", help="skip the render-only column")
    args = ap.parse_args()
    if args.full:
        args.sizes, args.frames_total = [64], 10_000

    from sparsepose_lite.data.generate import generate
    from sparsepose_lite.world import TRAIN_CATEGORIES

    cats = list(TRAIN_CATEGORIES)
    rows = []
    for size in args.sizes:
        per_cat = max(1, math.ceil(args.frames_total / args.frames / len(cats)))
        n_frames = per_cat * len(cats) * args.frames
        rates, cpu_ms = [], []
        for rep in range(args.repeats):
            out = Path(tempfile.mkdtemp(prefix=f"bench_generate_{size}_"))
            try:
                cpu0, t0 = _cpu_seconds(), time.perf_counter()
                generate(out, "train", per_cat, args.frames, size, seed=rep,
                         workers=args.workers, progress=False)  # fmt: skip
                rates.append(n_frames / (time.perf_counter() - t0))
                cpu_ms.append((_cpu_seconds() - cpu0) / n_frames * 1e3)
                mb = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 2**20
            finally:
                shutil.rmtree(out, ignore_errors=True)
        render = float("nan")
        if not args.no_render_only:
            render = render_only_rate(size, args.frames, 4, cats)
        rate = statistics.median(rates)
        kib = mb / n_frames * 1024
        rows.append((size, n_frames, rate, 10_000 / rate, statistics.median(cpu_ms), render, kib))

    print(f"generate: {args.workers} worker(s), {args.frames} frames per sequence, "
          f"median of {args.repeats}")  # fmt: skip
    print("| size | frames | images/s | s per 10k frames | CPU ms per frame "
          "| render only, 1 thread (images/s) | KiB per frame |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for size, n, rate, t10k, cpu, render, kib in rows:
        print(f"| {size}² | {n} | {rate:.0f} | {t10k:.1f} | {cpu:.1f} | {render:.0f} | {kib:.1f} |")
    print("CPU ms per frame: user + system time of this process and its workers, start-up")
    print("included; other load on the machine inflates it less than it inflates wall time.")


def _cpu_seconds() -> float:
    """User + system CPU seconds of this process and its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


if __name__ == "__main__":
    main()
