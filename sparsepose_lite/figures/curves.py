"""Accuracy curves: accuracy against C (``rot_trans``, ``rot_trans_10_30``), the ablations,
and accuracy against the LSTM steps at inference (``lstm_steps``). Accuracies are in percent;
the floors (``identity``, ``random``) are dashed."""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ..model.config import ABLATIONS
from .files import DPI, read_metrics_csv

FLOORS = ("identity", "random")
METRICS_MAIN = ("rra@15", "t@0.2", "cc@0.2")
METRICS_OTHER = ("rra@10", "rra@30", "cc@0.1")


def method_curves(
    rows: Iterable[dict[str, Any]], metric: str, scale: float = 100.0
) -> dict[str, tuple[list[int], list[float]]]:
    """``{method: (views, values)}``: per (method, C) the mean over categories of ``metric``,
    times ``scale`` (percent by default); methods in order of appearance, C ascending."""
    acc: dict[str, dict[int, list[float]]] = {}
    for r in rows:
        acc.setdefault(r["method"], {}).setdefault(int(r["views"]), []).append(float(r[metric]))
    out = {}
    for m, by_c in acc.items():
        views = sorted(by_c)
        out[m] = (views, [scale * sum(by_c[c]) / len(by_c[c]) for c in views])
    return out


#: Fixed colours, so a method looks the same in every figure (ours red).
METHOD_COLORS = {
    "sparsepose": "tab:red",
    "sparsepose-sync": "darkred",
    "init": "tab:orange",
    "colmap": "tab:blue",
    "opencv": "tab:green",
}


def _style(method: str, index: int) -> dict[str, Any]:
    if method in FLOORS:
        return {
            "linestyle": "--",
            "color": "0.35" if method == "identity" else "0.6",
            "marker": None,
            "linewidth": 1.2,
        }
    others = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "navy", "gold"]
    color = METHOD_COLORS.get(method, others[index % len(others)])
    return {"linestyle": "-", "color": color, "marker": "o", "markersize": 4, "linewidth": 1.6}


# ----------------------------------------------------------------------------- (a), (b), (d)


