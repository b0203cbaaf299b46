"""Every figure from an ``evaluate`` folder: :func:`make_figures` and the figure index
``README.md`` (see :mod:`sparsepose_lite.figures`)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..baselines.registry import floor_methods
from ..evaluation.records import RECORDS, latest_records, record_key
from ..files import (
    atomic_write_text,
    read_json,
    read_jsonl,
    sha256_file,
    write_csv,
    write_json,
    write_jsonl,
)
from .angles import accuracy_by_angle, has_poses, plot_accuracy_by_angle, read_angles_csv
from .cameras import plot_camera_centers
from .curves import (
    METRICS_MAIN,
    METRICS_OTHER,
    find_ablations,
    plot_ablations,
    plot_accuracy_vs_views,
    plot_lstm_steps,
)
from .files import read_metrics_csv, save_figure
from .poses import LSTM_STEPS, compute_pose_examples, lstm_steps_records, read_lstm_steps_csv
from .timing import plot_timing, timing_markdown, timing_rows

# torch, matplotlib, tqdm and the modules that import them load inside the functions: this module is
# read by --help (sparsepose_lite.cli, through figures.cli), which answers without them.

CACHE_KEYS = "cache_keys.json"  # the settings each cache in --out was computed with
FIGURES = (
    "rot_trans",
    "rot_trans_10_30",
    "camera_centers",
    "ablations",
    "lstm_steps",
    "timing",
    "angles",
)
#: What ``figures`` writes into its folder: each figure (PNG + PDF), the index, the tables.
WRITES = (
    *(f"{name}.{ext}" for name in FIGURES for ext in ("png", "pdf")),
    "README.md",
    "timing.md",
    "angles.csv",
    "lstm_steps.csv",
    "poses.jsonl",
    CACHE_KEYS,
)


#: One line per figure for the index: what it shows, and which claim of the paper it tests
#: (the figure says whether the evaluation bears the claim out; a caption never does).
CAPTIONS = {
    "rot_trans": "RRA@15, t@0.2 and CC@0.2 (%) against the number of views C, one line per "
    "method, floors dashed (the paper's rot-trans figure). It tests the paper's claim that "
    "SparsePose beats the correspondence-based baselines (here COLMAP and OpenCV) at every C "
    "and improves with C.",
    "rot_trans_10_30": "The same at stricter and looser thresholds: RRA@10, RRA@30, CC@0.1 "
    "(the paper's supplementary threshold figure). It tests whether the ranking of the methods "
    "depends on the threshold.",
    "camera_centers": "Camera centres seen from above (x-y plane of the world) for a few "
    "sequences: ground truth black, prediction red (similarity-aligned to the ground truth as "
    "CC does), first camera green; gray box: the method registered fewer than 3 cameras (the "
    "paper's camera-visualisation figure). The paper shows SparsePose placing cameras where "
    "COLMAP registers none.",
    "ablations": "RRA@15 against C for each ablation run found, all trained with one budget "
    "(the paper's ablation figure). It tests the paper's claim that each component "
    "(refinement, resampling, LSTM, positional encoding, features, robust kernel) helps.",
    "lstm_steps": "Accuracy against the number of refinement (LSTM) steps at inference, 0 to "
    "50 (0 = the initial estimate), averaged over C, with the floors (the paper's "
    "supplementary LSTM-steps figure). It tests the paper's finding that refinement improves "
    "on the initial estimate and that 10 steps do about as well as 50.",
    "timing": "Seconds per sequence of each method, measured in the same run on the same "
    "machine, and the ratio to sparsepose (the paper's timing table, measured on a GPU). It "
    "tests the paper's claim that the learned method is much faster than COLMAP.",
    "angles": "RRA@15 of the camera pairs against the true angle between the two cameras "
    "(all C pooled; an unregistered camera makes its pairs wrong), pair counts below; not a "
    "figure of the paper. It tests the paper's argument that learned poses hold at the wide "
    "baselines where feature matching fails.",
}


def stored_poses(results: Path, ckpt_sha: str | None) -> dict[tuple, dict]:
    """``evaluate``'s records that hold poses, by ``(method, views, category, sequence)``; a
    learned method's only if made with the checkpoint ``ckpt_sha``."""
    from ..baselines import method_info

    out = {}
    for r in read_jsonl(Path(results) / RECORDS):
        if "R" not in r:
            continue
        try:
            learned = method_info(r["method"]).needs_checkpoint
        except ValueError:  # a method this version does not know
            continue
        if learned and r.get("checkpoint") != ckpt_sha:
            continue
        out[record_key(r)] = r
    return out


