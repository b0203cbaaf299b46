"""Accuracy against the baseline (``angles``): every pair's relative-rotation error, binned by
the true angle between its two cameras, for each method whose ``evaluate`` records hold poses.

RRA@15 is a mean over all pairs of cameras; split by the pair's true angle it says *which*
baselines a method gets right (the paper's argument is that learned poses hold at the wide
baselines where feature matching fails). The ground truth is the one each record stores
beside its prediction (``R_gt``, :mod:`sparsepose_lite.evaluation.records`): relative rotations
do not depend on the world frame, so the annotations' cameras serve as they are, and no data
root is read.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from ..baselines.registry import method_label
from ..files import number, read_csv
from .curves import add_notes, line_styles
from .files import DPI

# torch, matplotlib, tqdm and the modules that import them load inside the functions: this module is
# read by --help (sparsepose_lite.cli, through figures.cli), which answers without them.

#: Bin edges of the true pair angle, degrees (the last bin includes 180).
ANGLE_BINS = (0, 20, 40, 60, 90, 120, 150, 180)


def angle_bin_labels(bins: Sequence[float] = ANGLE_BINS) -> list[str]:
    """``["0-20", "20-40", ...]``.

    >>> angle_bin_labels((0, 45, 180))
    ['0-45', '45-180']
    """
    return [f"{lo:g}-{hi:g}" for lo, hi in zip(bins[:-1], bins[1:], strict=True)]


def pair_errors_by_angle(R_pred, R_gt, registered=None) -> tuple[Any, Any]:
    """True angle and relative-rotation error (degrees) of every pair ``i < j``.

    Args:
        R_pred: ``(C, 3, 3)`` predicted world-to-camera rotations; R_gt: ``(C, 3, 3)``;
            registered: optional ``(C,)`` bool (a pair with an unregistered camera has error
            ``inf``, so it counts as wrong, as in RRA).

    Returns:
        ``(true_deg, err_deg)``, each ``(C(C-1)/2,)``.

    >>> import torch
    >>> from sparsepose_lite.rotations import axis_angle_to_matrix
    >>> R_gt = axis_angle_to_matrix(torch.tensor([[0.0, 0, 0], [0, 0, math.pi / 2]]))
    >>> true, err = pair_errors_by_angle(torch.eye(3).expand(2, 3, 3), R_gt)
    >>> [round(float(v), 3) for v in (true[0], err[0])]  # identity guess on a 90-degree pair
    [90.0, 90.0]
    """
    import torch

    from ..metrics import pairwise_rotation_errors
    from ..rotations import geodesic_angle

    err, pairs = pairwise_rotation_errors(R_pred, R_gt, registered)
    R_gt = torch.as_tensor(R_gt, dtype=torch.float64)
    true = torch.rad2deg(geodesic_angle(R_gt[pairs[:, 0]], R_gt[pairs[:, 1]]))
    return true, err


def has_poses(record: dict[str, Any]) -> bool:
    """Whether an ``evaluate`` record holds the predicted and the true rotations (records
    from before evaluate stored them do not)."""
    return "R" in record and "R_gt" in record


def accuracy_by_angle(
    records: Iterable[dict[str, Any]],
    threshold: float = 15.0,
    bins: Sequence[float] = ANGLE_BINS,
) -> list[dict[str, Any]]:
    """Per method and angle bin: the pairs and the fraction within ``threshold`` degrees.

    Args:
        records: ``evaluate`` records (those without ``R`` and ``R_gt`` are skipped).
        threshold: the RRA threshold, degrees.
        bins: bin edges of the true pair angle, degrees.

    Returns:
        rows ``{"method", "angle", "lo", "hi", "pairs", "accuracy"}`` (``accuracy`` is NaN for
        an empty bin), methods in order of appearance.
    """
    import torch

    true_by: dict[str, list] = {}
    err_by: dict[str, list] = {}
    for r in records:
        if not has_poses(r):
            continue
        registered = torch.tensor(r.get("cameras_registered", [True] * len(r["R"])))
        true, err = pair_errors_by_angle(
            torch.tensor(r["R"], dtype=torch.float64),
            torch.tensor(r["R_gt"], dtype=torch.float64),
            registered,
        )
        true_by.setdefault(r["method"], []).append(true)
        err_by.setdefault(r["method"], []).append(err)
    edges = torch.tensor([float(b) for b in bins], dtype=torch.float64)
    rows = []
    for method in true_by:
        true, err = torch.cat(true_by[method]), torch.cat(err_by[method])
        index = torch.bucketize(true, edges[1:-1], right=True)  # bin b: edges[b] <= a < edges[b+1]
        for b, label in enumerate(angle_bin_labels(bins)):
            sel = index == b
            n = int(sel.sum())
            acc = float((err[sel] < threshold).double().mean()) if n else math.nan
            rows.append(
                {
                    "method": method,
                    "angle": label,
                    "lo": float(bins[b]),
                    "hi": float(bins[b + 1]),
                    "pairs": n,
                    "accuracy": acc,
                }
            )
    return rows


def read_angles_csv(path) -> list[dict[str, Any]]:
    """The rows of an ``angles.csv`` (what :func:`accuracy_by_angle` returned, as
    :func:`sparsepose_lite.files.write_csv` wrote it); numbers as int or float."""
    return read_csv(path, {"method": str, "angle": str}, default=number)


def plot_accuracy_by_angle(rows: Sequence[dict[str, Any]], threshold: float = 15.0):
    """Accuracy (%) against the pair angle bin, one line per method; the pair counts below.

    Returns:
        the figure; each line's label is its method name. A line that lies on an earlier one
        is drawn dashed over it, with hollow markers, and a note under the figure says so
        (:func:`~.curves.line_styles`).
    """
    import matplotlib.pyplot as plt

    fig, (ax, axn) = plt.subplots(
        2, 1, figsize=(5.6, 4.4), dpi=DPI, sharex=True, gridspec_kw={"height_ratios": [3, 1]}
    )
    methods = list(dict.fromkeys(r["method"] for r in rows))
    labels = list(dict.fromkeys(r["angle"] for r in rows))
    x = list(range(len(labels)))
    curves = {m: (x, [100 * r["accuracy"] for r in rows if r["method"] == m]) for m in methods}
    styles, notes = line_styles([curves])
    for m, (xs, ys) in curves.items():
        ax.plot(xs, ys, label=method_label(m), **styles[m])
    counts = [r["pairs"] for r in rows if r["method"] == methods[0]] if methods else []
    axn.bar(x[: len(counts)], counts, color="0.6")
    ax.set_ylabel(f"RRA@{threshold:g} of the pairs (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("accuracy against the true angle of the pair", fontsize=10)
    axn.set_ylabel("pairs", fontsize=8)
    axn.set_xticks(x, labels, fontsize=8)
    axn.set_xlabel("true angle between the two cameras (degrees)")
    add_notes(fig, notes)
    return fig


__all__ = [
    "ANGLE_BINS",
    "accuracy_by_angle",
    "angle_bin_labels",
    "has_poses",
    "pair_errors_by_angle",
    "plot_accuracy_by_angle",
    "read_angles_csv",
]