def plot_accuracy_vs_views(
    rows: Sequence[dict[str, Any]],
    metrics: Sequence[str] = METRICS_MAIN,
    title: str | None = None,
):
    """One panel per metric: accuracy (%) against C, one line per method, floors dashed.

    Args:
        rows: ``metrics.csv`` rows (:func:`read_metrics_csv`).
        metrics: metric columns, one panel each.
        title: figure title.

    Returns:
        the figure; each line's label is its method name.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, len(metrics), figsize=(3.3 * len(metrics), 3.0), dpi=DPI, squeeze=False
    )
    for ax, metric in zip(axes[0], metrics, strict=True):
        curves = method_curves(rows, metric)
        learned = 0
        for m, (views, vals) in curves.items():
            ax.plot(views, vals, label=m, **_style(m, learned))
            learned += m not in FLOORS
        ax.set_xlabel("number of views C")
        ax.set_ylabel(f"{metric.upper() if metric.startswith(('rra', 'cc')) else metric} (%)")
        ax.set_ylim(-2, 102)
        all_views = sorted({c for v, _ in curves.values() for c in v})
        ax.set_xticks(all_views)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def find_ablations(ablation_dir: str | os.PathLike | None) -> tuple[dict[str, list], list[str]]:
    """The ablation runs evaluated under ``ablation_dir/<name>/metrics.csv`` (names of
    :data:`ABLATIONS`), and the names missing there.

    Returns:
        ``({name: rows of the learned method}, [missing names])``.
    """
    found, missing = {}, []
    for name in ABLATIONS:
        path = Path(ablation_dir) / name / "metrics.csv" if ablation_dir else None
        if path is None or not path.is_file():
            missing.append(name)
            continue
        rows = [r for r in read_metrics_csv(path) if r["method"] in ("sparsepose", "init")]
        # the learned method's rows (sparsepose; an init-only model's sparsepose rows are its
        # initial estimate)
        mine = [r for r in rows if r["method"] == "sparsepose"] or rows
        if mine:
            found[name] = mine
        else:
            missing.append(name)
    return found, missing


def plot_ablations(
    found: dict[str, list],
    missing: Sequence[str],
    floor_rows: Sequence[dict] = (),
    metric: str = "rra@15",
):
    """RRA@15 (%) against C, one line per ablation found; missing ones listed in the figure.

    Args:
        found: ``{ablation name: metrics.csv rows of its learned method}``.
        missing: ablation names with no evaluation (written into the figure, never faked).
        floor_rows: ``metrics.csv`` rows of the floors (drawn dashed).
        metric: the metric plotted.

    Returns:
        the figure; each line's label is the ablation name (or the floor's method name).
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.4), dpi=DPI)
    for m, (views, vals) in method_curves(
        [r for r in floor_rows if r["method"] in FLOORS], metric
    ).items():
        ax.plot(views, vals, label=m, **_style(m, 0))
    for i, (name, rows) in enumerate(found.items()):
        views, vals = method_curves(rows, metric)[rows[0]["method"]]
        style = _style("x", i)
        if name == "full":
            style.update(color="k", linewidth=2.2)
        ax.plot(views, vals, label=name, **style)
    ax.set_xlabel("number of views C")
    ax.set_ylabel(f"{metric.upper()} (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if missing:
        text = "not run (missing):\n" + "\n".join(
            ABLATIONS[m][0] if m in ABLATIONS else m for m in missing
        )
        ax.text(1.03, 0.0, text, transform=ax.transAxes, fontsize=7, va="bottom", color="0.3")
    ax.set_title("ablations", fontsize=10)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- (e)


def lstm_steps_curve(records: Sequence[dict[str, Any]], metric: str) -> tuple[list[int], list]:
    """``(steps, values %)``: per number of steps, the mean over C of the mean over
    categories (the evaluation's averaging)."""
    from ..metrics import aggregate_metrics

    xs = sorted({int(r["steps"]) for r in records})
    ys = []
    for k in xs:
        per_c = []
        for C in sorted({int(r["views"]) for r in records}):
            recs = [r for r in records if int(r["steps"]) == k and int(r["views"]) == C]
            if recs:
                per_c.append(aggregate_metrics(recs, keys=(metric,))["mean"][metric])
        ys.append(100.0 * sum(per_c) / len(per_c))
    return xs, ys


def plot_lstm_steps(
    records: Sequence[dict[str, Any]],
    floor_rows: Sequence[dict[str, Any]] = (),
    trained_steps: int | None = None,
    metrics: Sequence[str] = METRICS_MAIN,
):
    """Accuracy (%) against refinement steps at inference (symlog x), floors dashed.

    Args:
        records: :func:`lstm_steps_records` output.
        floor_rows: ``metrics.csv`` rows; the floors are drawn at their mean over the same Cs.
        trained_steps: T the model was trained with (a dotted vertical line).
        metrics: one line each.

    Returns:
        the figure; the method lines are labelled by metric, the floors ``"<floor> <metric>"``.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.4), dpi=DPI)
    colors = ["tab:red", "tab:blue", "tab:orange"]
    cs = sorted({int(r["views"]) for r in records})
    for i, metric in enumerate(metrics):
        xs, ys = lstm_steps_curve(records, metric)
        ax.plot(xs, ys, marker="o", markersize=4, color=colors[i % 3], label=metric)
        for f, (_v, vals) in method_curves(
            [r for r in floor_rows if r["method"] in FLOORS and int(r["views"]) in cs], metric
        ).items():
            ax.axhline(
                sum(vals) / len(vals),
                linestyle="--",
                color=colors[i % 3],
                alpha=0.5 if f == "identity" else 0.3,
                linewidth=1.0,
                label=f"{f} {metric}",
            )
    if trained_steps:
        ax.axvline(
            trained_steps,
            color="0.5",
            linestyle=":",
            linewidth=1.0,
            label=f"trained T={trained_steps}",
        )
    ax.set_xscale("symlog", linthresh=1)
    xs = sorted({int(r["steps"]) for r in records})
    ax.set_xticks(xs)
    ax.set_xticklabels([str(x) for x in xs])
    ax.set_xlim(-0.3, max(xs) * 1.3 + 0.5)
    ax.set_xlabel("refinement steps at inference (0 = initial estimate)")
    ax.set_ylabel("accuracy (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"accuracy vs LSTM steps (mean over C = {', '.join(map(str, cs))})", fontsize=9)
    fig.tight_layout()
    return fig
