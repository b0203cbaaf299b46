"""``sparsepose-lite figures``: the paper's figures from what ``evaluate`` wrote.

Example::

    sparsepose-lite figures --results results/eval --out results/figures \\
        --checkpoint runs/quick/model.pt
    sparsepose-lite figures --results results      # a `reproduce` folder: the same, shorter

Every figure is written as PNG and PDF (dpi 100) into ``--out`` (default ``RESULTS/figures``)
with a caption line in ``--out/README.md`` saying which claim of the paper it tests:

==========================  ======================================================  ==========
figure                      what it shows                                           source
==========================  ======================================================  ==========
``rot_trans``               RRA@15, t@0.2, CC@0.2 against C (paper: rot-trans-plot)  metrics.csv
``rot_trans_10_30``         RRA@10, RRA@30, CC@0.1 against C                         metrics.csv
``camera_centers``          centres from above, GT black, prediction red             re-run (*)
``ablations``               RRA@15 against C of each ablation run found              ablations/
``lstm_steps``              accuracy against the LSTM steps at inference, 0..50      re-run (*)
``timing``                  seconds per C-view sequence, ratio to ``sparsepose``     metrics.csv
==========================  ======================================================  ==========

(*) ``evaluate`` does not store poses, so these two re-run methods on a few of the same
sequences, with exactly the evaluation's inputs (views, order, crops, seeds); the data root is
read from ``RESULTS/evaluate.json``. What they computed is cached in ``--out``
(``poses.jsonl``, ``lstm_steps.csv``), so a second run (or a reader of committed results)
needs neither the data nor the checkpoint. Without a checkpoint and without a cache, the
``lstm_steps`` figure is skipped (the index says so) and ``camera_centers`` shows only the
methods that need no checkpoint.

The floors (``identity``, ``random``) are drawn as dashed lines in every accuracy figure.
Accuracies are plotted in percent: the line data of a method at C is ``100 *`` the mean over
categories of its ``metrics.csv`` rows (equal to ``summary.json``'s mean).

>>> rows = [{"method": "identity", "views": 3, "category": "a", "rra@15": 0.5},
...         {"method": "identity", "views": 3, "category": "b", "rra@15": 0.25}]
>>> method_curves(rows, "rra@15")
{'identity': ([3], [37.5])}
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

FLOORS = ("identity", "random")
METRICS_MAIN = ("rra@15", "t@0.2", "cc@0.2")
METRICS_OTHER = ("rra@10", "rra@30", "cc@0.1")
LSTM_STEPS = (0, 1, 2, 5, 10, 20, 50)
DPI = 100
CACHE_KEYS = "cache_keys.json"  # the settings each cache in --out was computed with
FIGURES = ("rot_trans", "rot_trans_10_30", "camera_centers", "ablations", "lstm_steps", "timing")

#: The paper's ablations (Sec. 4) as run folders under the ablation directory, in the paper's
#: order, with the model switches that make each one (see :mod:`sparsepose_lite.model.config`).
ABLATIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "full": ("full model", {}),
    "init_only": ("(1) only initial pose", {"init_only": True}),
    "no_resampling": ("(2) no resampling", {"resample_points": False}),
    "mlp": ("(3) MLP instead of LSTM", {"refine_recurrence": "mlp"}),
    "no_posenc": ("(4) no positional encoding", {"refine_positional_encoding": "raw"}),
    "rgb": ("(5) RGB instead of features", {"refine_features": "rgb"}),
    "no_robust": ("(6) no robust kernel", {"robust_loss": False}),
}

CAPTIONS = {
    "rot_trans": "RRA@15, t@0.2 and CC@0.2 against the number of views C for every method "
    "(the paper's rot-trans figure). Claim: learned poses beat COLMAP/OpenCV with few views, "
    "and accuracy grows with C.",
    "rot_trans_10_30": "The same at stricter and looser thresholds (RRA@10, RRA@30, CC@0.1). "
    "Claim: the ranking of methods does not hinge on one threshold.",
    "camera_centers": "Camera centres seen from above (x-y plane of the world), ground truth "
    "black, prediction red (similarity-aligned to the ground truth as CC does), first camera "
    "green; gray box: the method registered fewer than 3 cameras. Claim: the learned method "
    "places cameras where COLMAP fails with sparse views.",
    "ablations": "RRA@15 against C for each ablation run found (same training budget). Claim: "
    "each component (refinement, resampling, LSTM, positional encoding, features, robust "
    "kernel) helps.",
    "lstm_steps": "Accuracy against the number of refinement (LSTM) steps at inference, 0 to "
    "50 (0 = the initial estimate), averaged over C. Claim: refinement improves on the "
    "initial estimate, and 10 steps are about as good as 50.",
    "timing": "Seconds per sequence for each method in the same run on the same machine, and "
    "the ratio to sparsepose. Claim: the learned method is much faster than COLMAP.",
}


# ----------------------------------------------------------------------------- files


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _atomic_write_text(path: Path, text: str) -> None:
    _atomic_write_bytes(path, text.encode("utf-8"))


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
        _atomic_write_bytes(path, buf.getvalue())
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
    others = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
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


# ----------------------------------------------------------------------------- (f)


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


# ----------------------------------------------------------------------------- re-running methods


def _eval_config(results: Path) -> dict[str, Any]:
    path = results / "evaluate.json"
    if not path.is_file():
        raise FileNotFoundError(f"no evaluate.json in {results} (not an evaluate output folder)")
    return json.loads(path.read_text())


def eval_problems(
    data: str | os.PathLike,
    views: Sequence[int],
    sequences: int,
    seed: int = 0,
    categories: Sequence[str] | None = None,
    per_category: bool = True,
):
    """The evaluation's problems, in ``evaluate``'s order: yields ``(C, sequence, sample,
    images_for)`` where ``images_for(method)`` gives the ``PoseProblem`` that ``evaluate``
    gives that method (same frames, order, crops, resolution and seed).

    Args:
        data: the CO3D-format root.
        views: the numbers of views C.
        sequences: the first N sequences of each category (``per_category``) or N in all
            (spread over categories in turn).
        seed: the evaluation seed.
        categories: a subset of the root's categories.
    """
    from .baselines import PoseProblem
    from .data import co3d
    from .data.dataset import CO3DDataset
    from .evaluate import DEFAULT_CROP_SIZE, _FrameSource, _seed_of

    root = Path(data)
    cats = list(categories) if categories else co3d.list_categories(root)
    source = _FrameSource(root)
    datasets: dict[tuple[int, int], CO3DDataset] = {}

    def dataset(C: int, S: int) -> CO3DDataset:
        if (C, S) not in datasets:
            datasets[C, S] = CO3DDataset(
                root, cats, num_views=C, image_size=S, mode="eval", seed=seed, check_files=False
            )
        return datasets[C, S]

    for C in views:
        base = dataset(C, DEFAULT_CROP_SIZE)
        chosen, per_cat = [], {}
        for index, s in enumerate(base.sequences):
            if per_cat.get(s.category, 0) >= sequences or len(s) < C:
                continue
            per_cat[s.category] = per_cat.get(s.category, 0) + 1
            chosen.append(index)
        if not per_category:  # round-robin over categories, N in all
            by_cat: dict[str, list[int]] = {}
            for i in chosen:
                by_cat.setdefault(base.sequences[i].category, []).append(i)
            order = [lst[k] for k in range(sequences) for lst in by_cat.values() if k < len(lst)]
            chosen = order[:sequences]
        for index in chosen:
            seq = base.sequences[index]
            sample = base[index]

            def images_for(method, seq=seq, sample=sample, index=index, C=C):
                if method.crop or not method.needs_images:
                    S = method.image_size or DEFAULT_CROP_SIZE
                    s = sample if S == DEFAULT_CROP_SIZE else dataset(C, S)[index]
                    images, K = s["images"], s["K"]
                else:
                    images, K = source.frames(
                        seq, sample["frame_indices"].tolist(), method.image_size
                    )
                return PoseProblem(
                    images,
                    K,
                    seed=_seed_of(seed, seq.category, seq.sequence_name, C),
                    name=f"{seq.category}/{seq.sequence_name} C={C}",
                )

            yield C, seq, sample, images_for


def _tolist(x) -> list:
    return x.detach().cpu().double().tolist()


def compute_pose_examples(
    data: str | os.PathLike,
    methods: Sequence[str],
    views: Sequence[int] = (3, 9),
    sequences: int = 2,
    checkpoint: str | None = None,
    seed: int = 0,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Poses of ``methods`` on ``sequences`` sequences (different categories) at each C.

    Returns:
        one dict per (C, sequence, method): ``method, views, category, sequence`` and lists
        ``R, t`` (prediction), ``R_gt, t_gt`` (world ground truth), ``registered``.
    """
    import torch
    from tqdm import tqdm

    from .baselines import get_method

    models = {m: get_method(m, checkpoint=checkpoint) for m in methods}
    out = []
    problems = list(eval_problems(data, views, sequences, seed, per_category=False))
    bar = tqdm(
        total=len(problems) * len(models),
        desc="figures: poses",
        unit="run",
        disable=not progress,
        dynamic_ncols=True,
    )
    for C, seq, sample, images_for in problems:
        for name, method in models.items():
            try:
                res = method(images_for(method))
                R, t, reg = res.R, res.t, res.registered
            except Exception as err:  # noqa: BLE001 -- as evaluate: a failure is unregistered
                bar.write(f"figures: {name} failed on {seq.sequence_name} C={C}: {err}")
                R, t = torch.eye(3).expand(C, 3, 3), torch.zeros(C, 3)
                reg = torch.zeros(C, dtype=torch.bool)
            out.append(
                {
                    "method": name,
                    "views": C,
                    "category": seq.category,
                    "sequence": seq.sequence_name,
                    "R": _tolist(R),
                    "t": _tolist(t),
                    "registered": [bool(b) for b in reg.tolist()],
                    "R_gt": _tolist(sample["R"]),
                    "t_gt": _tolist(sample["t"]),
                }
            )
            bar.update(1)
    bar.close()
    return out


