"""The timing figure and table: seconds per sequence from ``metrics.csv``, ratio to
``sparsepose``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .curves import method_curves
from .files import DPI

# torch, matplotlib, tqdm and the modules that import them load inside the functions: this module is
# read by --help (sparsepose_lite.cli, through figures.cli), which answers without them.


def timing_rows(
    rows: Sequence[dict[str, Any]], views: int | None = 9, reference: str = "sparsepose"
) -> tuple[int, list[dict[str, Any]]]:
    """Seconds per sequence at C = ``views`` (default 9; the largest C run if 9 is absent).

    Returns:
        ``(C, [{"method", "seconds", "ratio"}])`` where ``ratio`` is seconds / reference's
        seconds (``None`` when the reference is absent).
    """
    present = sorted({int(r["views"]) for r in rows})
    C = views if views in present else present[-1]
    curves = method_curves(rows, "seconds_per_sequence", scale=1.0)
    secs = {m: vals[v.index(C)] for m, (v, vals) in curves.items() if C in v}
    ref = secs.get(reference)
    out = [
        {"method": m, "seconds": s, "ratio": (s / ref if ref else None)} for m, s in secs.items()
    ]
    return C, out


def timing_markdown(C: int, table: Sequence[dict[str, Any]], reference: str = "sparsepose") -> str:
    """The timing table as markdown.

    >>> print(timing_markdown(9, [{"method": "a", "seconds": 2.0, "ratio": None}]))
    | method | seconds per 9-view sequence | ratio to sparsepose |
    |---|---:|---:|
    | a | 2 | n/a |
    """
    lines = [
        f"| method | seconds per {C}-view sequence | ratio to {reference} |",
        "|---|---:|---:|",
    ]
    for r in table:
        ratio = "n/a" if r["ratio"] is None else f"{r['ratio']:.3g}x"
        lines.append(f"| {r['method']} | {r['seconds']:.3g} | {ratio} |")
    return "\n".join(lines)


def plot_timing(C: int, table: Sequence[dict[str, Any]], reference: str = "sparsepose"):
    """Bar chart (log scale) of seconds per sequence, the ratio to ``reference`` written on
    each bar. Returns the figure (bar heights are the seconds)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 0.45 * max(2, len(table)) + 1.0), dpi=DPI)
    names = [r["method"] for r in table]
    secs = [max(r["seconds"], 1e-6) for r in table]
    ax.barh(names, secs, color=["tab:red" if n == reference else "0.6" for n in names])
    ax.set_xscale("log")
    ax.invert_yaxis()
    for i, r in enumerate(table):
        ratio = "" if r["ratio"] is None else f"  {r['ratio']:.3g}x"
        ax.text(secs[i], i, f" {r['seconds']:.3g} s{ratio}", va="center", fontsize=7)
    ax.set_xlabel(f"seconds per {C}-view sequence (log scale)")
    ax.set_ylabel("method")
    ax.set_title(f"timing, ratio to {reference}", fontsize=10)
    ax.set_xlim(min(secs) / 3, max(secs) * 30)
    fig.tight_layout()
    return fig
