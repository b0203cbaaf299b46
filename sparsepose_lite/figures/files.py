"""Files of the figures: atomic writes, PNG + PDF output, and ``evaluate``'s ``metrics.csv``."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

from ..data.files import atomic_write_bytes
from ..data.files import atomic_write_text as _atomic_write_text  # noqa: F401 (used by .make, .poses)

DPI = 100


def save_figure(fig, out: Path, name: str) -> list[Path]:
    """Write ``fig`` as ``out/name.png`` and ``out/name.pdf`` (atomically, dpi 100); close it."""
    import io

    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        buf = io.BytesIO()
        # no timestamps in the PDF, so that the same data gives the same bytes
        meta = {"CreationDate": None} if ext == "pdf" else {"Software": None}
        fig.savefig(buf, format=ext, dpi=DPI, bbox_inches="tight", metadata=meta)
        path = out / f"{name}.{ext}"
        atomic_write_bytes(path, buf.getvalue())
        paths.append(path)
    plt.close(fig)
    return paths


def read_metrics_csv(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of an ``evaluate`` ``metrics.csv``; numbers as float (``views``, ``sequences``
    as int)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no metrics.csv at {path} (run `sparsepose-lite evaluate` first)")
    rows = []
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            row: dict[str, Any] = {}
            for k, v in r.items():
                if k in ("method", "category"):
                    row[k] = v
                elif k in ("views", "sequences"):
                    row[k] = int(v)
                else:
                    row[k] = float(v)
            rows.append(row)
    if not rows:
        raise ValueError(f"{path}: no rows")
    return rows