def aligned_centers(example: dict[str, Any]):
    """Ground-truth centres ``(C, 3)`` and predicted centres similarity-aligned to them on the
    registered cameras (Umeyama, as the CC metric), ``None`` when fewer than 3 registered."""
    import torch

    from .alignment import umeyama
    from .cameras import camera_centers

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
    from matplotlib.patches import Rectangle

    from .viz import plot_centers_xy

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
            gt, pred = aligned_centers(e)
            reg = e["registered"]
            plot_centers_xy(ax, gt, color="k", annotate=False, size=12)
            ax.scatter(gt[:1, 0], gt[:1, 1], color="tab:green", s=30, marker="s", zorder=4)
            if pred is None:
                ax.add_patch(
                    Rectangle(
                        (0, 0), 1, 1, transform=ax.transAxes, color="0.6", alpha=0.6, zorder=5
                    )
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
            else:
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
            ax.set_xlabel("x (world)" if i == len(keys) - 1 else "", fontsize=8)
            ax.set_ylabel(f"{key[1]}, C={key[0]}\ny (world)" if j == 0 else "", fontsize=8)
    fig.suptitle(
        "camera centres from above: ground truth black, prediction red;\n"
        "first camera green (square: ground truth, dot: prediction)",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def lstm_steps_poses(
    checkpoint: str | os.PathLike,
    data: str | os.PathLike,
    views: Sequence[int] = (3, 5, 9),
    sequences: int = 1,
    max_steps: int = max(LSTM_STEPS),
    seed: int = 0,
    progress: bool = True,
):
    """The checkpoint's poses after 0..``max_steps`` refinement steps on the evaluation's
    problems: yields ``(C, sequence, sample, R_steps (S+1, C, 3, 3), t_steps (S+1, C, 3))``.

    The model runs once per problem with ``refine_steps = max_steps``. The refiner's sample
    points come from one generator, drawn step after step, so step k of this run equals a run
    with ``refine_steps = k`` (and at the trained T equals ``evaluate``'s ``sparsepose``; step 0
    is ``init``). An init-only model yields step 0 alone.
    """
    from tqdm import tqdm

    from .model.inference import load_model, predict_poses

    model = load_model(checkpoint)
    if model.refiner is not None:
        model.refiner.cfg = model.refiner.cfg.replace(refine_steps=max(1, int(max_steps)))

    class _Crop:  # what evaluate gives the learned methods: crops at the model's size
        crop, needs_images, image_size = True, True, model.cfg.image_size

    problems = list(eval_problems(data, views, sequences, seed))
    for C, seq, sample, images_for in tqdm(
        problems, desc="figures: LSTM steps", unit="seq", disable=not progress, dynamic_ncols=True
    ):
        problem = images_for(_Crop)
        pred = predict_poses(model, problem.images, problem.K, return_steps=True, seed=problem.seed)
        yield C, seq, sample, pred["R_steps"], pred["t_steps"]


def lstm_steps_records(
    checkpoint: str | os.PathLike,
    data: str | os.PathLike,
    views: Sequence[int] = (3, 5, 9),
    sequences: int = 1,
    steps: Sequence[int] = LSTM_STEPS,
    seed: int = 0,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Metrics of the checkpoint after each number of refinement steps in ``steps``
    (poses from :func:`lstm_steps_poses`; step 0 = the initial estimate).

    Returns:
        one dict per (steps, C, sequence) with ``steps, views, category, sequence`` and the
        metric keys.
    """
    from .metrics import camera_metrics

    steps = sorted({int(s) for s in steps})
    if steps[0] < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    out = []
    for C, seq, sample, R_steps, t_steps in lstm_steps_poses(
        checkpoint, data, views, sequences, steps[-1], seed, progress
    ):
        for k in steps:
            if k >= R_steps.shape[0]:
                continue  # an init-only model has step 0 only
            m = camera_metrics(R_steps[k].double(), t_steps[k].double(), sample["R"], sample["t"])
            out.append(
                {
                    "steps": k,
                    "views": C,
                    "category": seq.category,
                    "sequence": seq.sequence_name,
                    **m,
                }
            )
    return out


def lstm_steps_curve(records: Sequence[dict[str, Any]], metric: str) -> tuple[list[int], list]:
    """``(steps, values %)``: per number of steps, the mean over C of the mean over
    categories (the evaluation's averaging)."""
    from .metrics import aggregate_metrics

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


# ----------------------------------------------------------------------------- caches


def _write_jsonl(path: Path, records: Sequence[dict]) -> None:
    _atomic_write_text(path, "".join(json.dumps(r, sort_keys=True) + "\n" for r in records))


def _read_jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _write_csv(path: Path, records: Sequence[dict]) -> None:
    import io

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(records[0]), lineterminator="\n")
    w.writeheader()
    for r in records:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    _atomic_write_text(path, buf.getvalue())


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k not in ("category", "sequence", "method"):
                try:
                    r[k] = int(v)
                except ValueError:
                    r[k] = float(v)
    return rows


# ----------------------------------------------------------------------------- all of them


def make_figures(
    results: str | os.PathLike,
    out: str | os.PathLike | None = None,
    checkpoint: str | os.PathLike | None = None,
    data: str | os.PathLike | None = None,
    ablations: str | os.PathLike | None = None,
    pose_methods: Sequence[str] | None = None,
    pose_views: Sequence[int] = (3, 9),
    pose_sequences: int = 2,
    steps_views: Sequence[int] | None = None,
    steps_sequences: int = 1,
    steps: Sequence[int] = LSTM_STEPS,
    only: Sequence[str] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Write every figure (PNG + PDF) and ``README.md`` into ``out``; see the module docstring.

    Args:
        results: an ``evaluate`` output folder (``metrics.csv``, ``evaluate.json``).
        out: figure folder (default ``results/figures``).
        checkpoint: model weights, for ``lstm_steps`` and the learned methods of
            ``camera_centers`` (not needed when ``out`` holds their caches).
        data: the test root (default: the one named in ``evaluate.json``).
        ablations: folder of ablation evaluations (default ``results/ablations``).
        pose_methods: methods of ``camera_centers`` (default: the evaluated non-floors, and
            ``identity``).
        pose_views, pose_sequences: C values and number of sequences of ``camera_centers``.
        steps_views, steps_sequences: C values (default: those evaluated, at most 3) and
            sequences per category of ``lstm_steps``.
        steps: the numbers of LSTM steps.
        only: a subset of :data:`FIGURES`.

    Returns:
        ``{"written": {figure: [paths]}, "skipped": {figure: reason}, "timing": markdown}``.
    """
    results = Path(results)
    out = Path(out) if out is not None else results / "figures"
    only = list(only or FIGURES)
    unknown = [f for f in only if f not in FIGURES]
    if unknown:
        raise ValueError(f"unknown figures {unknown}; choose from {list(FIGURES)}")
    rows = read_metrics_csv(results / "metrics.csv")
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {}
    skipped: dict[str, str] = {}
    timing_md = ""
    evaluated = list(dict.fromkeys(r["method"] for r in rows))
    floor_rows = [r for r in rows if r["method"] in FLOORS]
    cfg = None

    def data_root() -> Path:
        nonlocal cfg
        if data is not None:
            return Path(data)
        cfg = cfg or _eval_config(results)
        return Path(cfg["data"])

    def eval_seed() -> int:
        path = results / "evaluate.json"
        return int(json.loads(path.read_text())["seed"]) if path.is_file() else 0

    if "rot_trans" in only:
        fig = plot_accuracy_vs_views(rows, METRICS_MAIN, "rotation and translation accuracy")
        written["rot_trans"] = save_figure(fig, out, "rot_trans")
    if "rot_trans_10_30" in only:
        fig = plot_accuracy_vs_views(rows, METRICS_OTHER, "other thresholds")
        written["rot_trans_10_30"] = save_figure(fig, out, "rot_trans_10_30")
    if "ablations" in only:
        abl = Path(ablations) if ablations is not None else results.parent / "ablations"
        found, missing = find_ablations(abl)
        fig = plot_ablations(found, missing, floor_rows)
        written["ablations"] = save_figure(fig, out, "ablations")
        if missing:
            skipped["ablations (partial)"] = f"not found under {abl}: {', '.join(missing)}"
    if "timing" in only:
        C, table = timing_rows(rows)
        timing_md = timing_markdown(C, table)
        _atomic_write_text(out / "timing.md", timing_md + "\n")
        written["timing"] = [*save_figure(plot_timing(C, table), out, "timing"), out / "timing.md"]
    keys = json.loads((out / CACHE_KEYS).read_text()) if (out / CACHE_KEYS).is_file() else {}
    ckpt_sha = _sha256(checkpoint) if checkpoint is not None else None

    def cached(name: str, key: dict) -> bool:
        """Reuse a cache made with the same settings, or any cache when nothing can be re-run
        (no checkpoint given: a reader of committed results)."""
        if not (out / name).is_file():
            return False
        return keys.get(name) == key or checkpoint is None

    def remember(name: str, key: dict) -> None:
        keys[name] = key
        _atomic_write_text(out / CACHE_KEYS, json.dumps(keys, indent=1, sort_keys=True) + "\n")

    if "camera_centers" in only:
        methods = list(pose_methods or ["identity", *[m for m in evaluated if m not in FLOORS]])
        dropped: list[str] = []
        if checkpoint is None:
            dropped = [m for m in methods if _needs_checkpoint(m)]
            methods = [m for m in methods if m not in dropped]
        key = {
            "methods": methods,
            "views": list(pose_views),
            "sequences": pose_sequences,
            "seed": eval_seed(),
            "checkpoint": ckpt_sha,
        }
        if cached("poses.jsonl", key):
            examples = _read_jsonl(out / "poses.jsonl")
        else:
            if checkpoint is None and dropped:
                skipped["camera_centers (partial)"] = f"no --checkpoint for {dropped}"
            examples = compute_pose_examples(
                data_root(),
                methods,
                pose_views,
                pose_sequences,
                checkpoint=checkpoint,
                seed=eval_seed(),
                progress=progress,
            )
            _write_jsonl(out / "poses.jsonl", examples)
            remember("poses.jsonl", key)
        written["camera_centers"] = save_figure(
            plot_camera_centers(examples), out, "camera_centers"
        )
    if "lstm_steps" in only:
        trained = None
        if checkpoint is not None:
            from .model.inference import load_model

            trained = load_model(checkpoint).cfg.refine_steps
        sv = list(steps_views or _spread(sorted({int(r["views"]) for r in rows}), 3))
        key = {
            "views": sv,
            "sequences": steps_sequences,
            "steps": sorted(steps),
            "seed": eval_seed(),
            "checkpoint": ckpt_sha,
        }
        records = None
        if cached("lstm_steps.csv", key):
            records = _read_csv(out / "lstm_steps.csv")
        elif checkpoint is None:
            skipped["lstm_steps"] = "needs --checkpoint (or a cached lstm_steps.csv)"
        else:
            records = lstm_steps_records(
                checkpoint,
                data_root(),
                sv,
                steps_sequences,
                steps,
                seed=eval_seed(),
                progress=progress,
            )
            _write_csv(out / "lstm_steps.csv", records)
            remember("lstm_steps.csv", key)
        if records:
            written["lstm_steps"] = save_figure(
                plot_lstm_steps(records, floor_rows, trained), out, "lstm_steps"
            )
    write_index(out, written, skipped, results)
    return {"written": written, "skipped": skipped, "timing": timing_md}


def _sha256(path: str | os.PathLike) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _needs_checkpoint(method: str) -> bool:
    from .baselines import method_info

    try:
        return method_info(method).needs_checkpoint
    except ValueError:
        return False


def _spread(values: list[int], n: int) -> list[int]:
    """At most ``n`` of ``values``: the first, the last and evenly between.

    >>> _spread([3, 4, 5, 6, 7, 8, 9], 3), _spread([3, 5], 3)
    ([3, 6, 9], [3, 5])
    """
    if len(values) <= n:
        return values
    idx = sorted({round(i * (len(values) - 1) / (n - 1)) for i in range(n)})
    return [values[i] for i in idx]


def write_index(
    out: Path, written: dict[str, list[Path]], skipped: dict[str, str], results: Path
) -> None:
    """``out/README.md``: one caption line per figure, and what was not made and why."""
    lines = [
        "# Figures",
        "",
        f"Made by `sparsepose-lite figures --results {results}` from `{results}/metrics.csv`"
        " (and the caches `poses.jsonl`, `lstm_steps.csv` here). Floors (identity, random)"
        " are dashed.",
        "",
    ]
    for name in FIGURES:
        if name in written:
            files = ", ".join(f"[{p.suffix[1:]}]({p.name})" for p in written[name])
            lines.append(f"- **{name}** ({files}): {CAPTIONS[name]}")
    if skipped:
        lines += ["", "Not made, or made in part:", ""]
        lines += [f"- {k}: {v}" for k, v in skipped.items()]
    _atomic_write_text(out / "README.md", "\n".join(lines) + "\n")


# ----------------------------------------------------------------------------- command line


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--results",
        required=True,
        help="an `evaluate` output folder, or a `reproduce` one (then its eval/, figures/ and "
        "checkpoint are used)",
    )
    parser.add_argument("--out", default=None, help="figure folder (default RESULTS/figures)")
    parser.add_argument(
        "--checkpoint",
        default=None,
        help="model weights for lstm_steps and camera_centers (re-run there)",
    )
    parser.add_argument(
        "--data", default=None, help="test root (default: the one in RESULTS/evaluate.json)"
    )
    parser.add_argument(
        "--ablations",
        default=None,
        help="folder of ablation evaluations <name>/metrics.csv "
        f"(names: {', '.join(ABLATIONS)}; default RESULTS/../ablations)",
    )
    parser.add_argument(
        "--only", default=None, help=f"comma-separated subset of: {', '.join(FIGURES)}"
    )
    parser.add_argument(
        "--pose-sequences", type=int, default=2, help="sequences in camera_centers (default 2)"
    )
    parser.add_argument(
        "--steps-sequences",
        type=int,
        default=1,
        help="sequences per category in lstm_steps (default 1)",
    )
    parser.add_argument("--threads", type=int, default=None, help="torch threads")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    results, out, checkpoint = Path(args.results), args.out, args.checkpoint
    settings: dict[str, Any] = {
        "pose_sequences": args.pose_sequences,
        "steps_sequences": args.steps_sequences,
    }
    if not (results / "metrics.csv").is_file() and (results / "eval" / "metrics.csv").is_file():
        # a `reproduce` folder: its evaluation, figures folder, checkpoint and figure settings
        out = out or results / "figures"
        if (results / "reproduce.json").is_file():
            plan = json.loads((results / "reproduce.json").read_text())["plan"]
            saved = plan.get("checkpoint")
            if checkpoint is None and saved and Path(saved).is_file():
                checkpoint = saved
            settings.update(
                {
                    k: plan[k]
                    for k in ("pose_views", "pose_sequences", "steps_views", "steps_sequences")
                    if plan.get(k)
                }
            )
            pose = [m for m in plan.get("methods", []) if m != "random"]
            settings["pose_methods"] = pose or None
        results = results / "eval"
    if checkpoint is not None and not Path(checkpoint).is_file():
        raise FileNotFoundError(f"checkpoint not found: {checkpoint}")
    res = make_figures(
        results,
        out,
        checkpoint=checkpoint,
        data=args.data,
        ablations=args.ablations,
        **settings,
        only=[s.strip() for s in args.only.split(",")] if args.only else None,
        progress=not args.quiet,
    )
    for name, paths in res["written"].items():
        print(f"{name}: {', '.join(str(p) for p in paths)}")
    for name, why in res["skipped"].items():
        print(f"{name}: {why}")
    return 0
