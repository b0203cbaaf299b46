"""Plotting helpers: cameras in 3D (frustums, axes), camera centres seen from above, image grids.

matplotlib only, used by the notebooks and the ``figures`` command. Every function takes torch
tensors or numpy arrays and draws OpenCV world-to-camera poses (``x_cam = R @ x_world + t``,
camera +x right, +y down, +z forward; ``docs/conventions.md``, "Cameras"). The geometry is
computed by small pure functions (:func:`camera_axes_world`, :func:`frustum_points`) that the
plotting functions call, so what is drawn can be tested without looking at a picture.

Figures default to ``dpi=80`` so that notebooks with committed outputs stay small.

>>> import torch
>>> from sparsepose_lite.cameras import look_at
>>> R, t = look_at(torch.tensor([[2.0, 0, 0]]), torch.zeros(1, 3))
>>> frustum_points(R, t, scale=1.0).shape  # apex + 4 image corners, per camera
(1, 5, 3)
>>> frustum_points(R, t, scale=1.0)[0, 0].round(6) + 0.0  # the apex is the camera centre
array([2., 0., 0.])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

__all__ = [
    "AXIS_COLORS",
    "to_numpy",
    "camera_axes_world",
    "frustum_points",
    "subplots_3d",
    "set_axes_equal",
    "view_camera_frame",
    "plot_camera_axes",
    "plot_frustums",
    "plot_points",
    "plot_centers_xy",
    "plot_center_errors_xy",
    "image_grid",
]

#: The usual colours of a frame's x, y, z axes (red, green, blue).
AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")
_DPI = 80


def to_numpy(x: Any) -> np.ndarray:
    """A float64 numpy copy of a torch tensor (any device, with or without grad) or array."""
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.array(x, dtype=np.float64)


def _check_poses(R: Any, t: Any) -> tuple[np.ndarray, np.ndarray]:
    R, t = to_numpy(R), to_numpy(t)
    if R.shape == (3, 3):
        R, t = R[None], t.reshape(1, -1)
    if R.ndim != 3 or R.shape[-2:] != (3, 3):
        raise ValueError(f"R: expected shape (C, 3, 3), got {R.shape}")
    if t.shape != (R.shape[0], 3):
        raise ValueError(f"t: expected shape ({R.shape[0]}, 3), got {t.shape}")
    return R, t


def camera_axes_world(R: Any, t: Any) -> tuple[np.ndarray, np.ndarray]:
    """Camera centres and the camera's x, y, z axes in world coordinates.

    For a world-to-camera rotation ``R`` the camera's axes, written in the world frame, are the
    *rows* of ``R``, and the centre is ``-R^T t``.

    Args:
        R: ``(C, 3, 3)`` (or ``(3, 3)``) world-to-camera rotations.
        t: ``(C, 3)`` (or ``(3,)``) translations.

    Returns:
        ``centers (C, 3)`` and ``axes (C, 3, 3)`` where ``axes[i, k]`` is the unit direction of
        camera ``i``'s axis ``k`` (x right, y down, z forward) in world coordinates.

    >>> c, ax = camera_axes_world(np.eye(3), np.array([0.0, 0.0, 2.0]))
    >>> c + 0.0, ax[0, 2]  # at z = -2, looking along +z
    (array([[ 0.,  0., -2.]]), array([0., 0., 1.]))
    """
    R, t = _check_poses(R, t)
    centers = -np.einsum("cji,cj->ci", R, t)
    return centers, R.copy()


def frustum_points(
    R: Any,
    t: Any,
    K: Any | None = None,
    image_size: tuple[int, int] | None = None,
    scale: float = 0.3,
) -> np.ndarray:
    """The apex and the four image corners of each camera's view frustum, in world coordinates.

    The corners are the outer edges of the image (pixel-edge coordinates ``-0.5`` and
    ``W - 0.5``, OpenCV's pixel centres at integers) back-projected to camera depth ``scale``.
    Without ``K``, a camera with a 53-degree field of view and a square image is drawn.

    Args:
        R: ``(C, 3, 3)`` world-to-camera rotations.
        t: ``(C, 3)`` translations.
        K: optional ``(C, 3, 3)`` or ``(3, 3)`` intrinsics in pixels; needs ``image_size``.
        image_size: ``(H, W)`` in pixels.
        scale: the depth (camera z) of the drawn image plane, in world units.

    Returns:
        ``(C, 5, 3)``: the apex (camera centre), then the corners top-left, top-right,
        bottom-right, bottom-left (image "top" is camera ``-y``).
    """
    R, t = _check_poses(R, t)
    C = R.shape[0]
    if K is None:
        xy = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
        rays = np.concatenate([xy, np.ones((4, 1))], axis=1)[None].repeat(C, 0)  # (C, 4, 3)
    else:
        if image_size is None:
            raise ValueError("frustum_points: K needs image_size (H, W)")
        K = to_numpy(K)
        if K.shape[-2:] != (3, 3):
            raise ValueError(f"K: expected shape (C, 3, 3) or (3, 3), got {K.shape}")
        K = np.broadcast_to(K, (C, 3, 3))
        H, W = image_size
        uv = np.array([[-0.5, -0.5], [W - 0.5, -0.5], [W - 0.5, H - 0.5], [-0.5, H - 0.5]])
        pix = np.concatenate([uv, np.ones((4, 1))], axis=1)  # (4, 3)
        rays = np.einsum("cij,pj->cpi", np.linalg.inv(K), pix)
        rays = rays / rays[..., 2:3]
    corners_cam = rays * scale  # (C, 4, 3) camera frame, depth = scale
    # x_world = R^T (x_cam - t)
    corners = np.einsum("cji,cpj->cpi", R, corners_cam - t[:, None, :])
    centers, _ = camera_axes_world(R, t)
    return np.concatenate([centers[:, None, :], corners], axis=1)


def subplots_3d(ncols: int = 1, size: float = 3.2, dpi: int = _DPI, **fig_kw):
    """A figure with ``ncols`` 3D axes side by side.

    Returns:
        ``(fig, axes)`` with ``axes`` a list of ``ncols`` 3D axes.
    """
    fig = plt.figure(figsize=(size * ncols, size), dpi=dpi, **fig_kw)
    axes = [fig.add_subplot(1, ncols, i + 1, projection="3d") for i in range(ncols)]
    return fig, axes


def set_axes_equal(ax, points: Any | None = None, margin: float = 0.05) -> None:
    """Give a 3D axes equal scale on x, y and z (matplotlib's 3D default stretches them).

    Args:
        ax: a 3D axes.
        points: optional ``(N, 3)`` points that must be in view; by default the current limits.
        margin: extra room, as a fraction of the largest extent.
    """
    if points is None:
        lims = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
    else:
        p = to_numpy(points).reshape(-1, 3)
        lims = np.stack([p.min(0), p.max(0)], axis=1)
    mid = lims.mean(1)
    half = (lims[:, 1] - lims[:, 0]).max() / 2 * (1 + margin)
    half = half if half > 0 else 1.0
    ax.set_xlim3d(mid[0] - half, mid[0] + half)
    ax.set_ylim3d(mid[1] - half, mid[1] + half)
    ax.set_zlim3d(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def view_camera_frame(ax, elev: float = -30.0, azim: float = -120.0) -> None:
    """Orient a 3D view for points written in an OpenCV camera frame: image-up (-y) on top.

    The canonical frame is camera 0's frame, whose +y points *down*; matplotlib's default view
    puts +z on top. This turns the view (a rotation, never a mirror: handedness is kept) so that
    -y points up on screen and the scene looks as camera 0 saw it, upright.

    Args:
        ax: a 3D axes.
        elev, azim: matplotlib's view angles, about the vertical (y) axis.
    """
    ax.view_init(elev=elev, azim=azim, roll=180, vertical_axis="y")


def plot_camera_axes(
    ax,
    centers: Any,
    axes: Any,
    length: float = 0.3,
    labels: Sequence[str] | None = ("x", "y", "z"),
    colors: Sequence[str] = AXIS_COLORS,
    linewidth: float = 2.0,
) -> None:
    """Draw each camera's three axes as arrows from its centre.

    The axes can be those of any convention (OpenCV, PyTorch3D, OpenGL): pass the directions
    the convention gives, in world coordinates.

    Args:
        ax: a 3D axes.
        centers: ``(C, 3)`` camera centres.
        axes: ``(C, 3, 3)``, ``axes[i, k]`` the direction of camera ``i``'s axis ``k``.
        length: arrow length in world units.
        labels: text drawn at the arrow tips (None: no text).
        colors: one colour per axis.
    """
    c = to_numpy(centers).reshape(-1, 3)
    a = to_numpy(axes).reshape(-1, 3, 3)
    if a.shape[0] != c.shape[0]:
        raise ValueError(f"axes: expected shape ({c.shape[0]}, 3, 3), got {a.shape}")
    for k in range(3):
        d = a[:, k] * length
        ax.quiver(
            c[:, 0],
            c[:, 1],
            c[:, 2],
            d[:, 0],
            d[:, 1],
            d[:, 2],
            color=colors[k],
            linewidth=linewidth,
            arrow_length_ratio=0.25,
        )
        if labels is not None:
            for ci, di in zip(c, d, strict=True):
                tip = ci + 1.25 * di
                ax.text(tip[0], tip[1], tip[2], labels[k], color=colors[k], fontsize=8)


def _colors(color: Any, n: int) -> list:
    if isinstance(color, str) or (
        isinstance(color, tuple)
        and len(color) in (3, 4)
        and all(isinstance(v, (int, float)) for v in color)
    ):
        return [color] * n
    color = list(color)
    if len(color) != n:
        raise ValueError(f"color: expected one colour or {n}, got {len(color)}")
    return color


def plot_frustums(
    ax,
    R: Any,
    t: Any,
    K: Any | None = None,
    image_size: tuple[int, int] | None = None,
    scale: float = 0.3,
    color: Any = "k",
    label: str | None = None,
    annotate: bool = False,
    linewidth: float = 1.0,
) -> None:
    """Draw OpenCV cameras as view frustums, with a small triangle on the image's top edge.

    The triangle shows which way is "up" in the image (camera ``-y``), so a camera that is
    rolled, or flipped by a wrong convention, is visible at a glance.

    Args:
        ax: a 3D axes.
        R: ``(C, 3, 3)`` world-to-camera rotations; t: ``(C, 3)``.
        K, image_size, scale: see :func:`frustum_points`.
        color: one colour, or one per camera.
        label: legend label (given to the first camera only).
        annotate: write each camera's index at its centre.
    """
    pts = frustum_points(R, t, K, image_size, scale)
    cols = _colors(color, pts.shape[0])
    for i, (p, col) in enumerate(zip(pts, cols, strict=True)):
        apex, tl, tr, br, bl = p
        segs = [
            (apex, tl),
            (apex, tr),
            (apex, br),
            (apex, bl),
            (tl, tr),
            (tr, br),
            (br, bl),
            (bl, tl),
        ]
        # the "up" triangle: above the top edge, pointing away from the image centre
        top_mid = (tl + tr) / 2
        up = top_mid - (tl + tr + br + bl) / 4
        tip = top_mid + 0.6 * up
        segs += [(tl * 0.7 + tr * 0.3, tip), (tip, tl * 0.3 + tr * 0.7)]
        for k, (a, b) in enumerate(segs):
            ax.plot(
                *np.stack([a, b], 1),
                color=col,
                linewidth=linewidth,
                label=label if (i == 0 and k == 0) else None,
            )
        if annotate:
            ax.text(apex[0], apex[1], apex[2], f" {i}", color=col, fontsize=8)


def plot_points(ax, points: Any, color: Any = "0.5", size: float = 2.0, **kw) -> None:
    """Scatter ``(N, 3)`` world points (a scene, an object's surface) into a 3D axes."""
    p = to_numpy(points).reshape(-1, 3)
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=color, s=size, depthshade=False, **kw)


def plot_centers_xy(
    ax,
    centers: Any,
    color: Any = "tab:blue",
    label: str | None = None,
    marker: str = "o",
    annotate: bool = True,
    connect: bool = False,
    size: float = 20.0,
) -> None:
    """Camera centres seen from above: their x and y world coordinates (the orbit's plane).

    Args:
        ax: a 2D axes.
        centers: ``(C, 3)`` camera centres (use :func:`sparsepose_lite.cameras.camera_centers`).
        color, label, marker: passed to ``scatter``; size: marker area (points^2).
        annotate: write each camera's index beside it.
        connect: join the centres in order (a trajectory).
    """
    c = to_numpy(centers).reshape(-1, 3)
    if connect:
        ax.plot(c[:, 0], c[:, 1], color=color, linewidth=0.8, alpha=0.6)
    ax.scatter(c[:, 0], c[:, 1], color=color, marker=marker, label=label, zorder=3, s=size)
    if annotate:
        for i, p in enumerate(c):
            ax.annotate(
                str(i), p[:2], textcoords="offset points", xytext=(4, 4), fontsize=8, color=color
            )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def plot_center_errors_xy(ax, centers_pred: Any, centers_gt: Any, title: str | None = None) -> None:
    """Predicted (filled) and ground-truth (hollow) centres from above, each pair joined.

    Align the prediction to the ground truth first (for instance with
    :func:`sparsepose_lite.alignment.umeyama`), as the camera-centre metric does.
    """
    p = to_numpy(centers_pred).reshape(-1, 3)
    g = to_numpy(centers_gt).reshape(-1, 3)
    if p.shape != g.shape:
        raise ValueError(f"centers_pred {p.shape} and centers_gt {g.shape}: different shapes")
    for a, b in zip(p, g, strict=True):
        ax.plot([a[0], b[0]], [a[1], b[1]], color="tab:red", linewidth=1.0)
    ax.scatter(
        g[:, 0], g[:, 1], facecolors="none", edgecolors="k", s=50, label="ground truth", zorder=3
    )
    plot_centers_xy(ax, p, color="tab:orange", label="predicted", annotate=False)
    for i, q in enumerate(g):
        ax.annotate(str(i), q[:2], textcoords="offset points", xytext=(5, 5), fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)


def image_grid(
    images: Any,
    ncols: int | None = None,
    titles: Sequence[str] | None = None,
    size: float = 1.6,
    dpi: int = _DPI,
):
    """Show images in a grid without ticks.

    Args:
        images: ``(N, 3, H, W)`` or ``(N, H, W, 3)`` (or ``(N, H, W)`` grey), float in ``[0, 1]``
            or uint8; a tensor, an array or a list of ``(3, H, W)`` / ``(H, W, 3)`` images.
        ncols: images per row (default: all in one row, at most 8).
        titles: one per image.
        size: inches per image.

    Returns:
        ``(fig, axes)``, ``axes`` a flat list of length ``N``.
    """
    if isinstance(images, (list, tuple)):
        images = [to_numpy(im) for im in images]
        if len({im.shape for im in images}) > 1:
            raise ValueError("image_grid: images in a list must all have the same shape")
        imgs = np.stack(images)
    else:
        raw = images.detach().cpu().numpy() if hasattr(images, "detach") else np.asarray(images)
        imgs = raw.astype(np.float64) / 255.0 if raw.dtype == np.uint8 else to_numpy(raw)
    if imgs.ndim == 4 and imgs.shape[1] in (1, 3) and imgs.shape[-1] not in (1, 3):
        imgs = imgs.transpose(0, 2, 3, 1)  # NCHW -> NHWC
    if imgs.ndim == 4 and imgs.shape[-1] == 1:
        imgs = imgs[..., 0]
    if imgs.ndim not in (3, 4) or (imgs.ndim == 4 and imgs.shape[-1] != 3):
        raise ValueError(
            f"images: expected shape (N, 3, H, W), (N, H, W, 3) or (N, H, W), got {imgs.shape}"
        )
    n = imgs.shape[0]
    if n == 0:
        raise ValueError("image_grid: no images")
    if titles is not None and len(titles) != n:
        raise ValueError(f"titles: expected {n}, got {len(titles)}")
    ncols = min(n, 8) if ncols is None else max(1, min(ncols, n))
    nrows = -(-n // ncols)
    h, w = imgs.shape[1:3]
    fig, axs = plt.subplots(
        nrows,
        ncols,
        figsize=(size * ncols, size * nrows * h / w + 0.3 * (titles is not None)),
        dpi=dpi,
        squeeze=False,
    )
    flat = list(axs.ravel())
    for i, ax in enumerate(flat):
        ax.set_axis_off()
        if i < n:
            ax.imshow(
                np.clip(imgs[i], 0, 1),
                cmap="gray" if imgs.ndim == 3 else None,
                vmin=0,
                vmax=1,
                interpolation="nearest",  # the pixels as they are (and small PNGs)
            )
            if titles is not None:
                ax.set_title(titles[i], fontsize=8)
    fig.tight_layout(pad=0.2)
    return fig, flat[:n]
