"""Poses for the figures: the evaluation's own problems (same views, order, crops, seeds), the
poses of a few methods on them (taken from ``evaluate``'s records where they hold them, run
otherwise), the checkpoint's poses after each number of LSTM steps, and the caches these are
kept in (``poses.jsonl``, ``lstm_steps.csv``)."""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .files import _atomic_write_text

LSTM_STEPS = (0, 1, 2, 5, 10, 20, 50)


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
    from ..baselines import PoseProblem
    from ..data import co3d
    from ..data.dataset import CO3DDataset
    from ..evaluate import DEFAULT_CROP_SIZE, _FrameSource, _seed_of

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
    stored: dict[tuple, dict] | None = None,
) -> list[dict[str, Any]]:
    """Poses of ``methods`` on ``sequences`` sequences (different categories) at each C.

    ``stored`` maps ``(method, C, category, sequence)`` to an ``evaluate`` record holding the
    poses (``R``, ``t``, ``cameras_registered``): those are reused, the rest are run.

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
    problems = list(eval_problems(data, views, sequences, seed, per_category=False))
    bar = tqdm(
        total=len(problems) * len(methods),
        desc="figures: poses",
        unit="run",
        disable=not progress,
        dynamic_ncols=True,
    )
    for C, seq, sample, images_for in problems:
        for name in methods:
            rec = stored.get((name, C, seq.category, seq.sequence_name))
            if rec is not None:
                R, t = torch.tensor(rec["R"]), torch.tensor(rec["t"])
                reg = torch.tensor(rec["cameras_registered"])
                out.append(_example(name, C, seq, sample, R, t, reg))
                bar.update(1)
                continue
            if name not in models:
                models[name] = get_method(name, checkpoint=checkpoint)
            method = models[name]
            try:
                res = method(images_for(method))
                R, t, reg = res.R, res.t, res.registered
            except Exception as err:  # noqa: BLE001 -- as evaluate: a failure is unregistered
                bar.write(f"figures: {name} failed on {seq.sequence_name} C={C}: {err}")
                R, t = torch.eye(3).expand(C, 3, 3), torch.zeros(C, 3)
                reg = torch.zeros(C, dtype=torch.bool)
            out.append(_example(name, C, seq, sample, R, t, reg))
            bar.update(1)
    bar.close()
    return out


def _example(name, C, seq, sample, R, t, reg) -> dict[str, Any]:
    return {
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

    from ..model.inference import load_model, predict_poses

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
    from ..metrics import camera_metrics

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
