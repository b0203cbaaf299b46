"""The table and figure of an ``nvs`` folder: ``nvs.csv`` (one row per method, C and sequence)
and ``nvs.png`` (PSNR and SSIM against C per method, and the held-out renders of one sequence
per method beside the truth)."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from ..files import atomic_write_bytes, write_csv

__all__ = ["write_report", "method_means", "plot_nvs", "CSV", "FIGURE", "CSV_COLUMNS"]

#: The table and the figure of an ``nvs`` output folder.
CSV, FIGURE = "nvs.csv", "nvs.png"
CSV_COLUMNS = (
    "method", "views", "category", "sequence", "psnr", "ssim", "seconds", "fit_steps",
    "registered", "rra@15", "cc@0.2", "t@0.2", "rra@15_refined", "cc@0.2_refined",
)  # fmt: skip


def render_name(method: str, views: int, category: str, sequence: str) -> str:
    """The PNG of ``method``'s held-out renders of one sequence at C = ``views``, in the folder.

    >>> render_name("gt", 3, "mug", "mug_0")
    'renders/gt__C3__mug__mug_0.png'
    """
    return f"renders/{method}__C{views}__{category}__{sequence}.png"


def method_means(records: Sequence[dict], key: str) -> dict[str, dict[int, float]]:
    """``{method: {C: mean of key over its sequences}}``.

    >>> method_means([{"method": "gt", "views": 3, "psnr": 20.0},
    ...               {"method": "gt", "views": 3, "psnr": 22.0}], "psnr")
    {'gt': {3: 21.0}}
    """
    acc: dict[str, dict[int, list[float]]] = {}
    for r in records:
        acc.setdefault(r["method"], {}).setdefault(int(r["views"]), []).append(float(r[key]))
    return {m: {C: float(np.mean(v)) for C, v in sorted(d.items())} for m, d in acc.items()}


def plot_nvs(records: Sequence[dict], out: Path, methods: Sequence[str]):
    """The figure (module docstring); returns the matplotlib figure."""
    methods = [m for m in methods if any(r["method"] == m for r in records)]
    C_max = max(int(r["views"]) for r in records)
    first = next(r for r in records if int(r["views"]) == C_max)
    rows = [("truth", "truth")] + [(m, m) for m in methods]
    images = []
    for label, name in rows:
        path = out / render_name(name, C_max, first["category"], first["sequence"])
        images.append((label, np.asarray(Image.open(path)) if path.is_file() else None))
    fig = plt.figure(figsize=(10, 2.6 + 0.9 * len(rows)), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[2.6, 0.9 * len(rows)])
    axes = top.subplots(1, 2)
    for ax, key, label in zip(axes, ("psnr", "ssim"), ("PSNR (dB)", "SSIM"), strict=True):
        for m, by_c in method_means(records, key).items():
            ax.plot(list(by_c), list(by_c.values()), marker="o", label=m)
        ax.set_xlabel("input views C")
        ax.set_ylabel(label)
        ax.set_title(f"held-out {label.split()[0]} (mean over sequences)")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    top.legend(handles, labels, fontsize=8, loc="outside right center")
    grid = bottom.subplots(len(rows), 1, squeeze=False)[:, 0]
    for ax, (label, img) in zip(grid, images, strict=True):
        ax.set_axis_off()
        if img is not None:
            ax.imshow(img, interpolation="nearest")
        ax.text(-0.01, 0.5, label, transform=ax.transAxes, ha="right", va="center", fontsize=9)
    bottom.suptitle(
        f"held-out views of {first['category']}/{first['sequence']}, C = {C_max}", fontsize=10
    )
    return fig


def write_report(records: Sequence[dict], out: Path, methods: Sequence[str]) -> None:
    """Write ``nvs.csv`` and ``nvs.png`` (and ``nvs.pdf``) into ``out``."""

    if not records:
        return
    rows = [{k: r.get(k, "") for k in CSV_COLUMNS} for r in records]
    write_csv(out / CSV, rows, CSV_COLUMNS)
    fig = plot_nvs(records, out, methods)
    for suffix in (".png", ".pdf"):
        buf = io.BytesIO()
        fig.savefig(buf, format=suffix[1:], dpi=120)
        atomic_write_bytes((out / FIGURE).with_suffix(suffix), buf.getvalue())
    plt.close(fig)