@dataclass
class _Run:
    """What the figures of one :func:`make_figures` call share: the inputs, the settings the
    caches in ``out`` were made with, and what was written or skipped."""

    results: Path
    out: Path
    rows: list[dict[str, Any]]
    checkpoint: str | os.PathLike | None
    data: str | os.PathLike | None
    progress: bool
    written: dict[str, list[Path]] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    cache_keys: dict[str, Any] = field(default_factory=dict)
    checkpoint_sha: str | None = None

    def __post_init__(self) -> None:
        if (self.out / CACHE_KEYS).is_file():
            self.cache_keys = read_json(self.out / CACHE_KEYS)
        if self.checkpoint is not None:
            self.checkpoint_sha = sha256_file(self.checkpoint)

    @property
    def evaluated(self) -> list[str]:
        return list(dict.fromkeys(r["method"] for r in self.rows))

    @property
    def categories(self) -> list[str]:
        """The evaluated categories: the re-runs score the same sequences, not the root's
        others."""
        return sorted({r["category"] for r in self.rows})

    @property
    def floor_rows(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["method"] in floor_methods()]

    def data_root(self) -> Path:
        """``data``, or the root named in ``results/evaluate.json`` (relative to ``results``)."""
        if self.data is not None:
            return Path(self.data)
        path = self.results / "evaluate.json"
        if not path.is_file():
            raise FileNotFoundError(
                f"no evaluate.json in {self.results} (not an evaluate output folder)"
            )
        return self.results / json.loads(path.read_text())["data"]  # recorded from there

    def eval_seed(self) -> int:
        path = self.results / "evaluate.json"
        return int(json.loads(path.read_text())["seed"]) if path.is_file() else 0

    def cached(self, name: str, key: dict) -> bool:
        """Reuse a cache made with the same settings, or any cache when nothing can be re-run
        (no checkpoint given: a reader of committed results)."""
        if not (self.out / name).is_file():
            return False
        return self.cache_keys.get(name) == key or self.checkpoint is None

    def remember(self, name: str, key: dict) -> None:
        self.cache_keys[name] = key
        write_json(self.out / CACHE_KEYS, self.cache_keys, indent=1)

    def save(self, name: str, fig, *extra: Path) -> None:
        self.written[name] = [*save_figure(fig, self.out, name), *extra]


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
    run = _Run(results, out, rows, checkpoint, data, progress)
    timing_md = ""
    if "rot_trans" in only:
        fig = plot_accuracy_vs_views(rows, METRICS_MAIN, "rotation and translation accuracy")
        run.save("rot_trans", fig)
    if "rot_trans_10_30" in only:
        run.save("rot_trans_10_30", plot_accuracy_vs_views(rows, METRICS_OTHER, "other thresholds"))
    if "ablations" in only:
        folder = Path(ablations) if ablations is not None else results.parent / "ablations"
        _ablations_figure(run, folder)
    if "timing" in only:
        C, table = timing_rows(rows)
        timing_md = timing_markdown(C, table)
        atomic_write_text(out / "timing.md", timing_md + "\n")
        run.save("timing", plot_timing(C, table), out / "timing.md")
    if "camera_centers" in only:
        _camera_centers_figure(run, pose_methods, pose_views, pose_sequences)
    if "lstm_steps" in only:
        _lstm_steps_figure(run, steps_views, steps_sequences, steps)
    if "angles" in only:
        _angles_figure(run)
    write_index(out, run.written, run.skipped, results)
    return {"written": run.written, "skipped": run.skipped, "timing": timing_md}


def _ablations_figure(run: _Run, folder: Path) -> None:
    """``ablations``, when ``folder`` holds at least one evaluated ablation run."""
    found, missing = find_ablations(folder)
    if not found:
        run.skipped["ablations"] = (
            f"no ablation runs under {folder} (`reproduce --full` trains and evaluates them; "
            "the paper's ablations measured as refiner fine-tunes are in docs/ablations_full/, "
            "on the full protocol, and docs/ablations_w15/, on 15-frame windows)"
        )
        return
    run.save("ablations", plot_ablations(found, missing, run.floor_rows))
    if missing:
        run.skipped["ablations (partial)"] = f"not found under {folder}: {', '.join(missing)}"


