"""The polar ground warp: each view's image resampled on a polar grid laid on the ground plane.

Why: on an object-centred orbit every camera looks at the same ground around the object's foot.
Laid out on a polar grid about one ground point, in a frame that turns with the camera, the
ground of two views differs only by a *circular shift* along the angle axis, and the shift is
their relative yaw. One view's yaw-free geometry is enough to build its warp: the world's up
direction in the camera frame (gravity) and the centre point on the ground, in camera
coordinates (:mod:`sparsepose_lite.search.view_head` predicts both from one frame).

Frames (world +z up, OpenCV cameras, ``docs/conventions.md``, "Cameras"):

* a view's **ground frame**, in camera coordinates: ``x`` the horizontal direction towards the
  camera (the camera's forward axis projected on the ground, negated), ``y = up x x``, ``z = up``;
  the columns of ``B = [x, y, up]`` map ground-frame coordinates to camera coordinates;
* a camera's **yaw**: the world azimuth of its ground frame's ``x`` axis, so that a world point at
  azimuth ``psi`` about the centre lies at polar angle ``psi - yaw`` in that view's warp, and
  ``R = B Rz(yaw)^T``, ``t`` = the centre in camera coordinates (:func:`poses_from_yaw`).

By hand: a camera at ``(2, 0, 1)`` looking at the origin has its forward axis along
``(-2, 0, -1)/sqrt(5)``; projected on the ground and negated, that is world ``+x``, so its yaw
is 0. One at ``(0, 2, 1)`` has yaw 90 degrees.

>>> import math
>>> from sparsepose_lite.cameras import look_at
>>> R, t = look_at(torch.tensor([[2.0, 0, 1], [0, 2.0, 1]]), torch.zeros(2, 3))
>>> [round(math.degrees(float(a))) for a in camera_yaw(R)]
[0, 90]
>>> up, centre = R[:, :, 2], t  # world z in camera coordinates; the world origin
>>> R2, t2 = poses_from_yaw(up, centre, camera_yaw(R))
>>> bool(torch.allclose(R2, R, atol=1e-6)), bool(torch.allclose(t2, t))
(True, True)
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from .._checks import check_shape

__all__ = [
    "ground_frames",
    "camera_yaw",
    "poses_from_yaw",
    "polar_ground_points",
    "sample_polar",
    "DEFAULT_RADII",
]

DEFAULT_RADII = (0.45, 2.0, 24)
"""``(inner, outer, count)`` of the polar grid's radii, in world units (the world's objects have
a largest side of 1). The ground within about two object sizes of the foot carries the cue; far
ground is foreshortened and blurred (``docs/learnability.md``, section 17)."""


def ground_frames(up: torch.Tensor) -> torch.Tensor:
    """Each view's ground frame ``B = [x, y, up]`` in camera coordinates.

    Args:
        up: ``(..., 3)`` the world's up direction in camera coordinates (normalised here).

    Returns:
        ``(..., 3, 3)`` rotations whose columns are the frame's axes.
    """
    check_shape(up, "up", (3,))
    up = F.normalize(up, dim=-1)
    fwd = torch.zeros_like(up)
    fwd[..., 2] = 1.0
    x = -(fwd - (fwd * up).sum(-1, keepdim=True) * up)
    x = F.normalize(x, dim=-1)
    y = torch.linalg.cross(up, x, dim=-1)
    return torch.stack([x, y, up], dim=-1)


def camera_yaw(R: torch.Tensor) -> torch.Tensor:
    """The yaw ``(...)`` in radians of world-to-camera rotations ``R (..., 3, 3)`` (world +z up):
    the azimuth of the camera's backward axis projected on the ground."""
    check_shape(R, "R", (3, 3))
    fwd_world = R[..., 2, :]  # the camera's +z axis in world coordinates
    return torch.atan2(-fwd_world[..., 1], -fwd_world[..., 0])


