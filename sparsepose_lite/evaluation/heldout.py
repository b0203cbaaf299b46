"""Scores on the world's fixed held-out sequences: :func:`heldout_metrics`.

What training writes to ``metrics.csv`` every ``eval_every`` steps, what the model card and
the notebooks report, and what an experiment compares: for each C, the sequences of
:func:`sparsepose_lite.data.heldout.heldout_dataset` (rendered on the fly, fixed seed), each
scored by :func:`sparsepose_lite.metrics.camera_metrics` against the canonical ground truth,
averaged per category and then over categories (:func:`sparsepose_lite.metrics.
aggregate_metrics`). The result is one flat dict::

    {"rra@15/C=3": ..., "rra@15": mean over C, ..., "init_rra@15/C=3": ..., "sync_...": ...}

with a key per metric of :data:`sparsepose_lite.metrics.METRIC_KEYS`, per C and as the mean
over C, for each named pose set (no prefix for the model's refined output).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import torch

from ..data.dataset import collate, to_model_batch
from ..data.heldout import heldout_dataset
from ..metrics import METRIC_KEYS, aggregate_metrics, camera_metrics
from ..model.searched_poses import search_poses
from ..model.start_poses import perturb_poses
from ..model.synchronise import synchronised_poses

#: A function of a model batch (:func:`~sparsepose_lite.data.dataset.to_model_batch`) and a
#: ``torch.Generator`` to named pose sets ``{name: (R (B, C, 3, 3), t (B, C, 3))}``.
PoseSets = Callable[[dict[str, Any], Any], dict[str, tuple[Any, Any]]]


def model_pose_sets(
    model, synchronise: bool = False, start: tuple[float, float] | None = None
) -> PoseSets:
    """The pose sets of a SparsePose-like ``model`` (``model(images, K, mask, generator=)``
    returning ``R, t, R_init, t_init``): ``""`` (refined), ``"init"`` (the initial estimate)
    and, with ``synchronise``, ``"sync"`` (every view as the reference once,
    :func:`sparsepose_lite.model.synchronise.synchronised_poses`).

    With ``start = (rot_deg, trans)`` the refiner starts from the true poses perturbed by
    :func:`sparsepose_lite.model.start_poses.perturb_poses` (drawn from ``generator``), and
    ``"init"`` is that start."""

    def pose_sets(batch: dict[str, Any], generator) -> dict[str, tuple[Any, Any]]:
        given = None
        if start is not None:
            given = perturb_poses(batch["R"], batch["t"], batch["mask"], *start, generator)
        kw = {} if given is None else {"start": given}
        out = model(batch["images"], batch["K"], batch["mask"], generator=generator, **kw)
        sets = {"": (out["R"], out["t"]), "init": (out["R_init"], out["t_init"])}
        if synchronise:
            sync = synchronised_poses(model, batch["images"], batch["K"], batch["mask"], generator)
            sets["sync"] = (sync["R"], sync["t"])
        return sets

    return pose_sets


def search_pose_sets(model, refine: bool | None = None) -> PoseSets:
    """The pose sets of a model's ground yaw search, from full frames
    (``heldout_metrics(..., full_frames=True)``): ``""`` (refined from the search's poses, when
    the model has a refiner and ``refine`` is not False) and ``"init"`` (the search's poses;
    :func:`sparsepose_lite.model.searched_poses.search_poses`)."""

    def pose_sets(batch: dict[str, Any], generator) -> dict[str, tuple[Any, Any]]:

        B, C = batch["mask"].shape
        use_refiner = model.refiner is not None and refine is not False
        R = {k: torch.eye(3).repeat(B, C, 1, 1) for k in ("", "init")}
        t = {k: torch.zeros(B, C, 3) for k in ("", "init")}
        seed = int(torch.randint(2**31 - 1, (1,), generator=generator))
        for b in range(B):
            n = int(batch["mask"][b].sum())
            out = search_poses(model, batch["images"][b, :n], batch["K"][b, :n],
                               refine=use_refiner, seed=seed)  # fmt: skip
            R[""][b, :n], t[""][b, :n] = out["R"], out["t"]
            R["init"][b, :n], t["init"][b, :n] = out["R_steps"][0], out["t_steps"][0]
        return {k: (R[k], t[k]) for k in R}

    return pose_sets


def _sequence_metrics(
    pose_sets: PoseSets, ds, device, generator, batch_size: int
) -> dict[str, list[dict[str, Any]]]:
    """Per pose set, one ``{"category", metric: value}`` per sequence of ``ds``."""

    records: dict[str, list[dict[str, Any]]] = {}
    for start in range(0, len(ds), batch_size):
        batch = collate([ds[i] for i in range(start, min(len(ds), start + batch_size))])
        mb = to_model_batch(batch, device)
        with torch.no_grad():
            sets = pose_sets(mb, generator)
        for b, category in enumerate(batch["category"]):
            for name, (R, t) in sets.items():
                m = camera_metrics(
                    R[b].double().cpu(),
                    t[b].double().cpu(),
                    mb["R"][b].double().cpu(),
                    mb["t"][b].double().cpu(),
                )
                records.setdefault(name, []).append({"category": category, **m})
    return records


def heldout_metrics(
    predict,
    views: Sequence[int] = (3, 5, 9),
    sequences: int = 8,
    image_size: int | None = None,
    n_frames: int = 100,
    split: str = "test",
    frame_window: int | None = None,
    synchronise: bool = False,
    device: Any = "cpu",
    seed: int | None = None,
    batch_size: int = 8,
    start: tuple[float, float] | None = None,
    full_frames: bool = False,
) -> dict[str, float]:
    """Scores of ``predict`` on the held-out sequences (module docstring).

    Args:
        predict: a SparsePose-like model (a ``torch.nn.Module``; its pose sets are
            :func:`model_pose_sets`, run in eval mode, its mode restored after), or any
            :data:`PoseSets` function.
        views: the numbers of views C.
        sequences: sequences per category.
        image_size: input side (default: the model's ``cfg.image_size``).
        n_frames: frames per orbit.
        split: ``"test"`` (the held-out categories) or ``"train"``.
        frame_window: views from that many consecutive orbit frames (``None``, the default:
            the whole orbit).
        synchronise: for a model, also score ``"sync"``.
        device: where the batches go.
        seed: the dataset seed (default: ``10_000 + C``, :func:`~sparsepose_lite.data.
            heldout.heldout_dataset`).
        batch_size: sequences per forward pass.
        start: for a model, refine from perturbed true poses (:func:`model_pose_sets`).
        full_frames: the sequences' whole frames at ``image_size`` instead of crops (for
            :func:`search_pose_sets`).

    Returns:
        ``{f"{prefix}{metric}/C={C}": value, ..., f"{prefix}{metric}": mean over C}``, where
        ``prefix`` is ``""`` for the pose set ``""`` and ``f"{name}_"`` for the others; per C
        in the order of ``views``, then the means.
    """

    is_model = isinstance(predict, torch.nn.Module)
    if image_size is None:
        image_size = getattr(getattr(predict, "cfg", None), "image_size", None)
        if image_size is None:
            raise ValueError("heldout_metrics: give image_size (predict has no cfg.image_size)")
    pose_sets = model_pose_sets(predict, synchronise, start) if is_model else predict
    was_training = predict.training if is_model else False
    if is_model:
        predict.eval()
    results: dict[str, float] = {}
    per_c: dict[str, list[float]] = {}
    try:
        for C in views:
            ds = heldout_dataset(
                C, sequences, int(image_size), n_frames, split, frame_window, seed, full_frames
            )
            gen = torch.Generator(device="cpu").manual_seed(1234 + C)
            for name, recs in _sequence_metrics(pose_sets, ds, device, gen, batch_size).items():
                mean = aggregate_metrics(recs)["mean"]
                prefix = f"{name}_" if name else ""
                for k in METRIC_KEYS:
                    results[f"{prefix}{k}/C={C}"] = mean[k]
                    per_c.setdefault(f"{prefix}{k}", []).append(mean[k])
    finally:
        if is_model:
            predict.train(was_training)
    results.update({k: sum(v) / len(v) for k, v in per_c.items()})
    return results
