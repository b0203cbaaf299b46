"""Multi-reference synchronisation: every view as the reference once, then one consistent set.

A departure from the paper (a test-time procedure; the trained model is unchanged). SparsePose
predicts the poses of all C views in the frame of view 0, and with the paired encoder
(``encoder_input="paired"``) each view is compared with view 0 only. Its estimate of a pair is
good when the two views are close and poor when they are far apart, so for a view that is far
from view 0 the single pass has only its poor estimate.

Here the model runs C times, each time with another view ``r`` as the reference (views 0 and r
swapped). Pass ``r`` measures, for every view ``i``, the relative rotation

    M[r, i] ~ R_i R_r^T        (world-to-camera rotations; M[r, r] = I)

so every pair of views is measured twice, once from each end, and each view is measured from
every other one. :func:`synchronise_rotations` finds the rotations ``R_i`` (``R_0 = I``, the
canonical frame) that agree best with all ``C (C - 1)`` measurements: it starts from the
reference pass that agrees best with the others, then runs iteratively reweighted chordal
averaging (each view in turn: ``R_i <- proj_SO(3)(sum_r w_ri M[r, i] R_r +
sum_j w_ij M[i, j]^T R_j)``), with two weights per measurement:

* a prior that trusts short edges, ``exp(-(angle(M[r, i]) / prior_deg)^2)``: the model is
  accurate where it predicts two views to be close;
* a robust (Cauchy) weight ``1 / (1 + (residual / sigma_deg)^2)`` of the measurement's
  disagreement with the current solution, which lets consistent measurements outvote wrong ones.

Translations keep the reference pass's offsets from the look-at configuration:
``t_i = t_i^(0) + R_i^(0) e_z - R_i e_z`` (with ``init_translation="look_at"`` the model predicts
``t = e_z - R e_z + offset``; see :mod:`sparsepose_lite.model.initializer`).

Measured in ``docs/learnability.md`` (section 10): on the whole orbit of held-out categories
the shipped checkpoint's RRA@15 rises from 18 to 29 % at C = 9. The cost is C forward passes
(run as one batch).

Example:
    >>> from sparsepose_lite.rotations import axis_angle_to_matrix
    >>> R_true = axis_angle_to_matrix(torch.tensor([[0.0, 0, 0], [0, 0.3, 0], [0, 0.6, 0]]))
    >>> M = R_true[None, None, :] @ R_true[None, :, None].transpose(-1, -2)  # M[r, i]
    >>> M[0, 0, 2] = axis_angle_to_matrix(torch.tensor([0.0, 2.0, 0]))  # one wrong measurement
    >>> R = synchronise_rotations(M, torch.ones(1, 3, dtype=torch.bool))
    >>> round(math.degrees(geodesic_angle(M[0, 0, 2], R_true[2])))  # pass 0 alone is wrong
    80
    >>> round(math.degrees(geodesic_angle(R[0, 2], R_true[2])), 1)  # outvoted
    0.2
"""

from __future__ import annotations

import math

import torch

from ..rotations import geodesic_angle
from .confidence import reference_agreement

__all__ = [
    "project_to_rotation",
    "synchronise_rotations",
    "all_reference_poses",
    "synchronised_poses",
]


def project_to_rotation(M: torch.Tensor) -> torch.Tensor:
    """The nearest rotation (Frobenius norm) to each ``(..., 3, 3)`` matrix, by SVD."""
    U, _, Vh = torch.linalg.svd(M)
    d = torch.det(U @ Vh)
    ones = torch.ones_like(d)
    return U @ torch.diag_embed(torch.stack([ones, ones, d], dim=-1)) @ Vh


def synchronise_rotations(
    M: torch.Tensor,
    mask: torch.Tensor,
    sigma_deg: float = 20.0,
    prior_deg: float = 75.0,
    iters: int = 30,
) -> torch.Tensor:
    """Rotations that agree with the measured relative rotations of all reference passes.

    Args:
        M: ``(B, C, C, 3, 3)``, ``M[b, r, i]`` the estimate of ``R_i R_r^T`` from the pass with
            view ``r`` as the reference.
        mask: ``(B, C)`` bool, True for real views (measurements to or from a padded view are
            ignored; padded views get the identity).
        sigma_deg: scale of the robust (Cauchy) weight of a measurement's residual; ``0`` for
            plain least squares.
        prior_deg: scale of the short-edge prior; ``0`` for none.
        iters: sweeps over the views (each view updated once per sweep).

    Returns:
        ``(B, C, 3, 3)`` canonical rotations, view 0 at the identity. Starts from the reference
        pass (moved to view 0's frame) with the highest total weight.
    """
    if M.dim() != 5 or M.shape[1] != M.shape[2] or M.shape[-2:] != (3, 3):
        raise ValueError(f"M: expected shape (B, C, C, 3, 3), got {tuple(M.shape)}")
    B, C = M.shape[:2]
    if mask.shape != (B, C):
        raise ValueError(f"mask: expected shape {(B, C)}, got {tuple(mask.shape)}")
    eye = torch.eye(3, dtype=M.dtype, device=M.device)
    valid = mask[:, :, None] & mask[:, None, :] & ~torch.eye(C, dtype=torch.bool, device=M.device)
    prior = valid.to(M.dtype)
    if prior_deg > 0:
        prior = prior * torch.exp(-((geodesic_angle(M, eye) / math.radians(prior_deg)) ** 2))

    def weights(R: torch.Tensor) -> torch.Tensor:
        if sigma_deg <= 0:
            return prior
        # residual of M[r, i] against R_i R_r^T (indexed [b, r, i])
        res = geodesic_angle(M, R[:, None, :] @ R[:, :, None].transpose(-1, -2))
        return prior / (1.0 + (res / math.radians(sigma_deg)) ** 2)

    # start from the reference pass that agrees best with all measurements: pass r's poses
    # moved to the frame of view 0 (R_i = M[r, i] M[r, 0]^T); coordinate sweeps alone cannot
    # turn a consistent group of views that a wrong start put in the wrong place as a whole
    cands = M @ M[:, :, :1].transpose(-1, -2)  # (B, r, i, 3, 3)
    cands = torch.where(mask[:, None, :, None, None], cands, eye)
    score = torch.stack([weights(cands[:, r]).flatten(1).sum(1) for r in range(C)], 1)
    score = score.masked_fill(~mask, -1.0)
    R = cands[torch.arange(B, device=M.device), score.argmax(1)].clone()
    R[:, 0] = eye  # exactly, not up to rounding
    for _ in range(iters):
        w = weights(R)
        for i in range(1, C):  # Gauss-Seidel: each update sees the views already updated
            from_r = (w[:, :, i, None, None] * (M[:, :, i] @ R)).sum(1)
            to_j = (w[:, i, :, None, None] * (M[:, i].transpose(-1, -2) @ R)).sum(1)
            Ri = project_to_rotation(from_r + to_j + 1e-9 * eye)
            R = R.clone()
            R[:, i] = torch.where(mask[:, i, None, None], Ri, eye)
    return R


