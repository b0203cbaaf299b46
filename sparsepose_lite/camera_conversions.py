"""Camera conventions other than the package's own, converted here and nowhere else.

The package's convention is OpenCV's (:mod:`sparsepose_lite.cameras`, and
``docs/conventions.md``, sections "Cameras" and "Pixel grid"): world-to-camera, column vectors,
``x_cam = R @ x_world + t``, pixel ``u ~ K @ x_cam``, +x right, +y down, +z forward, the centre
of the top-left pixel at ``(0, 0)``. Each function below maps to or from one other convention:

==========================  ===================================================================
PyTorch3D / CO3D            row vectors ``X_cam = X_world @ R + T``; camera +X left, +Y up, +Z
                            forward; focal length and principal point in NDC, either
                            ``ndc_isotropic`` (the shorter image side spans [-1, 1]) or
                            ``ndc_norm_image_bounds`` (each side spans [-1, 1]).
COLMAP                      world-to-camera ``qvec (w, x, y, z)``, ``tvec``, OpenCV axes; pixel
                            centre of the top-left pixel at ``(0.5, 0.5)``.
OpenGL / NeRF (nerfstudio)  camera-to-world 4x4; camera +x right, +y up, +z backward.
==========================  ===================================================================

Every function is batched over leading dimensions. Each is also importable from
:mod:`sparsepose_lite.cameras`.
"""

from __future__ import annotations

import torch

from ._checks import as_tensor, check_finite, check_pose, check_shape
from .intrinsics import intrinsics_matrix
from .rotations import matrix_to_quaternion, quaternion_to_matrix

__all__ = [
    "opencv_from_pytorch3d",
    "pytorch3d_from_opencv",
    "colmap_from_opencv",
    "opencv_from_colmap",
    "opengl_c2w_from_opencv",
    "opencv_from_opengl_c2w",
]

# OpenCV camera axes = FLIP_XY @ PyTorch3D camera axes (x and y flipped, z kept).
_FLIP_XY = (-1.0, -1.0, 1.0)


