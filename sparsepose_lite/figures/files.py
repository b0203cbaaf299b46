"""Files of the figures: PNG + PDF output, and ``evaluate``'s ``metrics.csv``."""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

from ..files import atomic_write_bytes, read_csv

# torch, matplotlib, tqdm and the modules that import them load inside the functions: this module is
# read by --help (sparsepose_lite.cli, through figures.cli), which answers without them.

DPI = 100


def save_figure(fig, out: Path, name: str) -> list[Path]:
    """Write ``fig`` as ``out/name.png`` and ``out/name.pdf`` (atomically, dpi 100); close it."""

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
    columns = {"method": str, "category": str, "views": int, "sequences": int}
    rows = read_csv(path, columns, default=float)
    if not rows:
        raise ValueError(f"{path}: no rows")
    return rows
