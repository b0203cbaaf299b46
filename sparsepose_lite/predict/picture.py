"""``cameras.png``: the placed cameras as frustums in 3D, each with its photo on its image plane,
and the point nearest to all their optical axes (where the object is if they look at it),
beside the photos numbered as the frustums are.

The frustums are :func:`sparsepose_lite.viz.plot_frustums`' (the small triangle marks the top of
each image); the photo is drawn on the frustum's far rectangle, whose corners are
:func:`sparsepose_lite.viz.frustum_points`'. The view is turned so that the image-up direction
of photo 0's camera points up on screen (:func:`sparsepose_lite.viz.view_camera_frame`): in the
learned methods' canonical frame the scene looks as photo 0 saw it.

Drawn on a figure of its own (no window, any matplotlib backend).
"""

from __future__ import annotations

import io

import numpy as np
import torch
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from ..cameras import DegenerateRaysError, principal_ray_intersection
from ..viz import frustum_points, plot_frustums, set_axes_equal, to_numpy, view_camera_frame
from .poses import PredictedPoses

__all__ = ["frustum_scale", "cameras_png", "TEXTURE_SIDE"]

#: The longer side, in quads, of the photo drawn on each frustum.
TEXTURE_SIDE = 24


def frustum_scale(centers: np.ndarray) -> float:
    """The depth at which to draw the image planes: half the cameras' median distance from
    their mean centre (0.3 when they all sit in one place).

    >>> frustum_scale(np.array([[0.0, 0, 0], [3.0, 0, 0]]))
    0.75
    """
    if len(centers) < 2:
        return 0.3
    spread = float(np.median(np.linalg.norm(centers - centers.mean(0), axis=1)))
    return spread / 2 if spread > 1e-9 else 0.3


def looked_at(R: np.ndarray, t: np.ndarray) -> np.ndarray | None:
    """The point ``(3,)`` nearest to every camera's optical axis (where the object is, if the
    cameras look at it), or ``None`` for fewer than 2 cameras or (nearly) parallel axes."""

    if len(R) < 2:
        return None
    try:
        return principal_ray_intersection(torch.from_numpy(R), torch.from_numpy(t)).numpy()
    except DegenerateRaysError:
        return None


def _texture(thumbnail: np.ndarray) -> np.ndarray:
    """``(h, w, 3)`` float in [0, 1]: the thumbnail at most :data:`TEXTURE_SIDE` on a side."""
    im = Image.fromarray(thumbnail)
    im.thumbnail((TEXTURE_SIDE, TEXTURE_SIDE), Image.Resampling.BILINEAR)
    return np.asarray(im, dtype=np.float64) / 255.0


def _draw_photo(ax, corners: np.ndarray, thumbnail: np.ndarray) -> None:
    """Draw ``thumbnail`` on the quadrilateral ``corners (4, 3)`` (top-left, top-right,
    bottom-right, bottom-left)."""
    tex = _texture(thumbnail)
    h, w = tex.shape[:2]
    tl, tr, br, bl = corners
    a = np.linspace(0, 1, w + 1)[None, :, None]  # along the width
    b = np.linspace(0, 1, h + 1)[:, None, None]  # down the height
    grid = (1 - b) * ((1 - a) * tl + a * tr) + b * ((1 - a) * bl + a * br)  # (h+1, w+1, 3)
    colors = np.ones((h + 1, w + 1, 4))
    colors[:h, :w, :3] = tex  # plot_surface colours each quad by its top-left vertex
    x, y, z = grid[..., 0], grid[..., 1], grid[..., 2]
    ax.plot_surface(
        x,
        y,
        z,
        facecolors=colors,
        rstride=1,
        cstride=1,
        shade=False,
        linewidth=0,
        antialiased=False,
    )


def cameras_png(poses: PredictedPoses, dpi: int = 80) -> bytes:
    """The picture (see the module docstring) as PNG bytes."""

    C = len(poses.cameras)
    ncols = 4 if C > 4 else 2
    nrows = -(-C // ncols)
    fig = Figure(figsize=(5.0 + 1.3 * ncols, max(5.0, 1.3 * nrows)), dpi=dpi)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(max(nrows, 1), 1 + ncols, width_ratios=[5.0] + [1.3] * ncols)
    ax = fig.add_subplot(grid[:, 0], projection="3d")
    placed = [i for i, c in enumerate(poses.cameras) if c.registered]
    colors = colormaps["tab10"].colors
    R = to_numpy(poses.R)
    t = to_numpy(poses.t)
    scale = frustum_scale(-np.einsum("cji,cj->ci", R[placed], t[placed]))
    points = []
    for i in placed:
        c = poses.cameras[i]
        pts = frustum_points(R[i], t[i], to_numpy(c.K), c.size, scale)[0]
        plot_frustums(ax, R[i], t[i], to_numpy(c.K), c.size, scale, color=colors[i % 10])
        ax.text(*pts[0], f" {i}", color=colors[i % 10], fontsize=9)
        if poses.thumbnails:
            _draw_photo(ax, pts[1:], poses.thumbnails[i])
        points.append(pts)
    target = looked_at(R[placed], t[placed])
    if target is not None:
        ax.scatter(*target[:, None], color="k", marker="x", s=40)
        points.append(target[None])
    if points:
        set_axes_equal(ax, np.concatenate(points))
    view_camera_frame(ax)
    title = f"{poses.method}: {len(placed)} of {C} photos placed"
    if target is not None:
        title += "\nx: the point nearest to their optical axes"
    ax.set_title(title, fontsize=10)
    for i, c in enumerate(poses.cameras):
        sub = fig.add_subplot(grid[i // ncols, 1 + i % ncols])
        sub.set_axis_off()
        if poses.thumbnails:
            sub.imshow(poses.thumbnails[i], interpolation="nearest")
        label = f"{i}: {c.file.name}" + ("" if c.registered else " (not placed)")
        sub.set_title(label, fontsize=7, color=colors[i % 10] if c.registered else "0.4")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()
