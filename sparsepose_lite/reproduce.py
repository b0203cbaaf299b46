"""``sparsepose-lite reproduce``: the paper's comparisons, figures and a report, in one command.

Example::

    sparsepose-lite reproduce --quick            # about 10 minutes on 2 CPU cores
    sparsepose-lite reproduce --full             # the whole protocol and the ablations

Steps (each resumes where an interrupted run stopped):

1. **Test set.** If ``--data`` (default ``data/generated/test``, git-ignored) lacks the
   sequences the plan needs, they are generated there (``sparsepose-lite generate --split
   test``: held-out categories, 100-frame orbits at 128 px, seed 0; an existing root keeps its
   own settings and is only completed).
2. **Evaluation** (``sparsepose-lite evaluate``) of the checkpoint (``sparsepose`` and its
   initial estimate ``init``) and the baselines (``identity``, ``random``, ``opencv``,
   ``colmap``) into ``OUT/eval``. A baseline whose library is not installed is skipped, with
   one line saying so, and the report lists it.
3. **Ablations** (``--full`` only): :func:`sparsepose_lite.train.train` once per switch of
   :data:`sparsepose_lite.figures.ABLATIONS` with the *same budget*: the run config the
   checkpoint was trained with (its ``run_config``; the ``quick`` preset if it has none) --
   the same steps, batch size, learning rate, curriculum and data -- with only the ablation's
   model switch changed (``--ablation-steps`` overrides the steps of all of them alike).
   Every run starts from scratch (a checkpoint fine-tuned from an earlier stage, ``init_from``,
   gives its budget but not its starting weights, which no ablation could share), and the
   ``full`` model is the paper's, with the adaptive robust kernel (``robust_scale_init="auto"``)
   even where the checkpoint trained without it, so that ablation (6) differs from it.
   Each is evaluated like the checkpoint (method ``sparsepose``) into ``OUT/ablations/NAME``.
4. **Figures** (``sparsepose-lite figures``) into ``OUT/figures``.
5. **Report**: ``OUT/REPORT.md`` with the plan, the command, the machine, the tables, the
   figures, the paper's targets checked, and the time of each step.

The quick plan: every held-out category, 1 sequence each, C in {3, 5, 7, 9}; the camera-centre
figure on 2 sequences at C = 3 and 9; the LSTM-steps curve on C = 3, 6, 9. The full plan: 13
sequences per category (8 categories: 104 sequences per C, the issue's 100), C = 3..9, and
the seven ablation runs: hours on 2 CPU cores (measured: the quick plan took about 4 minutes
with the CPU shared; COLMAP and OpenCV take about 5 s per 9-view sequence there).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

# = sparsepose_lite.model.inference.SHIPPED_CHECKPOINT (spelled out: no torch import for --help)
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "sparsepose-quick.pt"
DEFAULT_DATA = Path("data/generated/test")
DEFAULT_OUT = Path("results")
#: How ``reproduce`` writes a test root that does not exist yet (``generate``'s arguments).
GENERATE_SETTINGS = {"frames": 100, "image_size": 128, "seed": 0}


@dataclass
class Plan:
    """What one ``reproduce`` run does (printed before any work, and in the report).

    Attributes:
        mode: ``"quick"`` or ``"full"``.
        data: the test root.
        sequences: sequences per category for the evaluation.
        views: the numbers of views C.
        methods: evaluated methods (learned ones need ``checkpoint``).
        checkpoint: the model weights.
        categories: a subset of the test categories (``None``: all).
        generate: ``generate``'s settings for a root that does not exist yet.
        pose_views, pose_sequences: the camera-centre figure.
        steps_views, steps_sequences: the LSTM-steps figure (``steps_views`` ``None``: 3 of
            ``views``, the first, the middle and the last).
        ablations: train and evaluate the ablations.
        ablation_steps: steps of every ablation run (``None``: the checkpoint's budget).
        seed: the evaluation seed.
        not_installed: ``{method: why}`` for the methods skipped because their library is
            not installed (filled in by :func:`reproduce`).
    """

    mode: str
    data: str
    sequences: int
    views: list[int]
    methods: list[str]
    checkpoint: str
    categories: list[str] | None = None
    generate: dict[str, Any] = field(default_factory=lambda: dict(GENERATE_SETTINGS))
    pose_views: list[int] = field(default_factory=lambda: [3, 9])
    pose_sequences: int = 2
    steps_views: list[int] | None = None
    steps_sequences: int = 1
    ablations: bool = False
    ablation_steps: int | None = None
    seed: int = 0
    not_installed: dict[str, str] = field(default_factory=dict)

    def describe(self) -> str:
        """The plan as markdown bullet points."""
        cats = ", ".join(self.categories) if self.categories else "all held-out test categories"
        lines = [
            f"- mode: **{self.mode}**",
            f"- test set: `{self.data}` ({cats}); if absent, generated with {self.generate}",
            f"- evaluation: {self.sequences} sequence(s) per category, C = "
            f"{', '.join(map(str, self.views))}, seed {self.seed}",
            f"- methods: {', '.join(self.methods)}",
            *[f"- not installed, skipped: {why}" for why in self.not_installed.values()],
            f"- checkpoint: `{self.checkpoint}`",
            f"- camera-centre figure: {self.pose_sequences} sequence(s) at C = "
            f"{', '.join(map(str, self.pose_views))}; LSTM-steps figure: "
            f"{self.steps_sequences} sequence(s) per category at C = "
            f"{', '.join(map(str, self.steps_views))}",
            "- ablations: "
            + (
                "trained and evaluated (same budget"
                + (
                    f", {self.ablation_steps} steps each)"
                    if self.ablation_steps
                    else " as the checkpoint's run config)"
                )
                if self.ablations
                else "not run (figure lists them as missing unless "
                "OUT/ablations holds them; `--full` runs them)"
            ),
        ]
        return "\n".join(lines)


def default_methods(learned: bool = True) -> list[str]:
    """The floors, OpenCV, COLMAP and the learned methods (:func:`reproduce` skips the ones
    this install cannot run)."""
    methods = ["identity", "random", "opencv", "colmap"]
    if learned:
        methods += ["init", "sparsepose", "sparsepose-sync"]
    return methods


def make_plan(
    mode: str = "quick",
    checkpoint: str | os.PathLike | None = None,
    data: str | os.PathLike | None = None,
    **overrides: Any,
) -> Plan:
    """The quick or full plan (module docstring), with ``overrides`` of :class:`Plan` fields.

    >>> p = make_plan("full", checkpoint="model.pt", methods=["identity"])
    >>> p.sequences, p.views, p.ablations
    (13, [3, 4, 5, 6, 7, 8, 9], True)
    """
    if mode not in ("quick", "full"):
        raise ValueError(f"mode must be 'quick' or 'full', got {mode!r}")
    from .figures import _spread

    base = dict(
        mode=mode,
        data=str(data if data is not None else DEFAULT_DATA),
        checkpoint=str(checkpoint if checkpoint is not None else DEFAULT_CHECKPOINT),
        methods=overrides.pop("methods", None) or default_methods(),
    )
    if mode == "quick":
        base.update(sequences=1, views=[3, 5, 7, 9])
    else:
        base.update(
            sequences=math.ceil(100 / 8),
            views=list(range(3, 10)),
            ablations=True,
            pose_sequences=4,
            pose_views=[3, 6, 9],
            steps_sequences=2,
            steps_views=[3, 5, 7, 9],
        )
    plan = replace(Plan(**base), **{k: v for k, v in overrides.items() if v is not None})
    # the figures' C values are evaluated ones, so that their floors come from the same C
    views = sorted(plan.views)
    pose = [c for c in plan.pose_views if c in views] or sorted({views[0], views[-1]})
    steps = [c for c in plan.steps_views or [] if c in views] or _spread(views, 3)
    return replace(plan, pose_views=pose, steps_views=steps)


# ----------------------------------------------------------------------------- helpers


def check_checkpoint(path: str | os.PathLike) -> Path:
    """The checkpoint path, or a ``FileNotFoundError`` that says how to get one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"checkpoint not found: {path}. The package ships one at {DEFAULT_CHECKPOINT}; "
            "to make your own, run `sparsepose-lite train --preset quick --out runs/quick` "
            "(about 10 CPU minutes) and pass `--checkpoint runs/quick/model.pt`"
        )
    return path


