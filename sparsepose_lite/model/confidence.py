"""How sure a learned method is of each camera: a confidence in [0, 1] per camera.

Each learned method reads its own evidence (measured in ``docs/learnability.md``, section 19,
``python docs/experiments/camera_confidence.py``):

* ``sparsepose-sync``: :func:`reference_agreement`, how well the other reference passes
  (:mod:`~sparsepose_lite.model.synchronise`: every view as the reference once) agree with the
  camera's synchronised rotation;
* ``search`` and ``sparsepose-search``: :func:`ground_confidence`, the ground yaw search's
  agreement (:func:`~sparsepose_lite.search.joint.view_agreement`, each view's mean NCC with
  the others at the yaws found), clipped to [0, 1];
* ``sparsepose`` and ``init`` (one pass, view 0 as the reference):
  :func:`reference_angle_confidence`, which falls with the camera's predicted angle from view 0
  (the regression is accurate where it predicts two views to be close,
  ``docs/learnability.md``, section 14).

A camera below its method's :data:`THRESHOLDS` is *flagged*: on the synthetic held-out
sequences most such cameras were wrong (its pose is kept; ``predict`` says so).

>>> M = torch.eye(3).expand(1, 3, 3, 3, 3).clone()  # every pass: all views at one rotation
>>> R = torch.eye(3).expand(1, 3, 3, 3)
>>> reference_agreement(M, R, torch.ones(1, 3, dtype=torch.bool)).tolist()
[[1.0, 1.0, 1.0]]
"""

from __future__ import annotations

import math

import torch

from ..rotations import geodesic_angle
from ..search.joint import VIEW_AGREEMENT_FLOOR

__all__ = [
    "AGREE_DEG",
    "REFERENCE_ANGLE_DEG",
    "THRESHOLDS",
    "CONFIDENCE_MEANING",
    "reference_agreement",
    "ground_confidence",
    "reference_angle_confidence",
    "last_step_update",
]

#: Two estimates of a rotation agree when they are within this angle (the RRA@15 tolerance).
AGREE_DEG = 15.0

#: The predicted angle from view 0 at which :func:`reference_angle_confidence` reaches 0.
REFERENCE_ANGLE_DEG = 90.0

#: Per learned method, the confidence below which a camera is flagged: the lowest of 0.1, 0.2,
#: ..., 0.9 at which, on 816 cameras of synthetic held-out sequences (C = 3, 5, 9, the whole
#: orbit and 15-frame windows; ``docs/learnability.md``, section 19), at least 75 % of the
#: cameras at or above it were right (within 15 degrees of the truth relative to most other
#: cameras) and under 50 % of those below it. The search's is its no-ground floor
#: (:data:`~sparsepose_lite.search.joint.VIEW_AGREEMENT_FLOOR`), which the rule picks too.
THRESHOLDS = {
    "sparsepose": 0.4,
    "init": 0.4,
    "sparsepose-sync": 0.5,
    "search": VIEW_AGREEMENT_FLOOR,
    "sparsepose-search": VIEW_AGREEMENT_FLOOR,
}

#: What the number is, as ``cameras.json`` states it.
CONFIDENCE_MEANING = {
    "sparsepose": "1 - (the camera's predicted angle from photo 0) / 90 degrees, clipped to [0, 1]",
    "init": "1 - (the camera's predicted angle from photo 0) / 90 degrees, clipped to [0, 1]",
    "sparsepose-sync": "how well the other reference passes (every photo as the reference once) "
    "agree on this camera's rotation: the mean of 1 / (1 + (d / 15 degrees)^2), d the angle "
    "between a pass's estimate and the synchronised rotation",
    "search": "the ground search's agreement: the photo's mean NCC with the others' ground at "
    "the yaws found, clipped to [0, 1]",
    "sparsepose-search": "the ground search's agreement: the photo's mean NCC with the others' "
    "ground at the yaws found, clipped to [0, 1]",
}


def reference_agreement(
    M: torch.Tensor, R: torch.Tensor, mask: torch.Tensor, agree_deg: float = AGREE_DEG
) -> torch.Tensor:
    """Per camera, how well the other reference passes agree with its synchronised rotation:
    the mean over them of ``1 / (1 + (d / agree_deg)^2)``, ``d`` the angle between a pass's
    estimate of the camera's rotation and the synchronised one (the synchroniser's robust
    weight: 1 where they agree exactly, 0.5 at ``agree_deg`` apart, near 0 far apart).

    Pass ``r``'s estimate of camera ``i``'s rotation is ``M[r, i] R_r``; its angle to ``R_i``
    is the residual of the measurement ``M[r, i]`` against ``R_i R_r^T``.

    Args:
        M: ``(B, C, C, 3, 3)``, ``M[b, r, i]`` the estimate of ``R_i R_r^T`` from the pass
            with view ``r`` as the reference
            (:func:`~sparsepose_lite.model.synchronise.all_reference_poses`).
        R: ``(B, C, 3, 3)`` the synchronised rotations.
        mask: ``(B, C)`` bool, True for real views.
        agree_deg: the angle of weight 0.5, in degrees.

    Returns:
        ``(B, C)`` in [0, 1] (0 for padded views; 1 for a set of one view).
    """
    res = geodesic_angle(M, R[:, None, :] @ R[:, :, None].transpose(-1, -2))  # [b, r, i]
    C = M.shape[1]
    others = mask[:, :, None] & mask[:, None, :] & ~torch.eye(C, dtype=torch.bool, device=M.device)
    weight = 1.0 / (1.0 + (res / math.radians(agree_deg)) ** 2)
    total = (weight * others).sum(1)
    count = others.sum(1).to(M.dtype)
    share = torch.where(count > 0, total / count.clamp(min=1), torch.ones_like(total))
    return torch.where(mask, share, torch.zeros_like(share))


def ground_confidence(agreement: torch.Tensor) -> torch.Tensor:
    """The search's ``agreement (C,)`` (in [-1, 1]) clipped to [0, 1]."""
    return agreement.clamp(0.0, 1.0)


def reference_angle_confidence(
    R: torch.Tensor, scale_deg: float = REFERENCE_ANGLE_DEG
) -> torch.Tensor:
    """``1 - angle / scale_deg`` clipped to [0, 1], of each camera's predicted angle from
    view 0 (``R (..., C, 3, 3)`` in the canonical frame, view 0 at the identity; view 0 gets 1).
    """
    angle = torch.rad2deg(geodesic_angle(R, R[..., :1, :, :]))
    return (1.0 - angle / scale_deg).clamp(0.0, 1.0)


def last_step_update(R_steps: torch.Tensor) -> torch.Tensor:
    """The refiner's last update of each camera's rotation, in degrees: ``(T+1, ..., 3, 3)``
    steps to ``(...)`` (0 where there is no refinement step)."""
    if R_steps.shape[0] < 2:
        return torch.zeros(R_steps.shape[1:-2], dtype=R_steps.dtype)
    return torch.rad2deg(geodesic_angle(R_steps[-1], R_steps[-2]))
