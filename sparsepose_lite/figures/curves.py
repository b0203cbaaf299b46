"""Accuracy curves: accuracy against C (``rot_trans``, ``rot_trans_10_30``), the ablations,
and accuracy against the LSTM steps at inference (``lstm_steps``). Accuracies are in percent;
the floors (``identity``, ``random``) are dashed."""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ..baselines.registry import find_method, floor_methods, method_label
from ..model.config import ABLATIONS
from .files import DPI, read_metrics_csv

# torch, matplotlib, tqdm and the modules that import them load inside the functions: this module is
# read by --help (sparsepose_lite.cli, through figures.cli), which answers without them.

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


def _style(method: str, index: int) -> dict[str, Any]:
    """A line's style: the registry's colour (:mod:`~sparsepose_lite.baselines.registry`), so
    a method looks the same in every figure (ours red); the floors dashed."""
    info = find_method(method)
    if info is not None and info.floor:
        return {"linestyle": "--", "color": info.color or "0.6", "marker": None, "linewidth": 1.2}
    others = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "navy", "gold"]
    color = info.color if info is not None and info.color else others[index % len(others)]
    return {"linestyle": "-", "color": color, "marker": "o", "markersize": 4, "linewidth": 1.6}


#: Two lines closer than this (percentage points) at a point would hide one another there.
COINCIDE_POINTS = 0.5

#: How a line that lies on an earlier one is drawn over it: dashed, so that the line beneath
#: shows through the gaps, with larger hollow markers around the filled ones beneath.
ON_TOP = {"linestyle": (0, (4, 2)), "markersize": 7, "markerfacecolor": "none", "linewidth": 1.3}


def line_styles(
    panels: Sequence[dict[str, tuple[list, list]]], tol: float = COINCIDE_POINTS
) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """A style per method, so that every line shows even where two coincide, and the notes
    that say which lines lie on which.

    Methods are drawn in order of first appearance, each over the ones before. A method (not
    a floor) that comes within ``tol`` points of an earlier method's line at any shared x, in
    any panel, is drawn :data:`ON_TOP` in every panel (one style per method keeps the legend
    true).

    Args:
        panels: one ``{method: (xs, ys)}`` per panel (:func:`method_curves`).
        tol: the distance, in the plotted units, below which two points coincide.

    Returns:
        ``({method: matplotlib line keywords}, [one note per method drawn on top]``.

    >>> a, b, c = ([3, 5, 9], [10.0, 20.0, 30.0]), ([3, 5, 9], [10.2, 20.4, 45.0]), ([3], [10.0])
    >>> styles, notes = line_styles([{"a": a, "b": b}, {"a": a, "c": c}])
    >>> styles["a"]["linestyle"], styles["b"]["linestyle"], styles["c"]["linestyle"]
    ('-', (0, (4, 2)), (0, (4, 2)))
    >>> notes[0]
    'b (dashed, hollow markers) lies on a (within 0.5 points) at 2 of 3 points'
    >>> line_styles([{"a": a, "d": ([3, 5, 9], [10.0, 25.0, 35.0])}])[1]  # once in three: apart
    []
    """
    order = list(dict.fromkeys(m for curves in panels for m in curves))
    styles, notes, learned = {}, [], 0
    floors = floor_methods()
    for i, m in enumerate(order):
        styles[m] = _style(m, learned)
        learned += m not in floors
        if m in floors:
            continue
        hits: dict[str, list[int]] = {}  # earlier method: [coinciding points, shared points]
        for curves in panels:
            if m not in curves:
                continue
            mine = dict(zip(*curves[m], strict=True))
            for other in order[:i]:
                if other in floors or other not in curves:
                    continue
                theirs = dict(zip(*curves[other], strict=True))
                shared = [x for x in mine if x in theirs]
                count = hits.setdefault(other, [0, 0])
                count[0] += sum(abs(mine[x] - theirs[x]) <= tol for x in shared)
                count[1] += len(shared)
        best = max(hits, key=lambda o: hits[o][0], default=None)
        if best is not None and hits[best][0] and 2 * hits[best][0] >= hits[best][1]:
            styles[m].update(ON_TOP)
            k, n = hits[best]
            notes.append(
                f"{m} (dashed, hollow markers) lies on {best} (within {tol:g} points) "
                f"at {k} of {n} points"
            )
    return styles, notes


def add_notes(fig, notes: Sequence[str], fontsize: float = 7.5) -> None:
    """Lay ``fig`` out with ``notes`` written under it, one per line: the figure grows by
    their height, so the panels keep theirs (nothing is added when there are none)."""
    if not notes:
        fig.tight_layout()
        return
    extra = 0.16 * len(notes) + 0.1  # inches
    height = fig.get_figheight()
    fig.set_figheight(height + extra)
    fig.tight_layout(rect=(0, extra / (height + extra), 1, 1))
    fig.text(0.01, 0.01, "\n".join(notes), fontsize=fontsize, va="bottom", color="0.25")


