"""Starting poses for the refiner: the true poses, perturbed by a known amount.

The refiner (:mod:`sparsepose_lite.model.refiner`) is trained and studied from starts it can
reach: poses near the truth, in the right mode. :func:`perturb_poses` turns each free camera
(real and not camera 0) by a random rotation about a random axis, by an angle drawn from
``|N(0, rot_deg)|`` (a half-normal: median about ``0.67 rot_deg``), and moves its centre by a
Gaussian of ``trans`` per axis (canonical units: camera 0 is at distance 1 from the scene
centre), keeping camera 0 at the identity.

>>> R = torch.eye(3).expand(1, 3, 3, 3)
>>> t = torch.zeros(1, 3, 3)
>>> mask = torch.ones(1, 3, dtype=torch.bool)
>>> g = torch.Generator().manual_seed(0)
>>> Rp, tp = perturb_poses(R, t, mask, rot_deg=10.0, trans=0.0, generator=g)
>>> from sparsepose_lite.rotations import geodesic_angle
>>> [round(math.degrees(float(a)), 1) for a in geodesic_angle(Rp[0], R[0])]  # camera 0 stays
[0.0, 6.0, 1.8]
"""

from __future__ import annotations

import math

import torch

from ..rotations import axis_angle_to_matrix
from .initializer import free_cameras

__all__ = ["perturb_poses"]


def perturb_poses(
    R: torch.Tensor,
    t: torch.Tensor,
    mask: torch.Tensor,
    rot_deg: float,
    trans: float,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """World-to-camera poses ``R (B, C, 3, 3)``, ``t (B, C, 3)`` with every free camera turned
    about its own centre and moved (module docstring).

    Args:
        R, t: canonical poses (camera 0 at the identity).
        mask: ``(B, C)`` bool, real views.
        rot_deg: scale of the rotation angle (degrees).
        trans: scale of the centre's move per axis.
        generator: random source (on ``R``'s device).

    Returns:
        the perturbed ``R``, ``t`` (camera 0 and padded cameras unchanged).
    """
    free = free_cameras(mask)
    kw = {"generator": generator, "device": R.device, "dtype": R.dtype}
    axis = torch.nn.functional.normalize(torch.randn(*R.shape[:2], 3, **kw), dim=-1)
    angle = torch.randn(*R.shape[:2], 1, **kw).abs() * math.radians(rot_deg)
    dR = axis_angle_to_matrix(axis * angle * free[..., None].to(R.dtype))
    centre = -(R.transpose(-1, -2) @ t[..., None])[..., 0]
    centre = centre + torch.randn(*R.shape[:2], 3, **kw) * trans * free[..., None].to(R.dtype)
    R_new = dR @ R  # turned about the camera's own centre
    t_new = -(R_new @ centre[..., None])[..., 0]
    return torch.where(free[..., None, None], R_new, R), torch.where(free[..., None], t_new, t)
