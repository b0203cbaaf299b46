"""Rotations: quaternions, axis-angle, the 6D form, geodesic distance, random rotations.

Conventions (``docs/conventions.md``, "Cameras"): rotations are ``(..., 3, 3)`` matrices acting
on column vectors; quaternions are ``(w, x, y, z)``, unit norm, and sign-canonical (``w >= 0``)
wherever a unique one is returned. Conversions wrap kornia's (which already use
``(w, x, y, z)``) and fix what our convention needs on top: normalization, the sign of the
returned quaternion, input checks.

Every function is batched over leading dimensions and differentiable unless stated otherwise.

>>> import torch
>>> R = axis_angle_to_matrix(torch.tensor([0.0, 0.0, torch.pi / 2]))  # 90 deg about z
>>> R @ torch.tensor([1.0, 0.0, 0.0])  # x -> y
tensor([-4.3711e-08,  1.0000e+00,  0.0000e+00])
>>> matrix_to_quaternion(R)
tensor([0.7071, 0.0000, 0.0000, 0.7071])
"""

from __future__ import annotations

import kornia.geometry.conversions as kgc
import torch

from ._checks import as_tensor, check_finite, check_shape

__all__ = [
    "quaternion_to_matrix",
    "matrix_to_quaternion",
    "standardize_quaternion",
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "rotation_6d_to_matrix",
    "matrix_to_rotation_6d",
    "geodesic_angle",
    "random_rotations",
    "is_rotation_matrix",
]


def standardize_quaternion(q: torch.Tensor) -> torch.Tensor:
    """Flip ``q`` to the hemisphere ``w >= 0`` (``q`` and ``-q`` are the same rotation).

    Args:
        q: quaternions ``(..., 4)`` as ``(w, x, y, z)``.

    Returns:
        ``(..., 4)``, the same rotations with ``w >= 0``. Where ``w == 0`` exactly (180-degree
        rotations) the first non-zero of ``(x, y, z)`` is made positive, so the result is unique.
    """
    q = as_tensor(q, "q")
    check_shape(q, "q", (4,))
    # sign: of w, or of the first non-zero vector component when w == 0
    key = q[..., 0]
    for i in (1, 2, 3):
        key = torch.where(key == 0, q[..., i], key)
    sign = torch.where(key < 0, -torch.ones_like(key), torch.ones_like(key))
    return q * sign[..., None]


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices from quaternions ``(w, x, y, z)``; input is normalized first.

    Args:
        q: ``(..., 4)``, any non-zero norm.

    Returns:
        ``(..., 3, 3)`` rotation matrices.

    Raises:
        ValueError: wrong shape, non-finite values, or a (near) zero quaternion.

    >>> quaternion_to_matrix(torch.tensor([1.0, 0.0, 0.0, 0.0]))
    tensor([[1., 0., 0.],
            [0., 1., 0.],
            [0., 0., 1.]])
    """
    q = as_tensor(q, "q")
    check_shape(q, "q", (4,))
    check_finite(q, "q")
    norm = q.norm(dim=-1, keepdim=True)
    if (norm < 1e-12).any():
        raise ValueError("q: a quaternion has zero norm; it does not define a rotation")
    q = q / norm
    lead = q.shape[:-1]
    return kgc.quaternion_to_rotation_matrix(q.reshape(-1, 4)).reshape(*lead, 3, 3)


def matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """Unit quaternions ``(w, x, y, z)`` with ``w >= 0`` from rotation matrices.

    Args:
        R: ``(..., 3, 3)`` rotation matrices.

    Returns:
        ``(..., 4)`` unit quaternions, sign-canonical (see :func:`standardize_quaternion`).
    """
    R = as_tensor(R, "R")
    check_shape(R, "R", (3, 3))
    check_finite(R, "R")
    lead = R.shape[:-2]
    eps = 1e-12 if R.dtype == torch.float64 else 1e-8
    q = kgc.rotation_matrix_to_quaternion(R.reshape(-1, 3, 3), eps=eps).reshape(*lead, 4)
    q = q / q.norm(dim=-1, keepdim=True)
    return standardize_quaternion(q)


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rotation matrices from axis-angle vectors (direction = axis, norm = angle in radians).

    Args:
        axis_angle: ``(..., 3)``.

    Returns:
        ``(..., 3, 3)``. Exact (Rodrigues) with a Taylor expansion near zero, so small angles and
        their gradients are accurate.
    """
    v = as_tensor(axis_angle, "axis_angle")
    check_shape(v, "axis_angle", (3,))
    check_finite(v, "axis_angle")
    lead = v.shape[:-1]
    return kgc.axis_angle_to_rotation_matrix(v.reshape(-1, 3)).reshape(*lead, 3, 3)


def matrix_to_axis_angle(R: torch.Tensor) -> torch.Tensor:
    """Axis-angle vectors ``(..., 3)`` with angle in ``[0, pi]`` from rotation matrices.

    Goes through the sign-canonical quaternion, which is accurate near 0 and near 180 degrees.
    At exactly 180 degrees the axis sign is the one of :func:`standardize_quaternion`.
    """
    q = matrix_to_quaternion(R)
    vec = q[..., 1:]
    sin_half = vec.norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(sin_half, q[..., :1])
    # angle / sin(angle/2) -> 2 as angle -> 0
    small = sin_half < 1e-7
    factor = torch.where(small, 2.0 + (sin_half**2) / 3.0, angle / sin_half.clamp_min(1e-30))
    return vec * factor