def machine_info() -> dict[str, Any]:
    """CPU, cores, torch threads, versions, GPU: the conditions of every timing."""
    import torch

    from . import __version__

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


def ensure_test_set(plan: Plan, progress: bool = True) -> dict[str, Any]:
    """Generate (or complete) the test root so each category has ``plan.sequences`` sequences
    (and enough for the figures). An existing root keeps its own settings.

    Returns:
        ``{"generated": sequences written now, "seconds"}``.
    """
    from .data.co3d import read_json
    from .data.generate import generate

    root = Path(plan.data)
    settings = dict(plan.generate)
    manifest = root / "generate_test.json"
    if manifest.is_file():
        old = read_json(manifest)
        settings.update({k: old[k] for k in ("frames", "image_size", "seed") if k in old})
        if "background" in old:
            settings["background"] = old["background"]
    elif root.is_dir() and any(root.iterdir()):
        # a CO3D root of someone else's (real CO3D, or another tool's): use it as it is
        return {"generated": 0, "seconds": 0.0, "note": "existing root, not generated here"}
    need = max(plan.sequences, plan.steps_sequences, 1)
    summary = generate(
        root,
        "test",
        sequences_per_category=need,
        categories=plan.categories,
        workers=min(2, os.cpu_count() or 1),
        progress=progress,
        **settings,
    )
    return {"generated": summary["written"], "seconds": summary["seconds"], **settings}


