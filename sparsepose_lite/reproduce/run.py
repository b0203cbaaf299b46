"""The steps of ``reproduce``: the test set, the evaluation, the ablations, the figures, the
report (:func:`reproduce`; see :mod:`sparsepose_lite.reproduce`)."""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from ..baselines import method_info, usable_methods
from ..baselines.base import without_search_methods
from ..data.generate import generate
from ..evaluation import evaluate
from ..figures import make_figures
from ..files import atomic_write_text, read_json
from ..nvs.fit import FitSettings
from ..nvs.methods import GROUND_TRUTH
from ..nvs.run import novel_views
from .ablations import run_ablations
from .plan import DEFAULT_OUT, Plan, check_checkpoint, recorded_plan
from .report import machine_info, write_report


def without_absent_stages(plan: Plan) -> Plan:
    """``plan`` without the search methods when its checkpoint has no search stage (each
    skipped one noted in ``plan.not_installed`` and printed)."""
    methods, why = without_search_methods(plan.methods, plan.checkpoint)
    if why is None:
        return plan
    print(f"reproduce: skipped: {why}", flush=True)
    dropped = ", ".join(m for m in plan.methods if m not in methods)
    return replace(plan, methods=methods, not_installed={**plan.not_installed, dropped: why})


def ensure_test_set(plan: Plan, progress: bool = True) -> dict[str, Any]:
    """Generate (or complete) the test root so each category has ``plan.sequences`` sequences
    (and enough for the figures). An existing root keeps its own settings.

    Returns:
        ``{"generated": sequences written now, "seconds"}``.
    """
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


def run_novel_views(plan: Plan, out: Path, progress: bool = True) -> list[dict]:
    """``sparsepose-lite nvs`` into ``out/nvs``: ``gt`` and the plan's methods but ``random``
    (which never looks at the images), at ``plan.nvs_views``."""
    methods = [GROUND_TRUTH] + [m for m in plan.methods if m != "random"]
    return novel_views(
        plan.data,
        methods,
        plan.nvs_views,
        plan.nvs_sequences,
        out / "nvs",
        checkpoint=plan.checkpoint,
        categories=plan.categories,
        settings=FitSettings(steps=plan.nvs_steps),
        seed=plan.seed,
        progress=progress,
    )


def runnable_plan(plan: Plan) -> Plan:
    """``plan`` with only the methods this install can run (each skipped one noted in
    ``plan.not_installed`` and printed), its checkpoint checked where a method or the
    ablations need it.

    Raises:
        FileNotFoundError: the checkpoint is missing (the message says how to get one).
        ValueError: an unknown method, or none of the methods is installed.
    """
    methods, not_installed = usable_methods(plan.methods)
    for why in not_installed.values():
        print(f"reproduce: skipped: {why}", flush=True)
    if not methods:
        raise ValueError(f"none of the methods {plan.methods} can run in this install")
    plan = replace(plan, methods=methods, not_installed={**plan.not_installed, **not_installed})
    if any(method_info(m).needs_checkpoint for m in plan.methods) or plan.ablations:
        check_checkpoint(plan.checkpoint)
        plan = without_absent_stages(plan)
    return plan


def plan_figures(plan: Plan, out: Path, progress: bool = True) -> dict[str, Any]:
    """The figures of ``out/eval`` (and ``out/ablations``) into ``out/figures``
    (:func:`sparsepose_lite.figures.make_figures`, which says what it returns)."""
    learned = [m for m in plan.methods if method_info(m).needs_checkpoint]
    pose_methods = [m for m in plan.methods if m != "random"]
    return make_figures(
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


def reproduce(
    plan: Plan,
    out: str | os.PathLike = DEFAULT_OUT,
    command: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the plan (:mod:`sparsepose_lite.reproduce`) into ``out``; return the report path and
    the times.

    Raises:
        FileNotFoundError: the checkpoint is missing (the message says how to get one).
        ValueError: an unknown method, or none of the methods is installed.
    """
    out = Path(out)
    plan = runnable_plan(plan)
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

    if plan.nvs_views:
        t0 = time.perf_counter()
        run_novel_views(plan, out, progress=progress)
        stages["novel views"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    figs = plan_figures(plan, out, progress=progress)
    stages["figures"] = time.perf_counter() - t0
    stages["total"] = time.perf_counter() - t_all
    report = write_report(out, plan, command, machine_info(), stages, figs, ablations, generated)
    # not key-sorted: the stages keep their order
    record = {"plan": asdict(recorded_plan(plan, out)), "stages": stages, "command": command}
    atomic_write_text(out / "reproduce.json", json.dumps(record, indent=1) + "\n")
    return {"report": report, "stages": stages, "figures": figs}