def reference_gather(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Indices that build the ``B * C`` reference passes of :func:`all_reference_poses`.

    Pass ``b * C + r`` is sequence ``b`` with views 0 and ``r`` swapped (pass 0 where view ``r``
    is padding): ``x[b_index, gather]`` turns a ``(B, C, ...)`` tensor into ``(B * C, C, ...)``,
    and ``y[arange(B * C)[:, None], gather]`` puts an output back in the original view order
    (a swap is its own inverse).

    Returns:
        ``b_index (B * C, 1)`` and ``gather (B * C, C)``.
    """
    B, C = mask.shape
    perms = []
    for r in range(C):
        p = list(range(C))
        p[0], p[r] = p[r], p[0]
        perms.append(p)
    perm = torch.tensor(perms, device=mask.device)  # (C, C)
    idx = torch.where(mask[:, :, None], perm[None], perm[0][None, None])  # (B, C, C)
    b_index = torch.arange(B, device=mask.device).repeat_interleave(C)[:, None]
    return b_index, idx.reshape(B * C, C)


def all_reference_poses(
    model, images: torch.Tensor, K: torch.Tensor, mask: torch.Tensor, generator=None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Run ``model`` once per reference view, as one batch of ``B * C`` sequences.

    Args:
        model: a :class:`~sparsepose_lite.model.SparsePose`.
        images: ``(B, C, 3, H, W)``, K: ``(B, C, 3, 3)``, mask: ``(B, C)`` (view 0 real).
        generator: the refiner's random source.

    Returns:
        ``R (B, C, C, 3, 3)`` with ``R[b, r, i]`` view i's rotation in the frame of view r
        (an estimate of ``R_i R_r^T``), and ``t (B, C, C, 3)`` likewise, in the original view
        order. A padded reference ``r`` repeats pass 0.
    """
    B, C = mask.shape
    b_index, gather = reference_gather(mask)
    out = model(
        images[b_index, gather], K[b_index, gather], mask[b_index, gather], generator=generator
    )
    # undo each swap: output position j holds view gather[j]; the swap is its own inverse
    R = out["R"][torch.arange(B * C, device=images.device)[:, None], gather]
    t = out["t"][torch.arange(B * C, device=images.device)[:, None], gather]
    return R.reshape(B, C, C, 3, 3), t.reshape(B, C, C, 3)


def synchronised_poses(
    model,
    images: torch.Tensor,
    K: torch.Tensor,
    mask: torch.Tensor,
    generator=None,
    sigma_deg: float = 20.0,
    prior_deg: float = 75.0,
    iters: int = 30,
) -> dict[str, torch.Tensor]:
    """Canonical poses of every view from C reference passes, synchronised.

    Returns:
        dict with ``R (B, C, 3, 3)``, ``t (B, C, 3)`` (OpenCV world-to-camera, view 0 at the
        identity), the single-pass ``R_single``, ``t_single`` (view 0 as the reference) and
        each view's ``confidence (B, C)`` in [0, 1], how well the reference passes agree on its
        rotation (:func:`~sparsepose_lite.model.confidence.reference_agreement`).
    """
    R_all, t_all = all_reference_poses(model, images, K, mask, generator)
    R = synchronise_rotations(R_all, mask, sigma_deg, prior_deg, iters)
    R0, t0 = R_all[:, 0], t_all[:, 0]
    t = t0 + R0[..., :, 2] - R[..., :, 2]
    t = torch.where(mask[..., None], t, torch.zeros_like(t))
    t[:, 0] = 0.0
    confidence = reference_agreement(R_all, R, mask)
    return {"R": R, "t": t, "R_single": R0, "t_single": t0, "confidence": confidence}
