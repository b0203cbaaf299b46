"""Does a learned method's confidence per camera mean anything on real photos?

Reads the records of ``sparsepose-lite evaluate`` runs of ``data/real`` (each record keeps the
method's ``info["confidence"]``) and prints, per method, on the tune and the report set
(``data/real/splits.json``) apart: the share of cameras right, the AUROC of the confidence for
a camera being right, and the share right at or above the method's threshold
(``sparsepose_lite.model.confidence.THRESHOLDS``) and below it. A camera is *right* as in
``camera_confidence.py``: its rotation relative to at least half of the other cameras within
15 degrees of the reference.

    python docs/experiments/real_confidence.py RUN [RUN ...]    # evaluate --out folders
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from camera_confidence import auroc, labels  # noqa: E402

from sparsepose_lite.evaluation.records import latest_records  # noqa: E402
from sparsepose_lite.model.confidence import THRESHOLDS  # noqa: E402

SPLITS = Path(__file__).resolve().parents[2] / "data" / "real" / "splits.json"


def collect(runs: list[Path], splits: dict[str, list[str]]) -> dict[tuple[str, str], dict]:
    """``{(set, method): {"right": [...], "confidence": [...], "arc": [...]}}`` over every
    camera of the runs' records of learned methods (``arc``: the run had a frame window)."""
    set_of = {c: name for name, cats in splits.items() for c in cats}
    table: dict[tuple[str, str], dict] = defaultdict(
        lambda: {"right": [], "confidence": [], "arc": []}
    )
    for run in runs:
        config = json.loads((Path(run) / "evaluate.json").read_text())
        arc = config.get("frame_window") is not None
        for r in latest_records(Path(run) / "records.jsonl"):
            conf = r.get("info", {}).get("confidence")
            if conf is None or r["category"] not in set_of:
                continue
            right, _ = labels(torch.tensor(r["R"]), torch.tensor(r["R_gt"]))
            cell = table[set_of[r["category"]], r["method"]]
            cell["right"] += right.tolist()
            cell["confidence"] += list(conf)
            cell["arc"] += [arc] * len(conf)
    return table


def _pct(x: torch.Tensor) -> str:
    return "-" if len(x) == 0 else f"{100 * x.mean():.1f} % ({len(x)})"


def _auroc(conf: torch.Tensor, right: torch.Tensor) -> str:
    value = auroc(conf, right)
    return "-" if math.isnan(value) else f"{value:.3f}"


def report(table: dict[tuple[str, str], dict]) -> None:
    """Print one row per (set, method)."""
    print(
        "| set | method | cameras | right | AUROC | orbit | arcs | median confidence "
        "(right / wrong) | threshold | right above | right below |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for (name, method), cell in sorted(table.items()):
        right = torch.tensor(cell["right"], dtype=torch.float64)
        conf = torch.tensor(cell["confidence"], dtype=torch.float64)
        arc = torch.tensor(cell["arc"], dtype=torch.bool)
        th = THRESHOLDS[method]
        above = conf >= th
        medians = " / ".join(
            "-" if not k.any() else f"{conf[k].median():.2f}" for k in (right == 1, right == 0)
        )
        print(
            f"| {name} | {method} | {len(right)} | {100 * right.mean():.1f} % | "
            f"{_auroc(conf, right)} | {_auroc(conf[~arc], right[~arc])} | "
            f"{_auroc(conf[arc], right[arc])} | {medians} | {th:g} | "
            f"{_pct(right[above])} | {_pct(right[~above])} |"
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="evaluate --out folders of data/real")
    args = parser.parse_args(argv)
    report(collect(args.runs, json.loads(SPLITS.read_text())))


if __name__ == "__main__":
    main()
