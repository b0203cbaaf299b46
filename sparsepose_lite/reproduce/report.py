"""``REPORT.md`` of a ``reproduce`` run: the plan, the command, the machine, the tables, the
paper's targets checked, the timings and the figures."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import torch

from .. import __version__
from ..baselines import registry
from ..evaluation.reports import markdown_tables
from ..figures import CAPTIONS, FIGURES, read_metrics_csv, timing_rows
from ..files import atomic_write_text, read_json, sha256_file
from ..model.inference import load_model
from .plan import Plan, recorded_plan


def machine_info() -> dict[str, Any]:
    """CPU, cores, torch threads, versions, GPU: the conditions of every timing."""

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu or "unknown",
        "cores": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "sparsepose_lite": __version__,
        "gpu": torch.cuda.get_device_name(0) if torch.cuda.is_available() else "none used",
    }


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def check_targets(summary: dict[str, Any], C_timing: int, timing: list[dict]) -> list[str]:
    """The targets, each as one markdown line saying met / not met with the numbers."""
    res = summary["results"]
    views = [str(c) for c in summary["views"]]
    lines = []

    def rra(m, c):
        return 100 * res[m][c]["mean"]["rra@15"]

    comparisons = (  # (ours, other, margin): the paper's claims, then the departure's gain
        ("sparsepose", "colmap", 30.0),
        ("sparsepose", "init", 0.0),
        ("sparsepose-sync", "colmap", 30.0),
        ("sparsepose-sync", "sparsepose", 0.0),
        ("sparsepose-search", "colmap", 30.0),
        ("sparsepose-search", "sparsepose", 0.0),  # the search stage's gain
        ("sparsepose-search", "search", 0.0),  # the refiner's, on the search's poses
    )
    for ours, other, margin in comparisons:
        if ours not in res:
            continue
        if other not in res:
            lines.append(f"- {ours} vs {other}: not evaluated")
            continue
        common = [c for c in views if c in res[ours] and c in res[other]]
        gaps = {c: rra(ours, c) - rra(other, c) for c in common}
        ok = bool(gaps) and all(g > margin if margin == 0 else g >= margin for g in gaps.values())
        want = f" by at least {margin:.0f} points" if margin else ""
        small = ok and margin == 0 and min(gaps.values()) < 1.0
        lines.append(
            f"- {ours} beats {other}{want} in RRA@15 at every C: "
            f"**{'met' if ok else 'not met'}"
            + (", but by under 1 point somewhere: within this protocol's noise" if small else "")
            + "** (gap per C: "
            + ", ".join(f"{c}: {g:+.1f}" for c, g in gaps.items())
            + ")"
        )
    secs = {r["method"]: r for r in timing}
    for ours in ("sparsepose", "sparsepose-sync", "sparsepose-search"):
        if "colmap" in secs and ours in secs:
            ratio = secs["colmap"]["seconds"] / max(secs[ours]["seconds"], 1e-12)
            lines.append(
                f"- {ours} at least 20x faster than colmap per {C_timing}-view "
                f"sequence: **{'met' if ratio >= 20 else 'not met'}** "
                f"({ratio:.3g}x)"
            )
    floors = [m for m in registry.floor_methods() if m in res]
    learned = [m for m in registry.registered_methods() if registry.method_spec(m).learned]
    for m in dict.fromkeys([comparisons[0][0], *learned]):  # the paper's model first
        if m in res and floors:
            beats = all(rra(m, c) > max(rra(f, c) for f in floors) for c in views if c in res[m])
            lines.append(
                f"- {m} above both floors in RRA@15 at every C: **{'yes' if beats else 'no'}**"
            )
    return lines


def write_report(
    out: Path,
    plan: Plan,
    command: str,
    machine: dict,
    stages: dict[str, float],
    figures: dict[str, Any],
    ablations: dict | None,
    generated: dict,
) -> Path:
    """``out/REPORT.md``: plan, command, machine, tables, figures, targets, timings."""
    commit = _git_commit()
    lines = [
        "# sparsepose-lite: reproduction report",
        "",
        f"Made by `{command}` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
        + (f" at commit `{commit}`" if commit else "")
        + ".",
        "",
        "## Plan",
        "",
        recorded_plan(plan, out).describe(),
        _checkpoint_line(Path(plan.checkpoint)),
        f"- test set this run: {generated}",
        "",
        "## Machine",
        "",
        *[f"- {k}: {v}" for k, v in machine.items()],
        "",
        *_results_lines(out, figures, stages),
        *_figure_lines(out, figures),
        *_ablation_lines(ablations),
    ]
    path = out / "REPORT.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def _checkpoint_line(ckpt: Path) -> str:
    if not ckpt.is_file():
        return "- checkpoint: not used"
    return f"- checkpoint sha256: `{sha256_file(ckpt)[:16]}`" + _model_line(ckpt)


def _results_lines(out: Path, figures: dict[str, Any], stages: dict[str, float]) -> list[str]:
    """The evaluation's tables, the targets checked, and the timings."""
    summary = read_json(out / "eval" / "summary.json")
    C_t, timing = timing_rows(read_metrics_csv(out / "eval" / "metrics.csv"))
    tables = markdown_tables(summary).split("\n", 3)[-1]  # drop its title and data line
    return [
        "## Results (evaluation)",
        "",
        tables.replace("## ", "### ").strip(),
        "",
        "## Targets (checked on this run)",
        "",
        *check_targets(summary, C_t, timing),
        "",
        "## Timing",
        "",
        figures.get("timing") or "",
        "",
        "Wall time of each step of this run (seconds). A rerun into the same folder resumes:",
        "records and figure caches made before (same checkpoint and settings) are reused, so",
        "these count only this run's work; the per-sequence seconds above are each record's own.",
        "",
        "| step | seconds |",
        "|---|---:|",
        *[f"| {k} | {v:.1f} |" for k, v in stages.items()],
        "",
    ]


