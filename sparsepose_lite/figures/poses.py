"""Poses for the figures: the poses of a few methods on the evaluation's own problems (same
views, order, crops, seeds: :class:`~sparsepose_lite.evaluation.EvaluationProblems`), taken
from ``evaluate``'s records where they hold them and run otherwise, and the checkpoint's poses
after each number of LSTM steps. :mod:`~.make` keeps what they compute in caches
(``poses.jsonl``, ``lstm_steps.csv``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any

from ..evaluation.problems import EvaluationProblems
from ..files import number, read_csv

# torch, matplotlib, tqdm and the modules that import them load inside the functions: this module is
# read by --help (sparsepose_lite.cli, through figures.cli), which answers without them.

LSTM_STEPS = (0, 1, 2, 5, 10, 20, 50)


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
    stored: dict[tuple, dict] | None = None,
    categories: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Poses of ``methods`` on ``sequences`` sequences (different categories) at each C.

    ``stored`` maps ``(method, C, category, sequence)`` to an ``evaluate`` record holding the
    poses (``R``, ``t``, ``cameras_registered``): those are reused, the rest are run.
    ``categories``: the evaluated ones (default: all of the root's).

    Returns:
        one dict per (C, sequence, method): ``method, views, category, sequence`` and lists
        ``R, t`` (prediction), ``R_gt, t_gt`` (world ground truth), ``registered``.
    """
    import torch
    from tqdm import tqdm

    from ..baselines import get_method

    stored = stored or {}
    models: dict[str, Any] = {}
    out = []
    problems = EvaluationProblems(data, _sorted(categories), seed=seed)
    cases = [case for C in views for case in problems.cases(C, sequences, per_category=False)]
    bar = tqdm(
        total=len(cases) * len(methods),
        desc="figures: poses",
        unit="run",
        disable=not progress,
        dynamic_ncols=True,
    )
    for case in cases:
        sample = problems.sample(case)
        for name in methods:
            rec = stored.get((name, case.views, case.category, case.sequence_name))
            if rec is not None:
                R, t = torch.tensor(rec["R"]), torch.tensor(rec["t"])
                reg = torch.tensor(rec["cameras_registered"])
            else:
                if name not in models:
                    models[name] = get_method(name, checkpoint=checkpoint)
                try:
                    res = models[name](problems.problem(case, models[name]))
                    R, t, reg = res.R, res.t, res.registered
                except Exception as err:  # noqa: BLE001 -- as evaluate: a failure is unregistered
                    bar.write(f"figures: {name} failed on {case.name}: {err}")
                    R, t = torch.eye(3).expand(case.views, 3, 3), torch.zeros(case.views, 3)
                    reg = torch.zeros(case.views, dtype=torch.bool)
            out.append(_example(name, case, sample, R, t, reg))
            bar.update(1)
    bar.close()
    return out


def _sorted(categories: Sequence[str] | None) -> list[str] | None:
    """The root's order (sorted, :func:`sparsepose_lite.data.co3d.list_categories`), so that a
    subset picks its sequences as the evaluation of the whole root would."""
    return sorted(categories) if categories else None


def _example(name, case, sample, R, t, reg) -> dict[str, Any]:
    return {
        "method": name,
        "views": case.views,
        "category": case.category,
        "sequence": case.sequence_name,
        "R": _tolist(R),
        "t": _tolist(t),
        "registered": [bool(b) for b in reg.tolist()],
        "R_gt": _tolist(sample["R"]),
        "t_gt": _tolist(sample["t"]),
    }


def lstm_steps_poses(
    checkpoint: str | os.PathLike,
    data: str | os.PathLike,
    views: Sequence[int] = (3, 5, 9),
    sequences: int = 1,
    max_steps: int = max(LSTM_STEPS),
    seed: int = 0,
    progress: bool = True,
    categories: Sequence[str] | None = None,
):
    """The checkpoint's poses after 0..``max_steps`` refinement steps on the evaluation's
    problems (of ``categories``, default all of the root's): yields ``(C, sequence, sample,
    R_steps (S+1, C, 3, 3), t_steps (S+1, C, 3))``.

    The model runs once per problem with ``refine_steps = max_steps``. The refiner's sample
    points come from one generator, drawn step after step, so step k of this run equals a run
    with ``refine_steps = k`` (and at the trained T equals ``evaluate``'s ``sparsepose``; step 0
    is ``init``). An init-only model yields step 0 alone.
    """
    from tqdm import tqdm

    from ..model.inference import load_model, predict_poses

    model = load_model(checkpoint)
    if model.refiner is not None:
        model.refiner.cfg = model.refiner.cfg.replace(refine_steps=max(1, int(max_steps)))
    # what evaluate gives the learned methods: crops at the model's size
    crops = SimpleNamespace(crop=True, needs_images=True, image_size=model.cfg.image_size)
    problems = EvaluationProblems(data, _sorted(categories), seed=seed)
    cases = [case for C in views for case in problems.cases(C, sequences)]
    for case in tqdm(
        cases, desc="figures: LSTM steps", unit="seq", disable=not progress, dynamic_ncols=True
    ):
        problem = problems.problem(case, crops)
        pred = predict_poses(model, problem.images, problem.K, return_steps=True, seed=problem.seed)
        yield case.views, case.sequence, problems.sample(case), pred["R_steps"], pred["t_steps"]


def lstm_steps_records(
    checkpoint: str | os.PathLike,
    data: str | os.PathLike,
    views: Sequence[int] = (3, 5, 9),
    sequences: int = 1,
    steps: Sequence[int] = LSTM_STEPS,
    seed: int = 0,
    progress: bool = True,
    categories: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Metrics of the checkpoint after each number of refinement steps in ``steps``
    (poses from :func:`lstm_steps_poses`; step 0 = the initial estimate), on the sequences
    of ``categories`` (default: all of the root's).

    Returns:
        one dict per (steps, C, sequence) with ``steps, views, category, sequence`` and the
        metric keys.
    """
    from ..metrics import camera_metrics

    steps = sorted({int(s) for s in steps})
    if steps[0] < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    out = []
    for C, seq, sample, R_steps, t_steps in lstm_steps_poses(
        checkpoint, data, views, sequences, steps[-1], seed, progress, categories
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


def read_lstm_steps_csv(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a ``lstm_steps.csv`` (what :func:`lstm_steps_records` returned, as
    :func:`sparsepose_lite.files.write_csv` wrote it); numbers as int or float."""
    return read_csv(path, {"category": str, "sequence": str, "method": str}, default=number)
