"""The tables of results/real/TABLE.md, from the records of the runs in this folder.

    python results/real/table.py

Each run folder (``orbit/seed<s>``, ``arc8/seed<s>``) is one ``sparsepose-lite evaluate`` of
``data/real`` with seed ``s`` (its own choice of views). A cell is the mean over the report
set's captures (``data/real/splits.json``) and the seeds of a per-problem metric; the tune
capture is tabulated apart.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

from sparsepose_lite.evaluation.records import latest_records
from sparsepose_lite.files import atomic_write_text

HERE = Path(__file__).resolve().parent
SPLITS = json.loads((HERE.parents[1] / "data" / "real" / "splits.json").read_text())


def _cells(protocol: str, captures: list[str], key: str) -> tuple[dict, list, list, int]:
    cells: dict[tuple, list[float]] = defaultdict(list)
    runs = sorted((HERE / protocol).glob("seed*/records.jsonl"))
    for path in runs:
        for r in latest_records(path):  # a rerun's records replace those before
            if r["category"] in captures:
                cells[r["method"], r["views"]].append(float(r[key]))
    methods = list(dict.fromkeys(m for m, _ in cells))
    views = sorted({c for _, c in cells})
    return cells, methods, views, len(runs)


def table(protocol: str, captures: list[str], key: str, methods=None) -> str:
    cells, found, views, runs = _cells(protocol, captures, key)
    rows = [f"| method | {' | '.join(f'C={c}' for c in views)} |", "|---|" + "---:|" * len(views)]
    for m in methods or found:
        vals = [cells[m, c] for c in views]
        rows.append(f"| {m} | " + " | ".join(f"{100 * sum(v) / len(v):.1f}" for v in vals) + " |")
    n = len(cells[found[0], views[0]])
    return f"{len(captures)} captures x {runs} seeds = {n} problems per cell\n\n" + "\n".join(rows)


def main() -> None:
    parts = ["# Real photos: RRA@15 and placed photos (%)\n", "Made by `results/real/table.py`."]
    for protocol, title in (("orbit", "views spread over the whole capture"),
                            ("arc8", "short arcs: views from 8 consecutive frames")):  # fmt: skip
        for name in ("report", "tune"):
            caps = SPLITS[name]
            parts.append(f"\n## {title}: {name} set ({', '.join(caps)})\n\nRRA@15, ")
            parts[-1] += table(protocol, caps, "rra@15")
            parts.append("\nPhotos placed (registered) by the classical methods, ")
            parts[-1] += table(protocol, caps, "registered", ["opencv", "colmap"])
    atomic_write_text(HERE / "TABLE.md", "\n".join(parts) + "\n")


if __name__ == "__main__":
    main()