def rotation_6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """The continuous 6D representation (Zhou et al., CVPR 2019) to rotation matrices.

    The 6 numbers are the first two *columns* of the matrix before Gram-Schmidt.

    Args:
        x: ``(..., 6)``.

    Returns:
        ``(..., 3, 3)`` with columns ``b1, b2, b1 x b2``.
    """
    x = as_tensor(x, "x")
    check_shape(x, "x", (6,))
    a1, a2 = x[..., :3], x[..., 3:]
    b1 = torch.nn.functional.normalize(a1, dim=-1, eps=1e-12)
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = torch.nn.functional.normalize(b2, dim=-1, eps=1e-12)
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_rotation_6d(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` to the 6D form ``(..., 6)`` (first two columns)."""
    R = as_tensor(R, "R")
    check_shape(R, "R", (3, 3))
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def geodesic_angle(R1: torch.Tensor, R2: torch.Tensor) -> torch.Tensor:
    """The angle (radians, in ``[0, pi]``) of the rotation ``R1 @ R2^T``.

    Uses ``atan2(sin, cos)`` with ``sin`` from the skew part and ``cos`` from the trace, which is
    accurate over the whole range (``acos`` of the trace loses half the digits near 0 and pi).

    Args:
        R1: ``(..., 3, 3)``.
        R2: ``(..., 3, 3)``, broadcastable with ``R1``.

    Returns:
        ``(...)`` angles in radians.

    >>> Rz = axis_angle_to_matrix(torch.tensor([0.0, 0.0, 0.5]))
    >>> round(float(geodesic_angle(Rz, torch.eye(3))), 6)
    0.5
    """
    R1 = as_tensor(R1, "R1")
    R2 = as_tensor(R2, "R2")
    check_shape(R1, "R1", (3, 3))
    check_shape(R2, "R2", (3, 3))
    Rr = R1 @ R2.transpose(-1, -2)
    cos = (Rr[..., 0, 0] + Rr[..., 1, 1] + Rr[..., 2, 2] - 1.0) / 2.0
    skew = torch.stack(
        [
            Rr[..., 2, 1] - Rr[..., 1, 2],
            Rr[..., 0, 2] - Rr[..., 2, 0],
            Rr[..., 1, 0] - Rr[..., 0, 1],
        ],
        dim=-1,
    )
    # sqrt(sum + tiny) keeps the gradient finite at exactly zero angle
    sin = torch.sqrt((skew**2).sum(-1) + torch.finfo(Rr.dtype).tiny) / 2.0
    return torch.atan2(sin, cos)


def random_rotations(
    n: int,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """``n`` rotations drawn uniformly (Haar measure) from SO(3).

    Normalized Gaussian quaternions are uniform on S^3, hence their rotations are uniform on SO(3).

    Returns:
        ``(n, 3, 3)``.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    q = torch.randn(n, 4, generator=generator, dtype=torch.float64, device=device)
    return quaternion_to_matrix(q).to(dtype)


def is_rotation_matrix(R: torch.Tensor, atol: float = 1e-5) -> torch.Tensor:
    """``(...)`` bool: ``R^T R = I`` and ``det R = +1`` within ``atol``."""
    R = as_tensor(R, "R")
    check_shape(R, "R", (3, 3))
    eye = torch.eye(3, dtype=R.dtype, device=R.device)
    ortho = (R.transpose(-1, -2) @ R - eye).abs().amax(dim=(-1, -2)) <= atol
    return ortho & ((torch.linalg.det(R) - 1).abs() <= atol * 10)


def signed_yaw(R: torch.Tensor) -> torch.Tensor:
    """Signed rotation angle in radians, ``(...)``, of rotations ``(..., 3, 3)``.

    The magnitude is the geodesic angle; the sign is that of the axis' ``-y`` component
    (positive: a turn about the camera's up direction, ``-y`` in OpenCV, where ``y`` points
    down). Through :func:`matrix_to_axis_angle`, accurate near 0 and 180°.

    By hand: a turn by ``+theta`` about ``-y`` is ``[[cos, 0, -sin], [0, 1, 0], [sin, 0, cos]]``,
    whose axis-angle vector is ``theta * (0, -1, 0)``, so its signed yaw is ``+theta``; its
    transpose turns the other way.

    >>> R = axis_angle_to_matrix(torch.tensor([0.0, -70.0, 0.0]).deg2rad())
    >>> round(float(signed_yaw(R).rad2deg())), round(float(signed_yaw(R.T).rad2deg()))
    (70, -70)
    """
    aa = matrix_to_axis_angle(R)
    angle = aa.norm(dim=-1)
    return torch.where(aa[..., 1] <= 0, angle, -angle)


def rotation_axes(R: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` unit axes of rotations ``(..., 3, 3)``, turned to point up (``y <= 0``).

    The direction of :func:`matrix_to_axis_angle` (through the quaternion, accurate up to
    180°). Undefined at 0°. With :func:`signed_yaw` it splits a rotation into an up-pointing
    axis and a signed angle: ``axis_angle_to_matrix(rotation_axes(R) * signed_yaw(R)[..., None])``
    is ``R`` again.

    >>> R = axis_angle_to_matrix(0.5 * torch.tensor([0.48, 0.6, 0.64]))  # axis with y > 0
    >>> [round(x, 4) for x in rotation_axes(R).tolist()], round(float(signed_yaw(R)), 4)
    ([-0.48, -0.6, -0.64], -0.5)
    """
    u = torch.nn.functional.normalize(matrix_to_axis_angle(R), dim=-1, eps=1e-30)
    return torch.where(u[..., 1:2] > 0, -u, u)