def base_run_config(checkpoint: str | os.PathLike):
    """The :class:`~sparsepose_lite.train.RunConfig` the checkpoint was trained with, or the
    ``quick`` preset (with a note) when the checkpoint does not carry a readable one."""
    import torch

    from .train import RunConfig, get_run_preset

    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    text = ckpt.get("run_config") if isinstance(ckpt, dict) else None
    if text:
        try:
            return RunConfig.from_dict(json.loads(text)), "the checkpoint's run config"
        except (ValueError, TypeError) as err:
            note = f"quick preset (the checkpoint's run config is unreadable: {err})"
            return get_run_preset("quick"), note
    return get_run_preset("quick"), "quick preset (the checkpoint carries no run config)"


def run_ablations(plan: Plan, out: Path, progress: bool = True) -> dict[str, Any]:
    """Train (or resume) and evaluate every ablation of :data:`~sparsepose_lite.figures.
    ABLATIONS` into ``out/ablations/NAME`` (the run itself in ``NAME/run``)."""
    from .evaluate import evaluate
    from .figures import ABLATIONS
    from .train import train

    base, source = base_run_config(plan.checkpoint)
    weights = base.model_overrides.get("encoder_weights")
    if weights and not Path(weights).is_file():
        raise FileNotFoundError(
            f"the ablations train like the checkpoint, which started from the pretrained encoder "
            f"{weights}: not found (run `sparsepose-lite pretrain-encoder`, or skip the ablations "
            "with --no-ablations)"
        )
    if plan.ablation_steps:
        base = replace(
            base,
            steps=int(plan.ablation_steps),
            lr_decay_step=min(base.lr_decay_step, int(plan.ablation_steps)),
        )
    info: dict[str, Any] = {
        "budget": {
            "source": source,
            "steps": base.steps,
            "batch_size": base.batch_size,
            "lr": base.lr,
            "curriculum": base.curriculum,
            "data": base.data,
        },
        "runs": {},
    }
    if base.init_from:
        info["budget"]["init_from dropped"] = base.init_from
        base = replace(base, init_from=None)
    paper_loss = {"robust_loss": True, "robust_scale_init": "auto"}
    for name, (label, switch) in ABLATIONS.items():
        cfg = replace(base, model_overrides={**base.model_overrides, **paper_loss, **switch})
        run_dir = out / "ablations" / name / "run"
        t0 = time.perf_counter()
        print(f"reproduce: ablation {label}: training {cfg.steps} steps in {run_dir}")
        train(cfg, run_dir, resume=(run_dir / "checkpoint.pt").is_file(), progress=progress)
        evaluate(
            plan.data,
            ["sparsepose"],
            plan.views,
            plan.sequences,
            out / "ablations" / name,
            checkpoint=str(run_dir / "model.pt"),
            categories=plan.categories,
            seed=plan.seed,
            progress=progress,
        )
        info["runs"][name] = {"label": label, "switch": switch, "seconds": time.perf_counter() - t0}
    return info


# ----------------------------------------------------------------------------- targets, report


