"""Plotting helpers: the drawn geometry is the camera's, and the plots accept what they promise."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from sparsepose_lite import viz  # noqa: E402
from sparsepose_lite.cameras import camera_centers, intrinsics_matrix, look_at, project  # noqa: E402
from sparsepose_lite.rotations import random_rotations  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _orbit(C=4, radius=2.0):
    ang = torch.linspace(0, 2 * torch.pi, C + 1, dtype=torch.float64)[:-1]
    eyes = torch.stack(
        [radius * torch.cos(ang), radius * torch.sin(ang), 0.5 * torch.ones_like(ang)], -1
    )
    return look_at(eyes, torch.zeros(C, 3, dtype=torch.float64))


def test_camera_axes_are_rows_and_centres_match():
    R = random_rotations(5, torch.Generator().manual_seed(0), dtype=torch.float64)
    t = torch.randn(5, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    c, axes = viz.camera_axes_world(R, t)
    np.testing.assert_allclose(c, camera_centers(R, t).numpy(), atol=1e-12)
    # a point one unit along camera axis k has camera coordinates e_k
    for k in range(3):
        x_cam = (R @ torch.from_numpy(c + axes[:, k])[..., None])[..., 0] + t
        np.testing.assert_allclose(x_cam.numpy(), np.eye(3)[k][None].repeat(5, 0), atol=1e-12)


def test_look_at_camera_points_at_target():
    R, t = _orbit()
    c, axes = viz.camera_axes_world(R, t)
    to_target = -c / np.linalg.norm(c, axis=1, keepdims=True)
    np.testing.assert_allclose(axes[:, 2], to_target, atol=1e-12)


def test_frustum_corners_project_to_image_corners():
    R, t = _orbit(3)
    H, W = 48, 64
    K = intrinsics_matrix(60.0, 55.0, 31.5, 23.5).double()
    pts = viz.frustum_points(R, t, K, (H, W), scale=0.4)
    assert pts.shape == (3, 5, 3)
    np.testing.assert_allclose(pts[:, 0], camera_centers(R, t).numpy(), atol=1e-12)
    uv, depth = project(torch.from_numpy(pts[:, 1:]), K, R, t)
    expected = np.array([[-0.5, -0.5], [W - 0.5, -0.5], [W - 0.5, H - 0.5], [-0.5, H - 0.5]])
    np.testing.assert_allclose(uv.numpy(), expected[None].repeat(3, 0), atol=1e-9)
    np.testing.assert_allclose(depth.numpy(), 0.4, atol=1e-12)


def test_frustum_without_intrinsics_top_is_minus_y():
    pts = viz.frustum_points(np.eye(3), np.zeros(3), scale=2.0)[0]
    # camera at the origin looking along +z: corners at depth 2, top edge at y < 0
    np.testing.assert_allclose(pts[1:, 2], 2.0)
    assert pts[1, 1] < 0 and pts[2, 1] < 0 and pts[3, 1] > 0 and pts[4, 1] > 0
    assert pts[1, 0] < 0 < pts[2, 0]  # top-left is left (-x) of top-right


def test_shape_errors_name_the_shape():
    with pytest.raises(ValueError, match=r"\(2, 3\)"):
        viz.frustum_points(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="image_size"):
        viz.frustum_points(np.eye(3), np.zeros(3), K=np.eye(3))
    with pytest.raises(ValueError, match="got"):
        viz.image_grid(np.zeros((2, 5, 4, 4)))


def test_set_axes_equal_gives_equal_ranges():
    fig, (ax,) = viz.subplots_3d(1)
    pts = np.array([[0.0, 0, 0], [4, 1, 0.5]])
    viz.set_axes_equal(ax, pts, margin=0.0)
    ranges = [np.ptp(lim) for lim in (ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d())]
    np.testing.assert_allclose(ranges, 4.0)
    np.testing.assert_allclose(np.mean(ax.get_ylim3d()), 0.5)


def test_plot_frustums_draws_the_frustum_lines():
    R, t = _orbit(4)
    fig, (ax,) = viz.subplots_3d(1)
    viz.plot_frustums(ax, R, t, color=["r", "g", "b", "k"], label="cams", annotate=True)
    # 8 frustum edges + 2 segments of the "up" triangle per camera
    assert len(ax.lines) == 4 * 10
    pts = viz.frustum_points(R, t)
    x, y, z = ax.lines[0].get_data_3d()
    np.testing.assert_allclose(np.stack([x, y, z], 1), pts[0, [0, 1]], atol=1e-12)
    assert [t.get_text() for t in ax.texts] == [" 0", " 1", " 2", " 3"]
    with pytest.raises(ValueError, match="one colour or 4"):
        viz.plot_frustums(ax, R, t, color=["r", "g"])


def test_plot_camera_axes_and_points():
    R, t = _orbit(2)
    c, axes = viz.camera_axes_world(R, t)
    fig, (ax,) = viz.subplots_3d(1)
    viz.plot_camera_axes(ax, c, axes, length=0.5)
    viz.plot_points(ax, np.random.default_rng(0).normal(size=(10, 3)))
    assert len(ax.texts) == 2 * 3
    with pytest.raises(ValueError, match="axes"):
        viz.plot_camera_axes(ax, c, axes[:1])


def test_centers_xy_plots_x_and_y():
    fig, ax = plt.subplots()
    c = np.array([[1.0, 2.0, 9.0], [3.0, -1.0, 9.0]])
    viz.plot_center_errors_xy(ax, c + 0.1, c, title="t")
    offsets = [coll.get_offsets() for coll in ax.collections]
    np.testing.assert_allclose(offsets[0], c[:, :2])
    np.testing.assert_allclose(offsets[1], c[:, :2] + 0.1)
    assert len(ax.lines) == 2  # one error segment per camera
    with pytest.raises(ValueError, match="different shapes"):
        viz.plot_center_errors_xy(ax, c, c[:1])


@pytest.mark.parametrize(
    "images",
    [
        torch.rand(3, 3, 8, 10, generator=torch.Generator().manual_seed(0)),
        np.random.default_rng(0).random((3, 8, 10, 3)),
        (np.random.default_rng(0).random((3, 8, 10, 3)) * 255).astype(np.uint8),
        [torch.rand(3, 8, 10) for _ in range(3)],
        np.zeros((3, 8, 10)),
    ],
)
def test_image_grid_layouts(images):
    fig, axes = viz.image_grid(images, ncols=2, titles=["a", "b", "c"])
    assert len(axes) == 3
    arr = axes[0].images[0].get_array()
    assert arr.shape[:2] == (8, 10)
    assert float(np.max(arr)) <= 1.0
    assert len(fig.axes) == 4  # 2 x 2 grid, the spare one hidden


def _screen(ax, p):
    from mpl_toolkits.mplot3d import proj3d

    ax.figure.canvas.draw()
    return np.array(proj3d.proj_transform(*p, ax.get_proj()))


def _orientation(ax):
    """Sign of the determinant of the map world axes -> (screen x, screen y, depth)."""
    o = _screen(ax, (0, 0, 0))
    return np.sign(np.linalg.det(np.stack([_screen(ax, e) - o for e in np.eye(3)])))


def test_view_camera_frame_puts_minus_y_on_top_without_mirroring():
    fig, (ax,) = viz.subplots_3d(1)
    viz.set_axes_equal(ax, np.array([[-1.0, -1, -1], [1, 1, 1]]))
    assert _screen(ax, (0, 0, 1))[1] > _screen(ax, (0, 0, -1))[1]  # default: +z on top
    default = _orientation(ax)
    viz.view_camera_frame(ax)
    assert _screen(ax, (0, -1, 0))[1] > _screen(ax, (0, 1, 0))[1]
    assert _orientation(ax) == default  # a rotation of the view, not a mirror
    ax.set_ylim(ax.get_ylim()[::-1])  # a mirror is detected
    assert _orientation(ax) == -default
