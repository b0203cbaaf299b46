"""The run of ``sparsepose-lite nvs``: :func:`novel_views` (protocol: :mod:`sparsepose_lite.nvs`).

Each (method, C, sequence) is one task: the method's poses of the C input views (from
:func:`sparsepose_lite.evaluation.run.run_task`, so exactly what ``evaluate`` gives and scores),
a field fit from them (:func:`~.fit.fit_field`), and the held-out frames rendered and scored.
A task's record is appended to ``records.jsonl`` as it finishes, with its renders as a PNG in
``renders/``; a rerun with the same settings skips the records it finds (the tasks are planned
and run as ``evaluate``'s: :func:`~sparsepose_lite.evaluation.run.plan_tasks`,
:func:`~sparsepose_lite.evaluation.run.run_tasks`).
"""

from __future__ import annotations

import io
import json
import os
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from ..baselines import get_method, method_info
from ..command_options import check_image_side
from ..evaluation.problems import EvaluationCase, EvaluationProblems
from ..evaluation.records import record_key, scored_record
from ..evaluation.run import (
    plan_tasks,
    resolve_checkpoint,
    root_categories,
    run_task,
    run_tasks,
    warn_failures,
)
from ..files import atomic_write_bytes, check_resume_manifest, read_jsonl, recorded_path
from ..metrics import camera_metrics
from .fit import FitSettings, align_similarity, fit_field, render_views, white_background
from .methods import DEFAULT_METHODS, GROUND_TRUTH
from .report import CSV_COLUMNS, render_name, write_report

#: The settings file and the records of an ``nvs`` output folder (the table and the figure:
#: :mod:`~.report`).
CONFIG, RECORDS = "nvs.json", "records.jsonl"


def held_out_positions(frames: int, inputs: Sequence[int], count: int) -> list[int]:
    """``count`` frames of a ``frames``-frame orbit, evenly spread over those not in ``inputs``.

    >>> held_out_positions(10, [0, 5, 9], 3)
    [1, 4, 8]
    """
    rest = [i for i in range(frames) if i not in set(int(x) for x in inputs)]
    if len(rest) < count:
        raise ValueError(f"a sequence of {frames} frames has no {count} frames besides the inputs")
    return [rest[int(round(x))] for x in np.linspace(0, len(rest) - 1, count)]


def case_views(problems: EvaluationProblems, case: EvaluationCase, positions, size: int) -> dict:
    """Object-centred crops at ``size`` of frames ``positions`` of the case's sequence, with
    their masks and cameras, as the dataset crops
    (:meth:`sparsepose_lite.data.CO3DDataset.views_at`)."""
    return problems.dataset(case.views, size).views_at(case.index, positions)


def start_poses(problems, case, name, model, checkpoint_sha, log) -> dict[str, Any]:
    """The evaluation record of ``name``'s poses on ``case`` (``gt``: the true cameras)."""
    if name != GROUND_TRUTH:
        return run_task(problems, case, name, model, checkpoint_sha, log=log)
    s = problems.sample(case)
    head = {"method": name, "views": case.views, "category": case.category}
    head.update(sequence=case.sequence_name, frame_numbers=s["frame_numbers"].tolist())
    reg = torch.ones(case.views, dtype=torch.bool)
    return {**scored_record(head, s["R"], s["t"], reg, s), "seconds": 0.0}


def score_images(truth: torch.Tensor, renders: torch.Tensor) -> tuple[float, float]:
    """Mean PSNR (dB) and SSIM of ``renders`` against ``truth``, both ``(V, 3, H, W)`` in [0, 1]
    (scikit-image's metrics, data range 1)."""
    a = truth.permute(0, 2, 3, 1).double().numpy()
    b = renders.permute(0, 2, 3, 1).double().numpy()
    psnr = [peak_signal_noise_ratio(x, y, data_range=1.0) for x, y in zip(a, b, strict=True)]
    ssim = [
        structural_similarity(x, y, data_range=1.0, channel_axis=-1)
        for x, y in zip(a, b, strict=True)
    ]
    return float(np.mean(psnr)), float(np.mean(ssim))