def check_targets(summary: dict[str, Any], C_timing: int, timing: list[dict]) -> list[str]:
    """The issue's targets, each as one markdown line saying met / not met with the numbers."""
    res = summary["results"]
    views = [str(c) for c in summary["views"]]
    lines = []

    def rra(m, c):
        return 100 * res[m][c]["mean"]["rra@15"]

    comparisons = (  # (ours, other, margin): the targets, then the departure's gain
        ("sparsepose", "colmap", 30.0),
        ("sparsepose", "init", 0.0),
        ("sparsepose-sync", "colmap", 30.0),
        ("sparsepose-sync", "sparsepose", 0.0),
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
    for ours in ("sparsepose", "sparsepose-sync"):
        if "colmap" in secs and ours in secs:
            ratio = secs["colmap"]["seconds"] / max(secs[ours]["seconds"], 1e-12)
            lines.append(
                f"- {ours} at least 20x faster than colmap per {C_timing}-view "
                f"sequence: **{'met' if ratio >= 20 else 'not met'}** "
                f"({ratio:.3g}x)"
            )
    floors = [m for m in ("identity", "random") if m in res]
    for m in ("sparsepose", "init", "sparsepose-sync"):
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
    from .evaluate import _sha256 as sha256_of_file
    from .evaluate import markdown_tables
    from .figures import CAPTIONS, FIGURES, _atomic_write_text, read_metrics_csv, timing_rows

    summary = json.loads((out / "eval" / "summary.json").read_text())
    rows = read_metrics_csv(out / "eval" / "metrics.csv")
    C_t, timing = timing_rows(rows)
    tables = markdown_tables(summary).split("\n", 3)[-1]  # drop its title
    tables = tables.replace("## ", "### ")
    ckpt = Path(plan.checkpoint)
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
        plan.describe(),
        (f"- checkpoint sha256: `{sha256_of_file(ckpt)[:16]}`" + _model_line(ckpt))
        if ckpt.is_file()
        else "- checkpoint: not used",
        f"- test set this run: {generated}",
        "",
        "## Machine",
        "",
        *[f"- {k}: {v}" for k, v in machine.items()],
        "",
        "## Results (evaluation)",
        "",
        tables.strip(),
        "",
        "## Targets of the issue (checked on this run)",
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
        "## Figures",
        "",
    ]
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
    if ablations:
        b = ablations["budget"]
        lines += [
            "## Ablation budget",
            "",
            f"Every ablation trained with {b['source']}: {b['steps']} steps, batch "
            f"{b['batch_size']}, lr {b['lr']}, curriculum {b['curriculum']}, data "
            f"{b['data']}; only the switch changes.",
            "",
            "| ablation | switch | seconds (train + evaluate) |",
            "|---|---|---:|",
        ]
        lines += [
            f"| {r['label']} | `{r['switch']}` | {r['seconds']:.0f} |"
            for r in ablations["runs"].values()
        ]
        lines.append("")
    path = out / "REPORT.md"
    _atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def _model_line(path: Path) -> str:
    try:
        from .model.inference import load_model

        c = load_model(path).cfg
    except (ValueError, FileNotFoundError) as err:
        return f" (not loadable: {err})"
    return (
        f"; model: {c.image_size} px input, encoder {c.encoder}, T = {c.refine_steps} "
        f"refinement steps, P = {c.n_points} points" + (", init only" if c.init_only else "")
    )


# ----------------------------------------------------------------------------- the run


