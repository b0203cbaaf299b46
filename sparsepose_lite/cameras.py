"""Cameras: centres, relative poses, principal rays, the canonical frame, projection, intrinsics.

Conventions (``docs/conventions.md``, sections "Cameras", "Pixel grid", "Canonical frame"):

* OpenCV, **world-to-camera**, column vectors: ``x_cam = R @ x_world + t``; pixel
  ``u ~ K @ x_cam``; camera axes +x right, +y down, +z forward; camera centre ``c = -R^T t``.
* Pixel coordinates follow OpenCV: the centre of the top-left pixel is ``(0, 0)``, so the centre
  of a ``W x H`` image is ``((W - 1) / 2, (H - 1) / 2)``.
* The canonical frame of C cameras: camera 0 at ``R = I, t = 0``, scaled so that camera 0 is at
  distance 1 from the least-squares intersection of all principal (optical) axes
  (:func:`canonicalize`).

The conversions to other conventions (PyTorch3D / CO3D, COLMAP, OpenGL / NeRF) live in
:mod:`sparsepose_lite.camera_conversions`, and the intrinsics ``K`` in
:mod:`sparsepose_lite.intrinsics`; their names are importable from here too.

Shapes: ``C`` cameras, ``P`` points; every function is batched over leading dimensions.
"""

from __future__ import annotations

import torch

from ._checks import as_tensor, check_finite, check_pose, check_shape
from .camera_conversions import *  # noqa: F403 -- the conversions, importable from here too
from .camera_conversions import __all__ as _CONVERSIONS
from .intrinsics import crop_resize_intrinsics, intrinsics_matrix

__all__ = [
    "camera_centers",
    "transform_points",
    "invert_pose",
    "compose_poses",
    "relative_pose",
    "look_at",
    "principal_rays",
    "principal_ray_intersection",
    "canonicalize",
    "project",
    "unproject",
    "intrinsics_matrix",
    "crop_resize_intrinsics",
    "DegenerateRaysError",
    *_CONVERSIONS,
]


class DegenerateRaysError(ValueError):
    """The principal rays have no unique least-squares intersection (they are all parallel)."""


