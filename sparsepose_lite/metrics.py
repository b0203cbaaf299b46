"""The paper's metrics and its peers', for one sequence, and their aggregation.

All inputs are OpenCV world-to-camera poses in any common world frame (the metrics are
invariant to a similarity transform of the world), torch tensors or numpy arrays.

* ``rra@θ`` (relative rotation accuracy, RelPose / SparsePose): over all unordered pairs
  ``i < j``, the geodesic angle between ``R_i R_j^T`` predicted and ground truth; the fraction
  of pairs under ``θ`` degrees, for ``θ`` in 10, 15, 30.
* ``cc@τ`` (camera-centre accuracy, RelPose++ / RayDiffusion): predicted centres aligned to the
  ground-truth centres by a similarity (Umeyama); the error divided by the scene scale (the
  largest distance from the ground-truth centroid to a ground-truth centre); the fraction of
  cameras under ``τ`` in 0.1, 0.2.
* ``t@0.2`` (the paper's translation accuracy): both pose sets in their canonical frames
  (:func:`sparsepose_lite.cameras.canonicalize`); the fraction of cameras ``i >= 1`` with
  ``||t_i - t_i^gt|| / scale < 0.2``, the scale computed as for ``cc`` in the canonical
  ground-truth frame.

A camera a method failed to register (``registered[i] = False``) counts as wrong, and so does
every pair it is in: denominators are always all pairs / all cameras. Fewer than 3 registered
cameras fix no meaningful similarity, so then every camera fails ``cc``; an unregistered camera 0
leaves the prediction without its reference, so then every camera fails ``t``.

>>> import torch
>>> from sparsepose_lite.rotations import random_rotations
>>> R = random_rotations(4, torch.Generator().manual_seed(0))
>>> t = torch.tensor([[0.0, 0, 3], [0, 0, 3], [0, 0, 3], [0, 0, 3]])
>>> camera_metrics(R, t, R, t)["rra@15"]
1.0
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping

import torch

from ._checks import as_tensor, check_finite, check_shape
from .alignment import apply_similarity, umeyama
from .cameras import camera_centers, canonicalize
from .rotations import geodesic_angle

__all__ = [
    "METRIC_KEYS",
    "RRA_THRESHOLDS",
    "CC_THRESHOLDS",
    "pairwise_rotation_errors",
    "camera_center_errors",
    "translation_errors",
    "scene_scale",
    "camera_metrics",
    "aggregate_metrics",
]

RRA_THRESHOLDS = (10.0, 15.0, 30.0)
CC_THRESHOLDS = (0.1, 0.2)
T_THRESHOLD = 0.2
METRIC_KEYS = ("rra@10", "rra@15", "rra@30", "cc@0.1", "cc@0.2", "t@0.2")


def _inputs(R_pred, t_pred, R_gt, t_gt, registered):
    R_gt = as_tensor(R_gt, "R_gt", dtype=torch.float64)
    t_gt = as_tensor(t_gt, "t_gt", dtype=torch.float64)
    R_pred = as_tensor(R_pred, "R_pred", dtype=torch.float64)
    t_pred = as_tensor(t_pred, "t_pred", dtype=torch.float64)
    for x, n, tr in (
        (R_pred, "R_pred", (3, 3)),
        (R_gt, "R_gt", (3, 3)),
        (t_pred, "t_pred", (3,)),
        (t_gt, "t_gt", (3,)),
    ):
        check_shape(x, n, tr)
        if x.dim() != len(tr) + 1:
            raise ValueError(
                f"{n}: expected shape (C, {', '.join(map(str, tr))}) for one sequence, "
                f"got {tuple(x.shape)}"
            )
    C = R_gt.shape[0]
    for x, n in ((R_pred, "R_pred"), (t_pred, "t_pred"), (t_gt, "t_gt")):
        if x.shape[0] != C:
            raise ValueError(f"{n}: {x.shape[0]} cameras, but R_gt has {C}")
    if C < 2:
        raise ValueError(f"metrics need at least 2 cameras, got {C}")
    check_finite(R_gt, "R_gt")
    check_finite(t_gt, "t_gt")
    if registered is None:
        registered = torch.ones(C, dtype=torch.bool)
    else:
        registered = torch.as_tensor(registered, dtype=torch.bool).reshape(-1).cpu()
        if registered.shape[0] != C:
            raise ValueError(f"registered: expected shape ({C},), got {tuple(registered.shape)}")
    # an unregistered camera's pose is ignored; NaN there is allowed
    R_pred = torch.where(registered[:, None, None], R_pred, torch.eye(3, dtype=R_pred.dtype))
    t_pred = torch.where(registered[:, None], t_pred, torch.zeros_like(t_pred))
    check_finite(R_pred, "R_pred (registered cameras)")
    check_finite(t_pred, "t_pred (registered cameras)")
    return R_pred, t_pred, R_gt, t_gt, registered


def pairwise_rotation_errors(R_pred, R_gt, registered=None) -> tuple[torch.Tensor, torch.Tensor]:
    """Relative rotation errors in degrees over all pairs ``i < j``.

    Args:
        R_pred: ``(C, 3, 3)``; R_gt: ``(C, 3, 3)``; registered: optional ``(C,)`` bool.

    Returns:
        ``errors (C(C-1)/2,)`` in degrees (``inf`` for a pair with an unregistered camera) and
        the pair indices ``(C(C-1)/2, 2)``.
    """
    C = R_gt.shape[0]
    R_pred, _, R_gt, _, registered = _inputs(
        R_pred, torch.zeros(C, 3), R_gt, torch.zeros(C, 3), registered
    )
    i, j = torch.triu_indices(C, C, offset=1)
    rel_pred = R_pred[i] @ R_pred[j].transpose(-1, -2)
    rel_gt = R_gt[i] @ R_gt[j].transpose(-1, -2)
    err = torch.rad2deg(geodesic_angle(rel_pred, rel_gt))
    ok = registered[i] & registered[j]
    err = torch.where(ok, err, torch.full_like(err, math.inf))
    return err, torch.stack([i, j], -1)


def scene_scale(centers_gt: torch.Tensor) -> torch.Tensor:
    """The largest distance from the centroid of ``(C, 3)`` ground-truth centres to one of them."""
    centroid = centers_gt.mean(0, keepdim=True)
    return (centers_gt - centroid).norm(dim=-1).max()


def camera_center_errors(R_pred, t_pred, R_gt, t_gt, registered=None) -> torch.Tensor:
    """Per-camera centre errors ``(C,)`` after similarity alignment, relative to the scene scale.

    ``inf`` for unregistered cameras, and for all cameras when fewer than 3 are registered.
    """
    R_pred, t_pred, R_gt, t_gt, registered = _inputs(R_pred, t_pred, R_gt, t_gt, registered)
    c_pred = camera_centers(R_pred, t_pred)
    c_gt = camera_centers(R_gt, t_gt)
    inf = torch.full((c_gt.shape[0],), math.inf, dtype=c_gt.dtype)
    if int(registered.sum()) < 3:
        return inf
    s, R, t = umeyama(c_pred, c_gt, weights=registered)
    aligned = apply_similarity(s, R, t, c_pred)
    err = (aligned - c_gt).norm(dim=-1) / scene_scale(c_gt).clamp_min(1e-12)
    return torch.where(registered, err, inf)


def translation_errors(R_pred, t_pred, R_gt, t_gt, registered=None) -> torch.Tensor:
    """Per-camera canonical-frame translation errors ``(C - 1,)`` for cameras ``1..C-1``.

    Both pose sets are canonicalized (camera 0 at the identity, unit distance to the principal
    ray intersection; the prediction with ``degenerate="fallback"`` so any pose set is scored).
    Errors are divided by the canonical ground-truth scene scale; ``inf`` where unregistered.
    """
    R_pred, t_pred, R_gt, t_gt, registered = _inputs(R_pred, t_pred, R_gt, t_gt, registered)
    C = R_gt.shape[0]
    inf = torch.full((C - 1,), math.inf, dtype=R_gt.dtype)
    if not registered[0] or int(registered.sum()) < 2:
        return inf
    Rg, tg = canonicalize(R_gt, t_gt)
    Rp, tp = canonicalize(R_pred, t_pred, mask=registered, degenerate="fallback")
    scale = scene_scale(camera_centers(Rg, tg)).clamp_min(1e-12)
    err = (tp - tg).norm(dim=-1)[1:] / scale
    return torch.where(registered[1:], err, inf)


def camera_metrics(R_pred, t_pred, R_gt, t_gt, registered=None) -> dict[str, float]:
    """All metrics of one sequence of C cameras.

    Args:
        R_pred: ``(C, 3, 3)`` predicted world-to-camera rotations (OpenCV).
        t_pred: ``(C, 3)`` predicted translations.
        R_gt: ``(C, 3, 3)``; t_gt: ``(C, 3)`` ground truth, in any world frame.
        registered: optional ``(C,)`` bool; False marks a camera the method failed on (its
            pose entries are ignored and may be NaN).

    Returns:
        ``{"rra@10", "rra@15", "rra@30", "cc@0.1", "cc@0.2", "t@0.2"}`` as fractions in [0, 1].
    """
    rot_err, _ = pairwise_rotation_errors(R_pred, R_gt, registered)
    cc_err = camera_center_errors(R_pred, t_pred, R_gt, t_gt, registered)
    t_err = translation_errors(R_pred, t_pred, R_gt, t_gt, registered)
    out = {f"rra@{th:g}": float((rot_err < th).double().mean()) for th in RRA_THRESHOLDS}
    out.update({f"cc@{th:g}": float((cc_err < th).double().mean()) for th in CC_THRESHOLDS})
    out[f"t@{T_THRESHOLD:g}"] = float((t_err < T_THRESHOLD).double().mean())
    return out


def aggregate_metrics(
    records: Iterable[Mapping], keys: tuple[str, ...] = METRIC_KEYS, group: str = "category"
) -> dict:
    """Average per-sequence metrics per category, then over categories (the paper's protocol).

    Args:
        records: one mapping per sequence with ``group`` (the category) and the metric keys.
        keys: which metrics to average.
        group: the field that names the category.

    Returns:
        ``{"per_category": {cat: {key: mean, "sequences": n}}, "mean": {key: mean over
        categories}, "categories": k, "sequences": n}``.

    >>> aggregate_metrics([{"category": "a", "rra@15": 1.0}, {"category": "a", "rra@15": 0.0},
    ...                    {"category": "b", "rra@15": 1.0}], keys=("rra@15",))["mean"]
    {'rra@15': 0.75}
    """
    sums: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    counts: dict[str, int] = defaultdict(int)
    for r in records:
        if group not in r:
            raise ValueError(f"aggregate_metrics: a record has no {group!r} field: {dict(r)}")
        cat = str(r[group])
        counts[cat] += 1
        for k in keys:
            if k not in r:
                raise ValueError(f"aggregate_metrics: a record of {cat!r} lacks metric {k!r}")
            sums[cat][k] += float(r[k])
    if not counts:
        raise ValueError("aggregate_metrics: no records")
    per_cat = {
        cat: {**{k: sums[cat][k] / counts[cat] for k in keys}, "sequences": counts[cat]}
        for cat in sorted(counts)
    }
    mean = {k: sum(per_cat[c][k] for c in per_cat) / len(per_cat) for k in keys}
    return {
        "per_category": per_cat,
        "mean": mean,
        "categories": len(per_cat),
        "sequences": sum(counts.values()),
    }
