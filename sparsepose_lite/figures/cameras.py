"""The ``camera_centers`` figure: camera centres from above, ground truth black, the
prediction (similarity-aligned as the CC metric does) red."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .files import DPI

# torch, matplotlib, tqdm and the modules that import them load inside the functions: this module is
# read by --help (sparsepose_lite.cli, through figures.cli), which answers without them.


def aligned_centers(example: dict[str, Any]):
    """Ground-truth centres ``(C, 3)`` and predicted centres similarity-aligned to them on the
    registered cameras (Umeyama, as the CC metric), ``None`` when fewer than 3 registered."""
    import torch

    from ..alignment import umeyama
    from ..cameras import camera_centers

    R = torch.tensor(example["R"], dtype=torch.float64)
    t = torch.tensor(example["t"], dtype=torch.float64)
    gt = camera_centers(
        torch.tensor(example["R_gt"], dtype=torch.float64),
        torch.tensor(example["t_gt"], dtype=torch.float64),
    )
    reg = torch.tensor(example["registered"], dtype=torch.bool)
    if int(reg.sum()) < 3:
        return gt, None
    pred = camera_centers(R, t)
    s, Ra, ta = umeyama(pred, gt, weights=reg.double())
    return gt, s * pred @ Ra.T + ta


def plot_camera_centers(examples: Sequence[dict[str, Any]], methods: Sequence[str] | None = None):
    """A grid: one row per (sequence, C), one column per method; centres seen from above.

    Ground truth black, prediction red (aligned, registered cameras only), the first camera's
    prediction and ground truth green; a gray box (with "failed") where fewer than 3 cameras
    were registered.

    Returns:
        the figure.
    """
    import matplotlib.pyplot as plt

    if not examples:
        raise ValueError("plot_camera_centers: no examples")
    methods = list(methods or dict.fromkeys(e["method"] for e in examples))
    keys = list(dict.fromkeys((e["views"], e["category"], e["sequence"]) for e in examples))
    by = {(e["views"], e["category"], e["sequence"], e["method"]): e for e in examples}
    fig, axes = plt.subplots(
        len(keys),
        len(methods),
        squeeze=False,
        dpi=DPI,
        figsize=(2.1 * len(methods), 2.1 * len(keys)),
    )
    for i, key in enumerate(keys):
        for j, m in enumerate(methods):
            ax = axes[i][j]
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(m, fontsize=9)
            e = by.get((*key, m))
            if e is None:
                ax.set_axis_off()
                continue
            _draw_panel(ax, e)
            ax.set_xlabel("x (world)" if i == len(keys) - 1 else "", fontsize=8)
            ax.set_ylabel(f"{key[1]}, C={key[0]}\ny (world)" if j == 0 else "", fontsize=8)
    fig.suptitle(
        "camera centres from above: ground truth black, prediction red;\n"
        "first camera green (square: ground truth, dot: prediction)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.25 / fig.get_figheight()))  # room for the title
    return fig


def _draw_panel(ax, example: dict[str, Any]) -> None:
    """One example's centres: ground truth black, the aligned prediction red, camera 0 green;
    a gray "failed" box where fewer than 3 cameras were registered."""
    from matplotlib.patches import Rectangle

    from ..viz import plot_centers_xy

    gt, pred = aligned_centers(example)
    reg = example["registered"]
    plot_centers_xy(ax, gt, color="k", annotate=False, size=12)
    ax.scatter(gt[:1, 0], gt[:1, 1], color="tab:green", s=30, marker="s", zorder=4)
    if pred is None:
        ax.add_patch(
            Rectangle((0, 0), 1, 1, transform=ax.transAxes, color="0.6", alpha=0.6, zorder=5)
        )
        ax.text(
            0.5,
            0.5,
            f"failed\n{sum(reg)}/{len(reg)} registered",
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize=8,
            zorder=6,
        )
        return
    p = pred[[k for k, r in enumerate(reg) if r]]
    plot_centers_xy(ax, p, color="tab:red", annotate=False, size=12)
    if reg[0]:
        ax.scatter(pred[:1, 0], pred[:1, 1], color="tab:green", s=30, zorder=4)
    for a, b in zip(gt[list(map(bool, reg))], p, strict=True):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="tab:red", linewidth=0.5, alpha=0.5)
    if not all(reg):
        ax.text(
            0.02,
            0.02,
            f"{sum(reg)}/{len(reg)} registered",
            fontsize=6,
            transform=ax.transAxes,
            color="0.4",
        )