def _figure_lines(out: Path, figures: dict[str, Any]) -> list[str]:
    """Each figure written (its PNG linked, its caption), then what was not made."""
    lines = ["## Figures", ""]
    for name in FIGURES:
        paths = figures["written"].get(name)
        if not paths:
            continue
        png = next((p for p in paths if p.suffix == ".png"), None)
        rel = os.path.relpath(png, out) if png else ""
        lines += [f"### {name}", "", f"![{name}]({rel})", "", CAPTIONS[name], ""]
    if figures["skipped"]:
        lines += ["Not made, or made in part:", ""]
        lines += [f"- {k}: {v}" for k, v in figures["skipped"].items()] + [""]
    return lines


def _ablation_lines(ablations: dict | None) -> list[str]:
    """The ablations' common budget and each run's time (nothing without ablations)."""
    if not ablations:
        return []
    b = ablations["budget"]
    return [
        "## Ablation budget",
        "",
        f"Every ablation but (1): {b['recipe']}, {b['steps']} steps, batch "
        f"{b['batch_size']}, lr {b['lr']}, with the views of {b['source']} (curriculum "
        f"{b['curriculum']}, data {b['data']}); only the switch changes. (1) is the "
        "checkpoint's own initial estimate.",
        "",
        "| ablation | switch | seconds (train + evaluate) |",
        "|---|---|---:|",
        *[
            f"| {r['label']} | `{r['switch']}` | {r['seconds']:.0f} |"
            for r in ablations["runs"].values()
        ],
        "",
    ]


def _model_line(path: Path) -> str:
    try:
        c = load_model(path).cfg
    except (ValueError, FileNotFoundError) as err:
        return f" (not loadable: {err})"
    return (
        f"; model: {c.image_size} px input, encoder {c.encoder}, T = {c.refine_steps} "
        f"refinement steps, P = {c.n_points} points" + (", init only" if c.init_only else "")
    )