def _camera_centers_figure(
    run: _Run, pose_methods: Sequence[str] | None, views: Sequence[int], sequences: int
) -> None:
    """``camera_centers``, from the cache ``poses.jsonl`` or the poses :func:`~.poses.
    compute_pose_examples` takes from the records (or runs)."""
    floors = floor_methods()
    first_floor = list(floors[:1])  # identity: every camera at one pose
    methods = list(pose_methods or [*first_floor, *[m for m in run.evaluated if m not in floors]])
    dropped: list[str] = []
    if run.checkpoint is None:
        dropped = [m for m in methods if _needs_checkpoint(m)]
        methods = [m for m in methods if m not in dropped]
    key = {
        "methods": methods,
        "views": list(views),
        "sequences": sequences,
        "seed": run.eval_seed(),
        "checkpoint": run.checkpoint_sha,
    }
    if run.cached("poses.jsonl", key):
        examples = read_jsonl(run.out / "poses.jsonl")
    else:
        if run.checkpoint is None and dropped:
            run.skipped["camera_centers (partial)"] = f"no --checkpoint for {dropped}"
        examples = compute_pose_examples(
            run.data_root(),
            methods,
            views,
            sequences,
            checkpoint=run.checkpoint,
            seed=run.eval_seed(),
            progress=run.progress,
            stored=stored_poses(run.results, run.checkpoint_sha),
            categories=run.categories,
        )
        write_jsonl(run.out / "poses.jsonl", examples)
        run.remember("poses.jsonl", key)
    run.save("camera_centers", plot_camera_centers(examples))


def _lstm_steps_figure(
    run: _Run, views: Sequence[int] | None, sequences: int, steps: Sequence[int]
) -> None:
    """``lstm_steps``, from the cache ``lstm_steps.csv`` or re-run with the checkpoint; the
    T the model was trained with is kept with the cache's settings, for a reader without it."""
    trained = None
    if run.checkpoint is not None:
        from ..model.inference import load_model

        trained = load_model(run.checkpoint).cfg.refine_steps
    sv = list(views or evenly_spread(sorted({int(r["views"]) for r in run.rows}), 3))
    key = {
        "views": sv,
        "sequences": sequences,
        "steps": sorted(steps),
        "seed": run.eval_seed(),
        "checkpoint": run.checkpoint_sha,
        "trained_steps": trained,
    }
    records = None
    if run.cached("lstm_steps.csv", key):
        records = read_lstm_steps_csv(run.out / "lstm_steps.csv")
        trained = trained or run.cache_keys.get("lstm_steps.csv", {}).get("trained_steps")
    elif run.checkpoint is None:
        run.skipped["lstm_steps"] = "needs --checkpoint (or a cached lstm_steps.csv)"
    else:
        records = lstm_steps_records(
            run.checkpoint,
            run.data_root(),
            sv,
            sequences,
            steps,
            seed=run.eval_seed(),
            progress=run.progress,
            categories=run.categories,
        )
        write_csv(run.out / "lstm_steps.csv", records)
        run.remember("lstm_steps.csv", key)
    if records:
        run.save("lstm_steps", plot_lstm_steps(records, run.floor_rows, trained))


def _angles_figure(run: _Run) -> None:
    """``angles``, from the poses and ground truth that the records hold."""
    path = run.results / RECORDS
    records = latest_records(path) if path.is_file() else []
    records = [r for r in records if r["method"] in run.evaluated]
    posed = [m for m in run.evaluated if any(r["method"] == m and has_poses(r) for r in records)]
    unposed = [m for m in run.evaluated if m not in posed]
    if not posed:
        if (run.out / "angles.csv").is_file():  # a table an earlier run computed: redraw it
            table = read_angles_csv(run.out / "angles.csv")
            run.save("angles", plot_accuracy_by_angle(table), run.out / "angles.csv")
            run.skipped["angles (from its table)"] = (
                "the records hold no ground truth (they predate evaluate storing it): redrawn "
                f"from the angles.csv an earlier run computed in {run.out}"
            )
        else:
            run.skipped["angles"] = (
                "no evaluate records with poses and their ground truth in the results folder "
                "(records from before evaluate stored the ground truth: evaluate into a new "
                "--out)"
            )
        return
    table = accuracy_by_angle(records)
    write_csv(run.out / "angles.csv", table)
    run.save("angles", plot_accuracy_by_angle(table), run.out / "angles.csv")
    if unposed:
        run.skipped["angles (partial)"] = (
            f"no stored poses for {', '.join(unposed)} (records from before evaluate "
            "stored the poses and their ground truth; evaluate into a new --out to add them)"
        )


def _needs_checkpoint(method: str) -> bool:
    from ..baselines import method_info

    try:
        return method_info(method).needs_checkpoint
    except ValueError:
        return False


def evenly_spread(values: list[int], n: int) -> list[int]:
    """At most ``n`` of ``values``: the first, the last and evenly between.

    >>> evenly_spread([3, 4, 5, 6, 7, 8, 9], 3), evenly_spread([3, 5], 3)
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
    atomic_write_text(out / "README.md", "\n".join(lines) + "\n")