def _ndc_grid(
    image_size, intrinsics_format: str, like: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """PyTorch3D's NDC on OpenCV's pixel grid: ``u = centre - x_ndc * scale`` along x and y.

    Returns ``(scale, centre)``, each ``(..., 2)`` along (x, y): pixels per NDC unit, and the
    image centre ``((W - 1) / 2, (H - 1) / 2)`` (where NDC 0 is) in pixel-centre coordinates.
    """
    size = as_tensor(image_size, "image_size", dtype=like.dtype).to(like.device)
    check_shape(size, "image_size", (2,))
    if (size <= 0).any():
        raise ValueError(f"image_size must be positive (H, W), got {size.tolist()}")
    wh = size.flip(-1)
    if intrinsics_format == "ndc_isotropic":
        scale = (wh.min(dim=-1, keepdim=True).values / 2.0).expand_as(wh)
    elif intrinsics_format == "ndc_norm_image_bounds":
        scale = wh / 2.0
    else:
        raise ValueError(
            f"unknown intrinsics_format {intrinsics_format!r}; "
            "expected 'ndc_isotropic' or 'ndc_norm_image_bounds'"
        )
    return scale, (wh - 1.0) / 2.0


def opencv_from_pytorch3d(
    R: torch.Tensor,
    T: torch.Tensor,
    focal_length: torch.Tensor,
    principal_point: torch.Tensor,
    image_size,
    intrinsics_format: str = "ndc_isotropic",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """PyTorch3D / CO3D cameras to OpenCV ``(K, R, t)``.

    PyTorch3D maps row vectors ``X_cam = X_world @ R + T`` into a camera with +X left, +Y up;
    OpenCV's +x right, +y down is the same camera with x and y flipped. So ``R_cv = F R^T`` and
    ``t_cv = F T`` with ``F = diag(-1, -1, 1)``.

    Intrinsics: ``f_px = f_ndc * s`` and ``c = (W - 1) / 2 - p_ndc * s`` (``(H - 1) / 2`` for y),
    where ``s`` is half the shorter side in pixels (``ndc_isotropic``) or half of each side
    (``ndc_norm_image_bounds``). PyTorch3D's NDC puts the image's outer edges (not its outer
    pixel centres) at +-1 along the shorter side (or along each side), so NDC 0 is the image's
    centre, which on this package's grid (top-left pixel centre at ``(0, 0)``) is
    ``((W - 1) / 2, (H - 1) / 2)``. (PyTorch3D's own ``opencv_from_cameras_projection`` uses
    ``W / 2``: its OpenCV pixels start at the image's corner, half a pixel from this grid.)

    Example: ``R = I``, ``T = (0, 0, 5)``, ``f_ndc = 2``, ``p_ndc = (0.1, -0.2)``, an image of
    ``H x W = 100 x 200``, ``ndc_isotropic``: ``s = 50``, so ``fx = fy = 100``,
    ``cx = 99.5 - 0.1 * 50 = 94.5``, ``cy = 49.5 + 0.2 * 50 = 59.5``.

    >>> K, R, t = opencv_from_pytorch3d(torch.eye(3), torch.tensor([0.0, 0.0, 5.0]),
    ...                                 torch.tensor([2.0, 2.0]), torch.tensor([0.1, -0.2]),
    ...                                 (100, 200))  # fmt: skip
    >>> K
    tensor([[100.0000,   0.0000,  94.5000],
            [  0.0000, 100.0000,  59.5000],
            [  0.0000,   0.0000,   1.0000]])

    Args:
        R: ``(..., 3, 3)`` PyTorch3D rotations.
        T: ``(..., 3)`` PyTorch3D translations.
        focal_length: ``(..., 2)`` NDC focal lengths (a ``(...,)`` or ``(..., 1)`` scalar is
            broadcast to both axes).
        principal_point: ``(..., 2)`` NDC principal point.
        image_size: ``(..., 2)`` as ``(H, W)`` in pixels.
        intrinsics_format: ``"ndc_isotropic"`` (CO3D v2) or ``"ndc_norm_image_bounds"`` (v1).

    Returns:
        ``K (..., 3, 3)``, ``R (..., 3, 3)``, ``t (..., 3)``, OpenCV world-to-camera.
    """
    R, T = check_pose(R, T)
    check_finite(R, "R")
    check_finite(T, "T")
    f = as_tensor(focal_length, "focal_length", dtype=R.dtype)
    if f.dim() == 0 or f.shape[-1] != 2:
        f = f[..., None] if (f.dim() == 0 or f.shape[-1] != 1) else f
        f = f.expand(*f.shape[:-1], 2)
    p = as_tensor(principal_point, "principal_point", dtype=R.dtype)
    check_shape(p, "principal_point", (2,))
    check_finite(f, "focal_length")
    check_finite(p, "principal_point")
    if (f <= 0).any():
        raise ValueError(f"focal_length must be positive, got {f.tolist()}")
    scale, centre = _ndc_grid(image_size, intrinsics_format, R)
    f_px = f * scale
    p_px = centre - p * scale
    K = intrinsics_matrix(f_px[..., 0], f_px[..., 1], p_px[..., 0], p_px[..., 1])
    flip = torch.tensor(_FLIP_XY, dtype=R.dtype, device=R.device)
    R_cv = flip[:, None] * R.transpose(-1, -2)
    t_cv = flip * T
    return K, R_cv, t_cv


def pytorch3d_from_opencv(
    K: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    image_size,
    intrinsics_format: str = "ndc_isotropic",
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """OpenCV ``(K, R, t)`` to PyTorch3D / CO3D ``(R, T, focal_length, principal_point)``.

    The exact inverse of :func:`opencv_from_pytorch3d` (see there):
    ``f_ndc = f_px / s`` and ``p_ndc = ((W - 1) / 2 - c) / s``. Skew in ``K`` must be zero.

    Example: the centre of a ``64 x 80`` image (``H x W``), ``(39.5, 31.5)``, is NDC 0, and
    ``fx = 64`` is ``f_ndc = 64 / 32 = 2`` (``ndc_isotropic``, ``s`` = half the shorter side):

    >>> K = torch.tensor([[64.0, 0.0, 39.5], [0.0, 64.0, 31.5], [0.0, 0.0, 1.0]])
    >>> _, _, focal, pp = pytorch3d_from_opencv(K, torch.eye(3), torch.zeros(3), (64, 80))
    >>> focal, pp
    (tensor([2., 2.]), tensor([0., 0.]))

    Returns:
        ``R (..., 3, 3)``, ``T (..., 3)``, ``focal_length (..., 2)``, ``principal_point (..., 2)``
        (NDC, in ``intrinsics_format``).
    """
    R, t = check_pose(R, t)
    K = as_tensor(K, "K", dtype=R.dtype)
    check_shape(K, "K", (3, 3))
    check_finite(K, "K")
    if (K[..., 0, 1].abs() > 1e-9).any():
        raise ValueError("K has non-zero skew, which PyTorch3D's cameras cannot represent")
    fx, fy = K[..., 0, 0], K[..., 1, 1]
    if (fx <= 0).any() or (fy <= 0).any():
        raise ValueError("K: focal lengths must be positive")
    scale, centre = _ndc_grid(image_size, intrinsics_format, R)
    f_px = torch.stack([fx, fy], -1)
    p_px = torch.stack([K[..., 0, 2], K[..., 1, 2]], -1)
    focal = f_px / scale
    pp = (centre - p_px) / scale
    flip = torch.tensor(_FLIP_XY, dtype=R.dtype, device=R.device)
    R_p3d = (flip[:, None] * R).transpose(-1, -2)
    T_p3d = flip * t
    return R_p3d, T_p3d, focal, pp


def colmap_from_opencv(
    K: torch.Tensor, R: torch.Tensor, t: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """OpenCV ``(K, R, t)`` to COLMAP ``qvec (w, x, y, z)``, ``tvec`` and PINHOLE params.

    COLMAP stores the same world-to-camera transform (OpenCV axes) as a quaternion; its pixel
    grid puts the centre of the top-left pixel at ``(0.5, 0.5)``, so ``c_colmap = c_cv + 0.5``.

    Returns:
        ``qvec (..., 4)`` (w >= 0), ``tvec (..., 3)``, ``params (..., 4)`` = ``fx, fy, cx, cy``.
    """
    R, t = check_pose(R, t)
    K = as_tensor(K, "K", dtype=R.dtype)
    check_shape(K, "K", (3, 3))
    params = torch.stack([K[..., 0, 0], K[..., 1, 1], K[..., 0, 2] + 0.5, K[..., 1, 2] + 0.5], -1)
    return matrix_to_quaternion(R), t.clone(), params


def opencv_from_colmap(
    qvec: torch.Tensor, tvec: torch.Tensor, params: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """COLMAP ``qvec (w, x, y, z)``, ``tvec``, PINHOLE ``params (fx, fy, cx, cy)`` to OpenCV
    ``(K, R, t)``.

    ``SIMPLE_PINHOLE`` params ``(f, cx, cy)`` are accepted too.
    """
    qvec = as_tensor(qvec, "qvec")
    tvec = as_tensor(tvec, "tvec", dtype=qvec.dtype)
    params = as_tensor(params, "params", dtype=qvec.dtype)
    check_shape(tvec, "tvec", (3,))
    if params.shape[-1] == 3:
        params = torch.stack([params[..., 0], params[..., 0], params[..., 1], params[..., 2]], -1)
    check_shape(params, "params (fx, fy, cx, cy)", (4,))
    K = intrinsics_matrix(
        params[..., 0], params[..., 1], params[..., 2] - 0.5, params[..., 3] - 0.5
    )
    return K, quaternion_to_matrix(qvec), tvec.clone()


_GL_FROM_CV = (1.0, -1.0, -1.0)  # camera axes: OpenGL = diag(1, -1, -1) OpenCV


def opengl_c2w_from_opencv(R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """OpenCV world-to-camera ``(R, t)`` to an OpenGL / NeRF camera-to-world matrix ``(..., 4, 4)``.

    This is nerfstudio's ``transforms.json`` ``transform_matrix`` (camera +x right, +y up, looking
    along -z): columns 0-2 are the camera axes in world coordinates, column 3 the centre.
    """
    R, t = check_pose(R, t)
    flip = torch.tensor(_GL_FROM_CV, dtype=R.dtype, device=R.device)
    c2w = torch.zeros(*R.shape[:-2], 4, 4, dtype=R.dtype, device=R.device)
    Rt = R.transpose(-1, -2)
    c2w[..., :3, :3] = Rt * flip  # flip columns y and z
    c2w[..., :3, 3] = -(Rt @ t[..., None])[..., 0]  # the camera centre, -R^T t
    c2w[..., 3, 3] = 1.0
    return c2w


def opencv_from_opengl_c2w(c2w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """OpenGL / NeRF camera-to-world ``(..., 4, 4)`` (or ``(..., 3, 4)``) to OpenCV ``(R, t)``."""
    c2w = as_tensor(c2w, "c2w")
    check_shape(c2w, "c2w", (-1, 4))
    if c2w.shape[-2] not in (3, 4):
        raise ValueError(f"c2w: expected shape (..., 4, 4) or (..., 3, 4), got {tuple(c2w.shape)}")
    flip = torch.tensor(_GL_FROM_CV, dtype=c2w.dtype, device=c2w.device)
    R = (c2w[..., :3, :3] * flip).transpose(-1, -2)
    t = -(R @ c2w[..., :3, 3:4])[..., 0]
    return R, t
