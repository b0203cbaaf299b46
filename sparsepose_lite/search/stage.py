"""The ground yaw search: poses for C full frames from their ground, as one stage.

Steps (each in its own module):

1. :class:`~sparsepose_lite.search.view_head.ViewGeometryHead` on every frame: the up
   direction, the object's foot on the ground (pixel and depth) and the object's mask.
2. :mod:`~sparsepose_lite.search.polar`: each frame's ground resampled on a polar grid about
   its foot, in a frame that turns with the camera; the object's pixels are left out.
3. :mod:`~sparsepose_lite.search.scores`: for every ordered pair, the NCC of the two warps at
   every yaw hypothesis (``n_angles`` bins), the second view's grid moved over a small grid of
   centres, the best kept; scores become log-probabilities with a temperature.
4. :mod:`~sparsepose_lite.search.joint`: every view's yaw bin by joint inference.
5. :func:`~sparsepose_lite.search.polar.poses_from_yaw`: rotations from up and yaw,
   translations from the feet.

This is a **departure from the paper**: SparsePose regresses the initial poses from global
image features. Its inductive biases are a ground plane under the object and gravity (the
cameras orbit an upright object), measured with and without in ``docs/learnability.md``
(section 17; the variants without them are ``docs/experiments/search_ablations.py``'s,
subclasses of :class:`GroundYawSearch` that override :meth:`~GroundYawSearch.view_geometry`
or :meth:`~GroundYawSearch.grid_frames`).

>>> stage = GroundYawSearch(SearchConfig(n_angles=36, offsets=0))
>>> K = torch.tensor([[55.0, 0, 31.5], [0, 55.0, 31.5], [0, 0, 1]]).expand(3, 3, 3)
>>> out = stage(torch.rand(3, 3, 64, 64), K)
>>> tuple(out["R"].shape), tuple(out["t"].shape), out["yaw_bins"][0].item()
((3, 3, 3), (3, 3), 0)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import torch
from torch import nn

from .._checks import check_shape
from .joint import joint_yaw_bins, view_agreement
from .polar import ground_frames, polar_ground_points, poses_from_yaw, sample_polar
from .scores import offset_grid, pairwise_yaw_scores
from .view_head import ViewGeometryHead, foot_in_camera

__all__ = ["SearchConfig", "GroundYawSearch"]


@dataclass(frozen=True)
class SearchConfig:
    """Every setting of the ground yaw search."""

    image_size: int = 64
    """Side of the square full frames the view head reads."""
    n_angles: int = 180
    """Yaw hypotheses (bins of 360 / n_angles degrees)."""
    radii: tuple[float, float, int] = (0.45, 2.0, 24)
    """Inner radius, outer radius (world units) and number of rings of the polar grid."""
    offsets: int = 3
    """The second view's grid centre is tried at ``(2 offsets + 1)^2`` points ..."""
    offset_step: float = 0.04
    """... this far apart on the ground (world units)."""
    object_threshold: float = 0.2
    """Samples whose predicted object probability exceeds this are left out."""
    temperature: float = 0.05
    """NCC differences of this size are one nat of log-score in the joint inference."""

    def __post_init__(self) -> None:
        if self.n_angles < 8 or self.offsets < 0 or self.temperature <= 0:
            raise ValueError("n_angles must be >= 8, offsets >= 0 and temperature > 0")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SearchConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown SearchConfig fields {unknown}")
        d = dict(data)
        if isinstance(d.get("radii"), list):
            d["radii"] = tuple(d["radii"])
        return cls(**d)

    def replace(self, **changes: Any) -> SearchConfig:
        return replace(self, **changes)


class GroundYawSearch(nn.Module):
    """The search stage (module docstring); holds the trainable view head."""

    def __init__(self, cfg: SearchConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or SearchConfig()
        self.head = ViewGeometryHead(cfg.image_size)

    def view_geometry(self, images: torch.Tensor, K: torch.Tensor) -> dict[str, torch.Tensor]:
        """The head's per-view geometry in camera coordinates: ``up (C, 3)``, ``foot (C, 3)``,
        ``object_prob (C, 1, S, S)`` (float64 geometry)."""
        out = self.head(images, K[:, 0, 0].to(images.dtype))
        up = out["up"].double()
        foot = foot_in_camera(out["foot_px"].double(), out["log_depth"].double(), K.double())
        return {"up": up, "foot": foot, "object_prob": torch.sigmoid(out["mask_logits"])[:, None]}

    def grid_frames(self, up: torch.Tensor, foot: torch.Tensor) -> torch.Tensor:
        """The frames ``(C, 3, 3)`` the views' polar grids lie in, about their feet
        ``foot (C, 3)``: each view's ground plane, from its up direction ``up (C, 3)``
        (:func:`~sparsepose_lite.search.polar.ground_frames`)."""
        return ground_frames(up)

    @torch.no_grad()
    def forward(self, images: torch.Tensor, K: torch.Tensor) -> dict[str, torch.Tensor]:
        """Poses of C views of one object.

        Args:
            images: ``(C, 3, S, S)`` full frames, float RGB in [0, 1].
            K: ``(C, 3, 3)`` their pixel intrinsics.

        Returns:
            ``R (C, 3, 3)``, ``t (C, 3)`` (world-to-camera, float64; the world's origin at view
            0's foot, +z up), ``yaw_bins (C,)``, ``scores (C, C, n_angles)``, ``agreement
            (C,)`` (each view's mean pair score at the yaws found,
            :func:`~sparsepose_lite.search.joint.view_agreement`: low where its ground matched
            nothing), and the head's ``up``, ``foot``, ``object_prob``.
        """
        C = images.shape[0]
        check_shape(K, "K", (C, 3, 3))
        cfg = self.cfg
        geo = self.view_geometry(images, K)
        frames = self.grid_frames(geo["up"], geo["foot"])
        lo, hi, n = cfg.radii
        radii = torch.linspace(lo, hi, int(n), dtype=torch.float64)
        gray = images.float().mean(1, keepdim=True)
        obj = geo["object_prob"]
        centre = polar_ground_points(frames, geo["foot"], radii, cfg.n_angles)
        warps = sample_polar(gray, K, centre, obj, cfg.object_threshold)
        offs = offset_grid(cfg.offsets, cfg.offset_step)  # (O, 2)
        moved = geo["foot"][:, None] + torch.einsum("cij,oj->coi", frames[..., :2], offs)
        grid = polar_ground_points(frames[:, None], moved, radii, cfg.n_angles)
        moved_warps = sample_polar(gray, K, grid, obj, cfg.object_threshold)
        scores, _ = pairwise_yaw_scores(warps, moved_warps)
        log_p = torch.log_softmax(scores / cfg.temperature, dim=-1)
        bins = joint_yaw_bins(log_p)
        yaw = bins.double() * (2 * math.pi / cfg.n_angles)
        R, t = poses_from_yaw(geo["up"], geo["foot"], yaw)
        agreement = view_agreement(scores, bins)
        return {"R": R, "t": t, "yaw_bins": bins, "scores": scores, "agreement": agreement, **geo}
