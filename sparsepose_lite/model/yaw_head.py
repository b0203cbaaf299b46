"""A classification head over the relative yaw (``yaw_bins``, a departure from the paper).

Why: the model's relative rotations are right in their *axis* and wrong in their *angle*
(``docs/learnability.md``, section 16). On an orbit every camera turns about the world's up
direction, so ``R_i R_0^T`` is, up to small elevation changes, a rotation about the up axis
seen from camera 0; the shipped model finds that axis (within 20° for 99 % of the pairs
40° or more apart, both pointed up) but its signed angle is spread over tens of degrees.
RelPose scores rotations instead of regressing them for the same reason: a regression averages
where a classifier picks.

The head reads N_init's input tokens ``g_i`` and outputs ``yaw_bins`` logits over the *signed*
angle in ``(-180°, 180°]``, the sign taken from the axis: positive for a turn about camera 0's
up direction ``-y`` (OpenCV cameras look along ``+z`` with ``y`` down). It is trained with
cross-entropy on soft labels (a von Mises bump of width ``yaw_label_sigma_deg`` around the true
angle). At inference its angle replaces the regressed one: ``R <- exp(theta_head * u)`` with
``u`` the regressed rotation's own axis, turned to point up.

Conventions, by hand: a turn by ``+theta`` about ``-y`` is

    [[cos, 0, -sin], [0, 1, 0], [sin, 0, cos]]

whose axis-angle vector is ``theta * (0, -1, 0)``, so :func:`signed_yaw` returns ``+theta``.

Example:
    >>> from sparsepose_lite.rotations import axis_angle_to_matrix
    >>> R = axis_angle_to_matrix(torch.tensor([0.0, -1.0, 0.0]) * math.radians(70))
    >>> round(math.degrees(float(signed_yaw(R))))
    70
    >>> logits = torch.log(yaw_soft_labels(torch.tensor(math.radians(-100.0)), 72, 7.5) + 1e-12)
    >>> round(math.degrees(float(yaw_from_logits(logits))))
    -100
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from ..rotations import axis_angle_to_matrix, geodesic_angle, matrix_to_axis_angle
from .layers import MLP

#: Below this regressed angle (degrees) a rotation's own axis is too noisy to keep; the
#: sequence's mean up axis is used instead.
AXIS_MIN_DEG = 10.0


def signed_yaw(R: torch.Tensor) -> torch.Tensor:
    """Signed rotation angle in radians, ``(...)``, of rotations ``(..., 3, 3)``.

    The magnitude is the geodesic angle; the sign is that of the axis' ``-y`` component
    (positive: a turn about the camera's up direction). Through
    :func:`~sparsepose_lite.rotations.matrix_to_axis_angle`, accurate near 0 and 180°.
    """
    aa = matrix_to_axis_angle(R)
    angle = aa.norm(dim=-1)
    return torch.where(aa[..., 1] <= 0, angle, -angle)


def bin_centres(bins: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """``(bins,)`` centres in radians, evenly spaced over ``(-pi, pi]``."""
    step = 2 * math.pi / bins
    return torch.arange(bins, device=device, dtype=dtype) * step - math.pi + step / 2


def yaw_soft_labels(yaw: torch.Tensor, bins: int, sigma_deg: float) -> torch.Tensor:
    """``(..., bins)`` target distribution: a von Mises bump of width ``sigma_deg`` at ``yaw``."""
    c = bin_centres(bins, yaw.device, yaw.dtype)
    kappa = 1.0 / math.radians(sigma_deg) ** 2
    return torch.softmax(kappa * torch.cos(yaw[..., None] - c), dim=-1)


def yaw_from_logits(logits: torch.Tensor, width_deg: float = 10.0, iters: int = 5) -> torch.Tensor:
    """The head's angle, ``(...)`` radians: the mode of its distribution over ``logits
    (..., bins)``, found below the bin width by a few mean-shift steps (a von Mises kernel of
    ``width_deg``) that start at the most probable bin."""
    bins = logits.shape[-1]
    p = torch.softmax(logits, dim=-1)
    c = bin_centres(bins, logits.device, p.dtype)
    theta = c[p.argmax(dim=-1)]
    kappa = 1.0 / math.radians(width_deg) ** 2
    for _ in range(iters):
        w = p * torch.exp(kappa * (torch.cos(c - theta[..., None]) - 1))
        theta = torch.atan2((w * c.sin()).sum(-1), (w * c.cos()).sum(-1))
    return theta


def rotation_axes(R: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` unit axes of rotations ``(..., 3, 3)``, turned to point up (``y <= 0``).

    The direction of :func:`~sparsepose_lite.rotations.matrix_to_axis_angle` (through the
    quaternion, accurate up to 180°). Undefined at 0°.
    """
    u = F.normalize(matrix_to_axis_angle(R), dim=-1, eps=1e-30)
    return torch.where(u[..., 1:2] > 0, -u, u)


def up_axes(R: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
    """``(B, C, 3)`` unit axes of ``R (B, C, 3, 3)``, each turned to point up (``y <= 0``).

    Where the rotation is too small for its axis to mean anything (below ``AXIS_MIN_DEG``),
    the mean axis of the sequence's other free views is used, or ``-y`` when there is none.
    """
    u = rotation_axes(R)
    angle = geodesic_angle(R, torch.eye(3, dtype=R.dtype, device=R.device).expand_as(R))
    good = (angle > math.radians(AXIS_MIN_DEG)) & free
    mean = (u * good[..., None]).sum(1, keepdim=True)  # (B, 1, 3)
    fallback = torch.tensor([0.0, -1.0, 0.0], dtype=R.dtype, device=R.device).expand_as(mean)
    has_mean = mean.norm(dim=-1, keepdim=True) > 1e-6
    mean = torch.where(has_mean, F.normalize(mean, dim=-1, eps=1e-8), fallback)
    return torch.where(good[..., None], u, mean.expand_as(u))


def apply_yaw(R: torch.Tensor, yaw: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
    """``R (B, C, 3, 3)`` with each free view's angle replaced by ``yaw (B, C)`` (radians),
    about its own up-pointing axis (:func:`up_axes`); other views are returned unchanged."""
    u = up_axes(R, free)
    R_new = axis_angle_to_matrix(u * yaw[..., None])
    return torch.where(free[..., None, None], R_new, R)


class YawHead(nn.Module):
    """Logits over the signed relative yaw from N_init's input tokens.

    Args:
        dim: token width of ``T_init``.
        bins: number of angle bins over 360°.
        hidden: width of the two hidden layers.

    Shapes: ``(B, C, dim) -> (B, C, bins)``.
    """

    def __init__(self, dim: int, bins: int, hidden: int = 256) -> None:
        super().__init__()
        self.bins = bins
        self.mlp = MLP(dim, hidden, 2, bins)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.mlp(tokens)
