"""Benchmark: SparsePose inference for 9 views at the default resolution (target < 0.2 s on
2 CPU cores).

Times :func:`sparsepose_lite.model.predict_poses` (input checks, resizing, the encoder, the
initializer and all refinement steps) and prints the median over the repeats. ``--synchronise``
times the multi-reference variant (C passes as one batch, then the rotation synchronisation).

    python benchmarks/bench_inference.py [--checkpoint model.pt] [--preset cpu] [--views 9]
        [--threads 2] [--repeats 30] [--synchronise]
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", help="a model checkpoint (default: random weights)")
    parser.add_argument("--preset", default="cpu", help="model preset without --checkpoint")
    parser.add_argument("--views", type=int, default=9)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--target", type=float, default=0.2, help="seconds")
    parser.add_argument("--synchronise", action="store_true", help="multi-reference variant")
    args = parser.parse_args()

    import torch

    from sparsepose_lite.cameras import intrinsics_matrix
    from sparsepose_lite.model import SparsePose, get_preset, load_model, predict_poses

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = (
        load_model(args.checkpoint)
        if args.checkpoint
        else SparsePose(get_preset(args.preset)).eval()
    )
    S = model.cfg.image_size
    images = torch.rand(args.views, 3, S, S, generator=torch.Generator().manual_seed(0))
    K = intrinsics_matrix(1.2 * S, 1.2 * S, (S - 1) / 2, (S - 1) / 2)
    for _ in range(3):  # warm-up
        predict_poses(model, images, K, synchronise=args.synchronise)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        predict_poses(model, images, K, synchronise=args.synchronise)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    cfg = model.cfg
    print(
        f"views={args.views} image={S}x{S} encoder={cfg.encoder} P={cfg.n_points} "
        f"T={cfg.refine_steps} threads={args.threads}"
        f"{' synchronised' if args.synchronise else ''}: median {med * 1000:.1f} ms "
        f"(min {min(times) * 1000:.1f}, max {max(times) * 1000:.1f}, n={args.repeats}); "
        f"target {args.target * 1000:.0f} ms: {'PASS' if med < args.target else 'FAIL'}"
    )
    return 0 if med < args.target else 1


if __name__ == "__main__":
    raise SystemExit(main())