def metric_label(metric: str) -> str:
    """The name of a metric on an axis: ``"rra@15"`` -> ``"RRA@15"``, ``"t@0.2"`` as it is.

    >>> metric_label("cc@0.2"), metric_label("t@0.2")
    ('CC@0.2', 't@0.2')
    """
    return metric.upper() if metric.startswith(("rra", "cc")) else metric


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
        the figure; each line's label is its method name. A line that lies on an earlier one
        is drawn dashed over it, with hollow markers, and a note under the figure says so
        (:func:`line_styles`).
    """
    import matplotlib.pyplot as plt

    panels = [method_curves(rows, metric) for metric in metrics]
    styles, notes = line_styles(panels)
    fig, axes = plt.subplots(
        1, len(metrics), figsize=(3.3 * len(metrics), 3.0), dpi=DPI, squeeze=False
    )
    for ax, metric, curves in zip(axes[0], metrics, panels, strict=True):
        for m, (views, vals) in curves.items():
            ax.plot(views, vals, label=method_label(m), **styles[m])
        ax.set_xlabel("number of views C")
        ax.set_ylabel(f"{metric_label(metric)} (%)")
        ax.set_ylim(-2, 102)
        all_views = sorted({c for v, _ in curves.values() for c in v})
        ax.set_xticks(all_views)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    add_notes(fig, notes)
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
    title: str = "ablations",
):
    """RRA@15 (%) against C, one line per ablation found; missing ones listed in the figure.

    Args:
        found: ``{ablation name: metrics.csv rows of its learned method}``.
        missing: ablation names with no evaluation (written into the figure, never faked).
        floor_rows: ``metrics.csv`` rows of the floors (drawn dashed), measured on the same
            views as the ablations.
        metric: the metric plotted.
        title: the figure's title: say where the ablations were measured when it is not the
            evaluation's own protocol.

    Returns:
        the figure; each line's label is the ablation name (or the floor's method name).
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.4), dpi=DPI)
    for m, (views, vals) in method_curves(
        [r for r in floor_rows if r["method"] in floor_methods()], metric
    ).items():
        ax.plot(views, vals, label=method_label(m), **_style(m, 0))
    for i, (name, rows) in enumerate(found.items()):
        views, vals = method_curves(rows, metric)[rows[0]["method"]]
        style = _style("x", i)
        if name == "full":
            style.update(color="k", linewidth=2.2)
        ax.plot(views, vals, label=name, **style)
    ax.set_xlabel("number of views C")
    ax.set_ylabel(f"{metric_label(metric)} (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    if missing:
        text = "not run (missing):\n" + "\n".join(
            ABLATIONS[m][0] if m in ABLATIONS else m for m in missing
        )
        ax.text(1.03, 0.0, text, transform=ax.transAxes, fontsize=7, va="bottom", color="0.3")
    ax.set_title(title, fontsize=10)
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
    """Accuracy (%) against refinement steps at inference (symlog x), with the floors.

    Args:
        records: :func:`lstm_steps_records` output.
        floor_rows: ``metrics.csv`` rows; the floors are drawn at their mean over the same Cs,
            in the colour of their metric (identity dashed, random dotted).
        trained_steps: T the model was trained with (a vertical dash-dotted line).
        metrics: one line each.

    Returns:
        the figure; the method lines are labelled by metric, the floors ``"<floor> <metric>"``.
        The legend names each metric once and each floor's line style once.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(5.2, 3.4), dpi=DPI)
    colors = ["tab:red", "tab:blue", "tab:orange"]
    floors = floor_methods()
    floor_dashes = dict(zip(floors, ("--", ":", "-."), strict=False))
    cs = sorted({int(r["views"]) for r in records})
    handles = []
    for i, metric in enumerate(metrics):
        xs, ys = lstm_steps_curve(records, metric)
        (line,) = ax.plot(xs, ys, marker="o", markersize=4, color=colors[i % 3], label=metric)
        handles.append((line, metric_label(metric)))
        for f, (_v, vals) in method_curves(
            [r for r in floor_rows if r["method"] in floors and int(r["views"]) in cs], metric
        ).items():
            ax.axhline(
                sum(vals) / len(vals),
                linestyle=floor_dashes[f],
                color=colors[i % 3],
                alpha=0.6,
                linewidth=1.0,
                label=f"{method_label(f)} {metric}",
            )
    for f in sorted({r["method"] for r in floor_rows if r["method"] in floors}):
        proxy = Line2D([], [], color="0.3", linestyle=floor_dashes[f], linewidth=1.0)
        handles.append((proxy, f"{method_label(f)} floor (its metric's colour)"))
    if trained_steps:
        line = ax.axvline(
            trained_steps,
            color="0.4",
            linestyle="-.",
            linewidth=1.0,
            label=f"trained T={trained_steps}",
        )
        handles.append((line, f"trained with T = {trained_steps}"))
    ax.set_xscale("symlog", linthresh=1)
    xs = sorted({int(r["steps"]) for r in records})
    ax.set_xticks(xs)
    ax.set_xticklabels([str(x) for x in xs])
    ax.set_xlim(-0.3, max(xs) * 1.3 + 0.5)
    ax.set_xlabel("refinement steps at inference (0 = initial estimate)")
    ax.set_ylabel("accuracy (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(*zip(*handles, strict=True), fontsize=8, loc="upper left", ncol=2)
    ax.set_title(f"accuracy vs LSTM steps (mean over C = {', '.join(map(str, cs))})", fontsize=9)
    fig.tight_layout()
    return fig