def png_bytes(images: torch.Tensor) -> bytes:
    """``images (V, 3, H, W)`` in [0, 1] side by side as PNG bytes."""
    row = torch.cat(list(images.clamp(0, 1)), dim=2).permute(1, 2, 0)
    buf = io.BytesIO()
    Image.fromarray((row.numpy() * 255 + 0.5).astype(np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def nvs_task(problems, case, name, model, settings, size, heldout, ckpt_sha, out, log) -> dict:
    """One task (module docstring): the record, with the renders written to ``out``."""
    started = time.perf_counter()
    rec = start_poses(problems, case, name, model, ckpt_sha, log)
    s = problems.sample(case)
    inputs = problems.dataset(case.views, size)[case.index]
    R_gt, t_gt = s["R"].double(), s["t"].double()
    R0 = torch.tensor(rec["R"], dtype=torch.float64)
    t0 = torch.tensor(rec["t"], dtype=torch.float64)
    reg = torch.tensor(rec["cameras_registered"], dtype=torch.bool)
    if int(reg.sum()) < 2:  # nothing to align: every camera starts at the identity rule
        R0, t0 = torch.eye(3, dtype=torch.float64).expand_as(R0), torch.zeros_like(t0)
        t0[:, 2] = 2.5
        reg = torch.ones_like(reg)
        rec["start"] = "identity (fewer than 2 cameras registered)"
    A = align_similarity(R0[reg], t0[reg], R_gt[reg], t_gt[reg])
    R_start, t_start = A.cameras(R0[reg], t0[reg])
    field, R_fit, t_fit, info = fit_field(
        inputs["images"][reg], inputs["masks"][reg], inputs["K"][reg], R_start, t_start, settings
    )
    B = align_similarity(R_fit.double(), t_fit.double(), R_gt[reg], t_gt[reg]).inverse()
    positions = held_out_positions(len(case.sequence), s["frame_indices"].tolist(), heldout)
    held = case_views(problems, case, positions, size)
    R_h, t_h = B.cameras(held["R"].double(), held["t"].double())
    renders = render_views(field, held["K"], R_h, t_h, (size, size))
    truth = white_background(held["images"], held["masks"])
    psnr, ssim = score_images(truth, renders)
    R_ref = torch.eye(3, dtype=torch.float64).repeat(case.views, 1, 1)
    t_ref = torch.zeros(case.views, 3, dtype=torch.float64)
    R_ref[reg], t_ref[reg] = R_fit.double(), t_fit.double()
    refined = camera_metrics(R_ref, t_ref, R_gt, t_gt, reg)
    where = (case.views, case.category, case.sequence_name)
    atomic_write_bytes(out / render_name(name, *where), png_bytes(renders))
    truth_png = out / render_name("truth", *where)
    if not truth_png.is_file():
        atomic_write_bytes(truth_png, png_bytes(truth))
    keep = ("method", "views", "category", "sequence", "frame_numbers", "registered")
    keep += ("failed", "error")
    record = {k: rec[k] for k in keep if k in rec}
    record.update({k: rec[k] for k in ("rra@15", "cc@0.2", "t@0.2", "start") if k in rec})
    record.update(
        psnr=psnr,
        ssim=ssim,
        heldout_frames=[case.sequence.frames[i].frame_number for i in positions],
        fit_steps=info["steps"],
        fit_seconds=info["seconds"],
        pose_seconds=float(rec.get("seconds", 0.0)),
        seconds=time.perf_counter() - started,
        **{"rra@15_refined": refined["rra@15"], "cc@0.2_refined": refined["cc@0.2"]},
    )
    if "checkpoint" in rec:
        record["checkpoint"] = rec["checkpoint"]
    return record


def novel_views(
    data: str | os.PathLike,
    methods: list[str],
    views: list[int],
    sequences: int,
    out: str | os.PathLike,
    checkpoint: str | os.PathLike | None = None,
    categories: list[str] | None = None,
    settings: FitSettings | None = None,
    image_size: int = 64,
    heldout: int = 4,
    seed: int = 0,
    progress: bool = True,
) -> list[dict]:
    """Fit and score every (method, C, sequence) (:mod:`sparsepose_lite.nvs`); return the records
    (also written to ``out`` with the table and the figure).

    Args:
        data: a CO3D-format root with masks (held-out categories for a test score).
        methods: ``gt`` and registry names (:func:`sparsepose_lite.baselines.get_method`).
        views: the numbers of views C.
        sequences: sequences in all, taken from the categories in turn.
        out: output folder (created; an existing one is resumed).
        checkpoint: weights of the learned methods (default: the shipped checkpoint).
        categories: a subset of the root's categories.
        settings: the fit's :class:`~.fit.FitSettings`.
        image_size: side of the square crops the field is fit to and renders.
        heldout: held-out frames scored per sequence.
        seed: the evaluation seed (which views, their order).
        progress: show a tqdm bar.
    """
    root, out = Path(data), Path(out)
    if sequences < 1:
        raise ValueError(f"--sequences must be at least 1, got {sequences}")
    check_image_side(image_size, f"--image-size {image_size}")
    if heldout < 2:  # the held-out frames are read as one set of views, which needs two
        raise ValueError(f"--heldout {heldout}: must be at least 2; ask for 2 or more")
    settings = settings or FitSettings()
    registry = [m for m in methods if m != GROUND_TRUTH]
    for m in registry:
        method_info(m)  # unknown names fail before any work
    ckpt = resolve_checkpoint(registry, checkpoint)
    ckpt_sha = ckpt["sha256"] if ckpt else None
    cats = root_categories(root, categories)
    out.mkdir(parents=True, exist_ok=True)
    config = {
        "data": recorded_path(root, out), "seed": int(seed), "image_size": int(image_size),
        "heldout": int(heldout), "fit": json.loads(json.dumps(asdict(settings))),
    }  # fmt: skip
    check_resume_manifest(out / CONFIG, config, "a novel-view run", indent=1, paths=["data"])
    done = {record_key(r): r for r in read_jsonl(out / RECORDS)}
    weights = ckpt["path"] if ckpt else None
    models = {m: get_method(m, checkpoint=weights) for m in registry}
    problems = EvaluationProblems(root, cats, seed)
    selected, tasks = plan_tasks(
        problems, methods, views, sequences, done, ckpt_sha, per_category=False
    )

    def run(case: EvaluationCase, name: str, log) -> dict[str, Any]:
        return nvs_task(
            problems, case, name, models.get(name), settings, image_size, heldout, ckpt_sha,
            out, log,
        )  # fmt: skip

    run_tasks(tasks, run, out / RECORDS, done, len(selected), "nvs", "fit", progress)
    records = [done[k] for k in selected if k in done]
    warn_failures(records, registry, marked=RECORDS)
    write_report(records, out, methods)
    return records


__all__ = ["novel_views", "held_out_positions", "score_images", "DEFAULT_METHODS", "CSV_COLUMNS"]
