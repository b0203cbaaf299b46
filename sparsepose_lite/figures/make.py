"""Every figure from an ``evaluate`` folder: :func:`make_figures` and the figure index
``README.md`` (see :mod:`sparsepose_lite.figures`)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .angles import accuracy_by_angle, latest_records, plot_accuracy_by_angle
from .cameras import plot_camera_centers
from .curves import (
    FLOORS,
    METRICS_MAIN,
    METRICS_OTHER,
    find_ablations,
    plot_ablations,
    plot_accuracy_vs_views,
    plot_lstm_steps,
)
from .files import _atomic_write_text, read_metrics_csv, save_figure
from .poses import (
    LSTM_STEPS,
    _read_csv,
    _read_jsonl,
    _write_csv,
    _write_jsonl,
    compute_pose_examples,
    lstm_steps_records,
)
from .timing import plot_timing, timing_markdown, timing_rows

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
    "angles": "RRA@15 of the camera pairs against the true angle between the two cameras "
    "(all C pooled; an unregistered camera makes its pairs wrong), pair counts below. Claim: "
    "learned poses hold at the wide baselines where feature matching fails.",
}


def _eval_config(results: Path) -> dict[str, Any]:
    path = results / "evaluate.json"
    if not path.is_file():
        raise FileNotFoundError(f"no evaluate.json in {results} (not an evaluate output folder)")
    return json.loads(path.read_text())


def stored_poses(results: Path, ckpt_sha: str | None) -> dict[tuple, dict]:
    """``evaluate``'s records that hold poses, by ``(method, views, category, sequence)``; a
    learned method's only if made with the checkpoint ``ckpt_sha``."""
    from ..baselines import method_info
    from ..evaluate import RECORDS, read_records

    path = Path(results) / RECORDS
    if not path.is_file():
        return {}
    out = {}
    for r in read_records(path):
        if "R" not in r:
            continue
        try:
            learned = method_info(r["method"]).needs_checkpoint
        except ValueError:  # a method this version does not know
            continue
        if learned and r.get("checkpoint") != ckpt_sha:
            continue
        out[r["method"], int(r["views"]), r["category"], r["sequence"]] = r
    return out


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
    from ..evaluate import _sha256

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
                stored=stored_poses(results, ckpt_sha),
            )
            _write_jsonl(out / "poses.jsonl", examples)
            remember("poses.jsonl", key)
        written["camera_centers"] = save_figure(
            plot_camera_centers(examples), out, "camera_centers"
        )
    if "lstm_steps" in only:
        trained = None
        if checkpoint is not None:
            from ..model.inference import load_model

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
    if "angles" in only:
        from ..evaluate import RECORDS

        records = latest_records(results / RECORDS) if (results / RECORDS).is_file() else []
        records = [r for r in records if r["method"] in evaluated]
        posed = [m for m in evaluated if any(r["method"] == m and "R" in r for r in records)]
        unposed = [m for m in evaluated if m not in posed]
        if not posed:
            skipped["angles"] = "no evaluate records with poses in the results folder"
        else:
            table = accuracy_by_angle(records, data_root())
            _write_csv(out / "angles.csv", table)
            fig = plot_accuracy_by_angle(table)
            written["angles"] = [*save_figure(fig, out, "angles"), out / "angles.csv"]
            if unposed:
                skipped["angles (partial)"] = (
                    f"no stored poses for {', '.join(unposed)} (records from before evaluate "
                    "stored them; rerun evaluate for these methods)"
                )
    write_index(out, written, skipped, results)
    return {"written": written, "skipped": skipped, "timing": timing_md}


def _needs_checkpoint(method: str) -> bool:
    from ..baselines import method_info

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
