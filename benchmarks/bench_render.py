"""Benchmark the synthetic-world renderer: images per second at several sizes.

Renders batches of frames of orbits around objects of several categories (world surroundings),
with ``torch.set_num_threads(2)`` by default, and prints a table of the median over repeats:
wall-clock images per second, and images per CPU-second of this process (summed over its
threads; less sensitive to other processes sharing the cores). Texture banks are built before
timing (they are built once per process).

OpenMP's default ``OMP_WAIT_POLICY`` (active: idle threads spin) makes two threads *much*
slower than one when other processes share the two cores (measured here: 118 vs 1,275
images/s at 64^2 under a load average of 4). The benchmark therefore sets
``OMP_WAIT_POLICY=PASSIVE`` before torch starts, unless told otherwise (``--omp-wait``).

    python benchmarks/bench_render.py                 # 64 and 128, the targets
    python benchmarks/bench_render.py --sizes 64 128 256 512 --threads 2
    python benchmarks/bench_render.py --omp-wait inherit   # whatever the environment says
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 128])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--frames",
        type=int,
        default=None,
        help="frames per render call (default: 100 at <=128, fewer above)",
    )
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--background", default="world")
    parser.add_argument(
        "--categories",
        type=int,
        default=8,
        help="how many categories to cycle through (train first)",
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--supersample", type=int, default=1)
    parser.add_argument(
        "--omp-wait",
        choices=["passive", "active", "inherit"],
        default="passive",
        help="OMP_WAIT_POLICY to set before torch starts (default: passive)",
    )
    args = parser.parse_args()
    if "torch" in sys.modules and args.omp_wait != "inherit":
        print("warning: torch already imported; --omp-wait has no effect")
    if args.omp_wait != "inherit":
        os.environ["OMP_WAIT_POLICY"] = args.omp_wait.upper()
    import torch

    torch.set_num_threads(args.threads)

    from sparsepose_lite.world import CATEGORIES, make_sequence

    cats = CATEGORIES[: args.categories]
    seqs = [
        make_sequence(c, seed=i, n_frames=100, background=args.background)
        for i, c in enumerate(cats)
    ]
    seqs[0].render([0], image_size=64)  # builds the texture banks
    seqs[-1].render([0], image_size=64)
    print(
        f"threads={args.threads} device={args.device} background={args.background} "
        f"supersample={args.supersample} categories={len(cats)} "
        f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', '(unset)')}"
    )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"load average (1 min) before: {load:.2f} on {os.cpu_count()} cores; "
        "wall-clock rates suffer when other processes share the cores"
    )
    print(
        f"{'size':>6} {'frames/call':>11} {'images/s render':>16} {'ms/image':>9} "
        f"{'images/CPU-s':>13}"
    )
    for size in args.sizes:
        n = args.frames or max(4, min(100, (100 * 128 * 128) // (size * size)))
        rates, cpu_rates = [], []
        for rep in range(args.repeats):
            seq = seqs[rep % len(seqs)]
            frames = list(range(0, 100, max(1, 100 // n)))[:n]
            if args.device.startswith("cuda"):
                torch.cuda.synchronize()
            t0, c0 = time.perf_counter(), time.process_time()
            seq.render(frames, image_size=size, supersample=args.supersample, device=args.device)
            if args.device.startswith("cuda"):
                torch.cuda.synchronize()
            rates.append(len(frames) / (time.perf_counter() - t0))
            cpu_rates.append(len(frames) / (time.process_time() - c0))
        med = statistics.median(rates)
        print(
            f"{size:>6} {n:>11} {med:>16.1f} {1000 / med:>9.2f} "
            f"{statistics.median(cpu_rates):>13.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