def reproduce(
    plan: Plan,
    out: str | os.PathLike = DEFAULT_OUT,
    command: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the plan (module docstring) into ``out``; return the report path and the times.

    Raises:
        FileNotFoundError: the checkpoint is missing (the message says how to get one).
        ValueError: an unknown method, or none of the methods is installed.
    """
    from .baselines import method_info, usable_methods
    from .evaluate import evaluate
    from .figures import make_figures

    out = Path(out)
    methods, not_installed = usable_methods(plan.methods)
    for why in not_installed.values():
        print(f"reproduce: skipped: {why}", flush=True)
    if not methods:
        raise ValueError(f"none of the methods {plan.methods} can run in this install")
    plan = replace(plan, methods=methods, not_installed={**plan.not_installed, **not_installed})
    if any(method_info(m).needs_checkpoint for m in plan.methods) or plan.ablations:
        check_checkpoint(plan.checkpoint)
    command = command or "reproduce " + plan.mode
    print(f"reproduce: plan\n{plan.describe()}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    stages: dict[str, float] = {}
    t_all = time.perf_counter()

    t0 = time.perf_counter()
    generated = ensure_test_set(plan, progress=progress)
    stages["test set"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    evaluate(
        plan.data,
        plan.methods,
        plan.views,
        plan.sequences,
        out / "eval",
        checkpoint=plan.checkpoint,
        categories=plan.categories,
        seed=plan.seed,
        progress=progress,
    )
    stages["evaluate"] = time.perf_counter() - t0

    ablations = None
    if plan.ablations:
        t0 = time.perf_counter()
        ablations = run_ablations(plan, out, progress=progress)
        stages["ablations"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    learned = [m for m in plan.methods if method_info(m).needs_checkpoint]
    pose_methods = [m for m in plan.methods if m != "random"]
    figs = make_figures(
        out / "eval",
        out / "figures",
        checkpoint=plan.checkpoint if learned else None,
        data=plan.data,
        ablations=out / "ablations",
        pose_methods=pose_methods,
        pose_views=plan.pose_views,
        pose_sequences=plan.pose_sequences,
        steps_views=plan.steps_views,
        steps_sequences=plan.steps_sequences,
        progress=progress,
    )
    stages["figures"] = time.perf_counter() - t0
    stages["total"] = time.perf_counter() - t_all
    report = write_report(out, plan, command, machine_info(), stages, figs, ablations, generated)
    from .figures import _atomic_write_text

    record = {"plan": asdict(plan), "stages": stages, "command": command}
    _atomic_write_text(out / "reproduce.json", json.dumps(record, indent=1) + "\n")
    return {"report": report, "stages": stages, "figures": figs}


# ----------------------------------------------------------------------------- command line


def configure_parser(parser: argparse.ArgumentParser) -> None:
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick",
        action="store_true",
        help="the 10-minute plan (default): 1 sequence per category, C = 3,5,7,9",
    )
    mode.add_argument(
        "--full",
        action="store_true",
        help="the whole protocol (13 sequences per category, C = 3..9) and the ablations trained",
    )
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default results)")
    parser.add_argument(
        "--checkpoint",
        default=None,
        help=f"model weights (default: the shipped {DEFAULT_CHECKPOINT.name})",
    )
    parser.add_argument(
        "--data", default=None, help=f"test root, generated if absent (default {DEFAULT_DATA})"
    )
    parser.add_argument(
        "--methods",
        default=None,
        help="comma-separated methods (default: identity,random,opencv,colmap,init,"
        "sparsepose,sparsepose-sync; those not installed are skipped)",
    )
    parser.add_argument("--sequences", type=int, default=None, help="sequences per category")
    parser.add_argument("--views", default=None, help="numbers of views, e.g. 3-9 or 3,5,9")
    parser.add_argument("--categories", nargs="+", default=None, help="a subset of categories")
    parser.add_argument(
        "--ablation-steps",
        type=int,
        default=None,
        help="steps of each ablation run (default: the checkpoint's budget)",
    )
    parser.add_argument("--no-ablations", action="store_true", help="with --full: skip them")
    parser.add_argument("--threads", type=int, default=None, help="torch threads")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import torch

    from .evaluate import parse_methods, parse_views

    if args.threads:
        torch.set_num_threads(args.threads)
    plan = make_plan(
        "full" if args.full else "quick",
        checkpoint=args.checkpoint,
        data=args.data,
        methods=parse_methods(args.methods) if args.methods else None,
        sequences=args.sequences,
        views=parse_views(args.views) if args.views else None,
        categories=args.categories,
        ablation_steps=args.ablation_steps,
        ablations=False if args.no_ablations else None,
    )
    command = (
        "sparsepose-lite " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv and sys.argv[0].endswith(("sparsepose-lite", "cli.py"))
        else f"sparsepose-lite reproduce --{plan.mode}"
    )
    res = reproduce(plan, args.out, command=command, progress=not args.quiet)
    total = res["stages"]["total"]
    print(f"reproduce: wrote {res['report']} in {total / 60:.1f} min")
    if plan.mode == "quick" and total > 600:
        print(
            "reproduce: note: the quick plan took more than 10 minutes on this machine "
            "(other load on the CPU?)"
        )
    return 0