def poses_from_yaw(
    up: torch.Tensor, centre: torch.Tensor, yaw: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """World-to-camera poses from each view's up direction, ground centre and yaw.

    The world frame has its origin at the centre point, +z up, and camera ``i``'s ground-frame
    ``x`` axis at azimuth ``yaw_i``.

    Args:
        up: ``(C, 3)`` up direction in each camera's frame.
        centre: ``(C, 3)`` the common ground point in each camera's frame.
        yaw: ``(C,)`` radians.

    Returns:
        ``R (C, 3, 3)``, ``t (C, 3)``.
    """
    check_shape(centre, "centre", (3,))
    B = ground_frames(up)
    c, s = torch.cos(yaw), torch.sin(yaw)
    z, o = torch.zeros_like(c), torch.ones_like(c)
    Rz_T = torch.stack([torch.stack([c, s, z], -1), torch.stack([-s, c, z], -1),
                        torch.stack([z, z, o], -1)], -2)  # fmt: skip
    return B @ Rz_T.to(B.dtype), centre


def polar_ground_points(
    frames: torch.Tensor, centre: torch.Tensor, radii: torch.Tensor, n_angles: int
) -> torch.Tensor:
    """Camera-frame points of a polar grid on the ground plane.

    Args:
        frames: ``(..., 3, 3)`` ground frames (:func:`ground_frames`).
        centre: ``(..., 3)`` the grid's centre on the ground, camera frame.
        radii: ``(NR,)`` radii.
        n_angles: NA, angles ``2 pi k / NA`` from the frame's ``x`` axis towards ``y``.

    Returns:
        ``(..., NR, NA, 3)``.
    """
    ang = torch.arange(n_angles, dtype=frames.dtype, device=frames.device) * (
        2 * math.pi / n_angles
    )
    circle = torch.stack([torch.cos(ang), torch.sin(ang)], -1)  # (NA, 2)
    planar = radii.to(frames)[:, None, None] * circle  # (NR, NA, 2)
    offsets = torch.einsum("...ij,rkj->...rki", frames[..., :, :2], planar)
    return centre[..., None, None, :] + offsets


def sample_polar(
    gray: torch.Tensor,
    K: torch.Tensor,
    points: torch.Tensor,
    object_prob: torch.Tensor | None = None,
    object_threshold: float = 0.2,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample images at the projections of polar grids of points.

    Args:
        gray: ``(C, 1, H, W)`` images (one channel).
        K: ``(C, 3, 3)`` pixel intrinsics of those images.
        points: ``(C, ..., 3)`` camera-frame points (any grid shape after C).
        object_prob: optional ``(C, 1, H, W)`` probability that a pixel shows the object (the
            object hides the ground: those samples are invalid).
        object_threshold: samples whose object probability exceeds this are invalid.

    Returns:
        ``values (C, ...)`` and ``valid (C, ...)`` (1.0 where the point is in front of the
        camera, inside the image and not on the object; else 0.0).
    """
    C, _, H, W = gray.shape
    check_shape(K, "K", (C, 3, 3))
    grid_shape = points.shape[1:-1]
    P = points.reshape(C, -1, 3)
    uvw = P @ K.to(P.dtype).transpose(1, 2)
    z = uvw[..., 2]
    uv = uvw[..., :2] / z[..., None].clamp_min(1e-6)
    gx = (uv[..., 0] + 0.5) / W * 2 - 1  # pixel centres at integers (docs/conventions.md)
    gy = (uv[..., 1] + 0.5) / H * 2 - 1
    grid = torch.stack([gx, gy], -1)[:, None].to(gray.dtype)  # (C, 1, N, 2)
    values = F.grid_sample(gray, grid, align_corners=False)[:, 0, 0]
    valid = (gx.abs() < 0.98) & (gy.abs() < 0.98) & (z > 0)
    if object_prob is not None:
        obj = F.grid_sample(object_prob.to(gray.dtype), grid, align_corners=False)[:, 0, 0]
        valid &= obj < object_threshold
    valid = valid.to(values.dtype)
    return (values * valid).reshape(C, *grid_shape), valid.reshape(C, *grid_shape)
