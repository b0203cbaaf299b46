"""The ground yaw search's own agreement score on ground it can and cannot see: sequences of
the world's held-out categories rendered with the world's ground and with a plain background
(``docs/learnability.md``, section 17, "When the search finds nothing").

    python docs/experiments/search_agreement.py [MODEL] [--sequences 16] [--views 5]

``MODEL`` is a ``model.pt`` with a search stage (default: the shipped checkpoint). Each
sequence is :func:`sparsepose_lite.world.make_sequence` (seed 1000 + i, the held-out
categories in turn) at the search's side, ``--views`` frames of it drawn at random; the method
``search`` poses them, and its ``info["agreement"]`` (each view's mean NCC with the others at
the yaws found, :func:`sparsepose_lite.search.joint.view_agreement`) is printed per photo set
(the mean over its views) and per view, sorted, beside the set's RRA@15.
"""

from __future__ import annotations

import argparse

import torch

from sparsepose_lite.baselines import PoseProblem, get_method
from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.model import shipped_checkpoint
from sparsepose_lite.world import TEST_CATEGORIES, make_sequence


def measure(model: str, sequences: int, views: int, background: str) -> dict[str, list]:
    """Per set: the mean agreement and RRA@15; and every view's agreement."""
    method = get_method("search", checkpoint=model)
    gen = torch.Generator().manual_seed(0)
    sets, rra, per_view = [], [], []
    for i in range(sequences):
        category = TEST_CATEGORIES[i % len(TEST_CATEGORIES)]
        seq = make_sequence(category, 1000 + i, 100, method.image_size, background=background)
        out = seq.render(torch.randperm(100, generator=gen)[:views])
        result = method(PoseProblem(out["rgb"], out["K"], seed=i))
        agreement = result.info["agreement"]
        sets.append(sum(agreement) / len(agreement))
        per_view += agreement
        metrics = camera_metrics(result.R, result.t, out["R"], out["t"], result.registered)
        rra.append(metrics["rra@15"])
    return {"sets": sets, "rra@15": rra, "views": per_view}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", nargs="?", default=str(shipped_checkpoint()))
    parser.add_argument("--sequences", type=int, default=16)
    parser.add_argument("--views", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for background in ("world", "plain"):
        m = measure(args.model, args.sequences, args.views, background)
        rra = sum(m["rra@15"]) / len(m["rra@15"])
        print(f"{background}: RRA@15 {100 * rra:.1f} %")
        print(f"  sets  {[round(v, 2) for v in sorted(m['sets'])]}")
        print(f"  views {[round(v, 2) for v in sorted(m['views'])]}")


if __name__ == "__main__":
    main()