def camera_centers(R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Camera centres in world coordinates, ``c = -R^T t``.

    Args:
        R: ``(..., 3, 3)`` world-to-camera rotations.
        t: ``(..., 3)`` world-to-camera translations.

    Returns:
        ``(..., 3)``.

    >>> camera_centers(torch.eye(3), torch.tensor([0.0, 0.0, 2.0])) + 0.0  # + 0.0 clears -0.0
    tensor([ 0.,  0., -2.])
    """
    R, t = check_pose(R, t)
    return -(R.transpose(-1, -2) @ t[..., None])[..., 0]


def transform_points(R: torch.Tensor, t: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Apply ``x -> R x + t`` to points ``(..., P, 3)``; ``R (..., 3, 3)``, ``t (..., 3)``."""
    R, t = check_pose(R, t)
    points = as_tensor(points, "points", dtype=R.dtype)
    check_shape(points, "points", (-1, 3))
    return points @ R.transpose(-1, -2) + t[..., None, :]


def invert_pose(R: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The inverse rigid transform: ``(R^T, -R^T t)`` (world-to-camera <-> camera-to-world)."""
    R, t = check_pose(R, t)
    Rt = R.transpose(-1, -2)
    return Rt, -(Rt @ t[..., None])[..., 0]


def compose_poses(
    R2: torch.Tensor, t2: torch.Tensor, R1: torch.Tensor, t1: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """``T2 @ T1``: first apply ``(R1, t1)``, then ``(R2, t2)``. Returns ``(R2 R1, R2 t1 + t2)``."""
    R2, t2 = check_pose(R2, t2)
    R1, t1 = check_pose(R1, t1)
    return R2 @ R1, (R2 @ t1[..., None])[..., 0] + t2


def relative_pose(
    R_i: torch.Tensor, t_i: torch.Tensor, R_j: torch.Tensor, t_j: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The pose of camera j relative to camera i: the map from camera-i to camera-j coordinates.

    ``R_ij = R_j R_i^T`` and ``t_ij = t_j - R_ij t_i``, so ``x_j = R_ij x_i + t_ij``.
    """
    Ri_inv, ti_inv = invert_pose(R_i, t_i)
    return compose_poses(R_j, t_j, Ri_inv, ti_inv)


def look_at(
    eye: torch.Tensor, target: torch.Tensor, up: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """World-to-camera pose (OpenCV) of a camera at ``eye`` looking at ``target``.

    The camera's +z axis points from ``eye`` to ``target``; its +y axis (image down) points
    along ``-up`` as far as possible, so ``up`` appears up in the image.

    Args:
        eye: ``(..., 3)`` camera centres.
        target: ``(..., 3)`` points looked at.
        up: ``(..., 3)`` world up direction; default ``+z``.

    Returns:
        ``R (..., 3, 3)``, ``t (..., 3)``.

    Raises:
        ValueError: ``eye == target``, or the viewing direction is parallel to ``up``.

    >>> R, t = look_at(torch.tensor([2.0, 0.0, 0.0]), torch.zeros(3))
    >>> R + 0.0  # rows: right = +y world, down = -z world, forward = -x world
    tensor([[ 0.,  1.,  0.],
            [ 0.,  0., -1.],
            [-1.,  0.,  0.]])
    """
    eye = as_tensor(eye, "eye")
    target = as_tensor(target, "target", dtype=eye.dtype)
    check_shape(eye, "eye", (3,))
    check_shape(target, "target", (3,))
    if up is None:
        up = torch.tensor([0.0, 0.0, 1.0], dtype=eye.dtype, device=eye.device)
    up = as_tensor(up, "up", dtype=eye.dtype)
    fwd = target - eye
    n = fwd.norm(dim=-1, keepdim=True)
    if (n < 1e-12).any():
        raise ValueError("look_at: eye and target coincide; the viewing direction is undefined")
    fwd = fwd / n
    right = torch.linalg.cross(fwd, up.expand_as(fwd), dim=-1)
    rn = right.norm(dim=-1, keepdim=True)
    if (rn < 1e-9).any():
        raise ValueError("look_at: viewing direction is parallel to `up`; pass another `up`")
    right = right / rn
    down = torch.linalg.cross(fwd, right, dim=-1)
    R = torch.stack([right, down, fwd], dim=-2)
    t = -(R @ eye[..., None])[..., 0]
    return R, t


def principal_rays(R: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Origins (camera centres) and unit directions (the camera +z axes) of the principal rays.

    Returns:
        ``origins (..., 3)``, ``directions (..., 3)`` in world coordinates.
    """
    R, t = check_pose(R, t)
    return camera_centers(R, t), R[..., 2, :]


def principal_ray_intersection(
    R: torch.Tensor,
    t: torch.Tensor,
    mask: torch.Tensor | None = None,
    degenerate: str = "raise",
    rel_tol: float = 1e-6,
) -> torch.Tensor:
    """The point closest, in the least-squares sense, to all principal rays of C cameras.

    Minimizes ``sum_i w_i ||(I - d_i d_i^T)(p - c_i)||^2`` over ``p``: the normal equations
    ``A p = b`` with ``A = sum_i w_i (I - d_i d_i^T)``, ``b = sum_i w_i (I - d_i d_i^T) c_i``.
    The solution is unique unless all rays are parallel (then ``A`` has rank 2).

    Args:
        R: ``(..., C, 3, 3)`` world-to-camera rotations, C >= 2.
        t: ``(..., C, 3)``.
        mask: optional ``(..., C)`` bool, which cameras take part (padded cameras: False).
        degenerate: what to do when the rays are (nearly) parallel: ``"raise"`` raises
            :class:`DegenerateRaysError`; ``"fallback"`` adds a Tikhonov term pulling ``p``
            towards the point one mean camera distance ahead of the mean camera centre along the
            mean viewing direction (so a model's arbitrary poses never crash the refiner; the
            term is ``rel_tol * trace(A)`` and changes a well-posed answer by a negligible amount).
        rel_tol: rays count as parallel when the smallest eigenvalue of ``A`` is below
            ``rel_tol * trace(A)``.

    Returns:
        ``(..., 3)`` world points.

    >>> from sparsepose_lite.cameras import look_at
    >>> eyes = torch.tensor([[2.0, 0, 0], [0, 2.0, 0], [0, 0, 2.0]])
    >>> R, t = look_at(eyes, torch.tensor([0.1, 0.2, 0.3]), torch.tensor([1.0, 1.0, 0.0]))
    >>> principal_ray_intersection(R, t)
    tensor([0.1000, 0.2000, 0.3000])
    """
    R, t = check_pose(R, t)
    if R.dim() < 3:
        raise ValueError(f"R: expected shape (..., C, 3, 3) with C >= 2, got {tuple(R.shape)}")
    check_finite(R, "R")
    check_finite(t, "t")
    if degenerate not in ("raise", "fallback"):
        raise ValueError(f"degenerate must be 'raise' or 'fallback', got {degenerate!r}")
    c, d = principal_rays(R, t)  # (..., C, 3)
    if mask is None:
        w = torch.ones(c.shape[:-1], dtype=c.dtype, device=c.device)
    else:
        mask = torch.as_tensor(mask, device=c.device)
        if mask.shape != c.shape[:-1]:
            raise ValueError(f"mask: expected shape {tuple(c.shape[:-1])}, got {tuple(mask.shape)}")
        w = mask.to(c.dtype)
    if (w.sum(-1) < 2).any():
        raise ValueError("principal_ray_intersection needs at least 2 cameras per set")
    eye = torch.eye(3, dtype=c.dtype, device=c.device)
    proj = eye - d[..., :, None] * d[..., None, :]  # (..., C, 3, 3)
    A = (w[..., None, None] * proj).sum(-3)
    b = (w[..., None, None] * proj @ c[..., None]).sum(-3)[..., 0]
    trace = A.diagonal(dim1=-2, dim2=-1).sum(-1)
    min_eig = torch.linalg.eigvalsh(A)[..., 0]
    bad = min_eig < rel_tol * trace
    if degenerate == "raise":
        if bad.any():
            raise DegenerateRaysError(
                "principal rays are (nearly) parallel, so they have no unique intersection; "
                "cameras must look at a common point from different directions "
                "(use degenerate='fallback' to get a regularized answer)"
            )
        return torch.linalg.solve(A, b[..., None])[..., 0]
    # fallback: Tikhonov towards a point ahead of the cameras
    wn = w / w.sum(-1, keepdim=True)
    c_mean = (wn[..., None] * c).sum(-2)
    d_mean = (wn[..., None] * d).sum(-2)
    spread = (wn * (c - c_mean[..., None, :]).norm(dim=-1)).sum(-1).clamp_min(1e-6)
    p0 = c_mean + d_mean * spread[..., None]
    lam = (rel_tol * trace).clamp_min(1e-12)[..., None, None]
    return torch.linalg.solve(A + lam * eye, (b + lam[..., 0] * p0)[..., None])[..., 0]


def canonicalize(
    R: torch.Tensor,
    t: torch.Tensor,
    mask: torch.Tensor | None = None,
    degenerate: str = "raise",
    return_scale: bool = False,
):
    """Express C cameras in the canonical frame (``docs/conventions.md``, "Canonical frame").

    The world is moved so that camera 0 is at ``R = I, t = 0`` (new world = camera 0's frame)
    and scaled so that camera 0 is at distance 1 from the least-squares intersection of the
    principal rays. Rotations ``R_i R_0^T``; translations ``s (t_i - R_i R_0^T t_0)``.

    Args:
        R: ``(..., C, 3, 3)`` world-to-camera rotations.
        t: ``(..., C, 3)`` world-to-camera translations.
        mask: optional ``(..., C)`` bool of valid cameras; camera 0 must be valid.
        degenerate: see :func:`principal_ray_intersection`.
        return_scale: also return the scale ``s (...)`` applied to the world.

    Returns:
        ``R_c (..., C, 3, 3)``, ``t_c (..., C, 3)`` (and ``s`` if asked).

    Raises:
        ValueError: the intersection coincides with camera 0 (scale undefined), or see
            :func:`principal_ray_intersection`.
    """
    R, t = check_pose(R, t)
    if R.dim() < 3:
        raise ValueError(f"R: expected shape (..., C, 3, 3), got {tuple(R.shape)}")
    if mask is not None:
        mask = torch.as_tensor(mask, device=R.device)
        if mask.shape != R.shape[:-2]:
            raise ValueError(f"mask: expected shape {tuple(R.shape[:-2])}, got {tuple(mask.shape)}")
        if not mask[..., 0].all():
            raise ValueError("canonicalize: camera 0 (the reference) must be valid in every set")
    R0, t0 = R[..., :1, :, :], t[..., :1, :]
    R_c = R @ R0.transpose(-1, -2)
    t_c = t - (R_c @ t0[..., None])[..., 0]
    p = principal_ray_intersection(R_c, t_c, mask=mask, degenerate=degenerate)  # in camera-0 frame
    dist = p.norm(dim=-1)
    if (dist < 1e-9).any():
        raise ValueError(
            "canonicalize: the principal-ray intersection is at camera 0; scale undefined"
        )
    s = 1.0 / dist
    t_c = t_c * s[..., None, None]
    if mask is not None:  # padded cameras: identity, zero
        m = mask[..., None, None]
        R_c = torch.where(m, R_c, torch.eye(3, dtype=R.dtype, device=R.device).expand_as(R_c))
        t_c = torch.where(m[..., 0], t_c, torch.zeros_like(t_c))
    return (R_c, t_c, s) if return_scale else (R_c, t_c)


def project(
    points: torch.Tensor, K: torch.Tensor, R: torch.Tensor, t: torch.Tensor, eps: float = 1e-8
) -> tuple[torch.Tensor, torch.Tensor]:
    """Project world points into cameras: ``u ~ K (R x + t)``.

    Args:
        points: ``(..., P, 3)`` world points.
        K: ``(..., 3, 3)`` intrinsics (pixels, OpenCV).
        R: ``(..., 3, 3)``; t: ``(..., 3)``. Leading dims broadcast with those of ``points``.
        eps: depths are clamped to ``eps`` in the division (points behind the camera get
            meaningless pixels; use the returned depth to mask them).

    Returns:
        ``uv (..., P, 2)`` pixel coordinates and ``depth (..., P)`` (camera-frame z), in the
        promoted dtype of ``points``, ``K``, ``R`` and ``t`` (float32 and float64: float64).

    >>> K = torch.tensor([[100.0, 0, 32], [0, 100.0, 32], [0, 0, 1]])
    >>> uv, z = project(torch.tensor([[0.1, -0.2, 2.0]]), K, torch.eye(3), torch.zeros(3))
    >>> uv, z
    (tensor([[37., 22.]]), tensor([2.]))
    """
    K, R, t = as_tensor(K, "K"), as_tensor(R, "R"), as_tensor(t, "t")
    points = as_tensor(points, "points")
    check_shape(K, "K", (3, 3))
    dtype = K.dtype
    for arg in (R, t, points):
        dtype = torch.promote_types(dtype, arg.dtype)
    K = K.to(dtype)
    x = transform_points(R.to(dtype), t.to(dtype), points.to(dtype))
    z = x[..., 2]
    xn = x[..., :2] / z.clamp_min(eps)[..., None]
    uv = xn @ K[..., None, :2, :2].transpose(-1, -2)[..., 0, :, :] + K[..., None, :2, 2]
    return uv, z


def unproject(
    uv: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, R: torch.Tensor, t: torch.Tensor
) -> torch.Tensor:
    """World points from pixels ``(..., P, 2)`` and camera-frame depths ``(..., P)``."""
    K = as_tensor(K, "K")
    check_shape(K, "K", (3, 3))
    uv = as_tensor(uv, "uv", dtype=K.dtype)
    check_shape(uv, "uv", (-1, 2))
    depth = as_tensor(depth, "depth", dtype=K.dtype)
    ones = torch.ones_like(uv[..., :1])
    rays = torch.cat([uv, ones], -1) @ torch.linalg.inv(K).transpose(-1, -2)
    x_cam = rays * depth[..., None]
    Rinv, tinv = invert_pose(R, t)
    return transform_points(Rinv, tinv, x_cam)
