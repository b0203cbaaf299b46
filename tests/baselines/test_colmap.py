import pytest
import torch

pycolmap = pytest.importorskip("pycolmap")

import scenes  # noqa: E402

from sparsepose_lite.baselines import PoseProblem, get_method  # noqa: E402
from sparsepose_lite.baselines.colmap import dense_control, run_colmap  # noqa: E402
from sparsepose_lite.metrics import camera_metrics, pairwise_rotation_errors  # noqa: E402


def test_recovers_an_easy_problem_with_the_intrinsics_held_fixed(corner5):
    p = corner5
    out = get_method("colmap", num_threads=2)(PoseProblem(p["images"], p["K"], seed=0))
    assert out.registered.all(), out.info
    assert out.info["intrinsics_moved_px"] < 1e-6  # PINHOLE params fixed, +0.5 converted both ways
    err, _ = pairwise_rotation_errors(out.R, p["R"], out.registered)
    assert float(err.max()) < 1.0, err
    m = camera_metrics(out.R, out.t, p["R"], p["t"], out.registered)
    assert m == {k: 1.0 for k in m}


def test_per_image_intrinsics_and_unregistered_images():
    # two fields of view: one PINHOLE camera per image; a blank image cannot be registered
    R, t = scenes.corner_cameras(4, 24.0, seed=1)
    wide = scenes.render_corner(R[:2], t[:2], 384, fov_deg=60.0)
    narrow = scenes.render_corner(R[2:], t[2:], 384, fov_deg=50.0)
    images = torch.cat([wide["images"], narrow["images"], torch.full((1, 3, 384, 384), 0.5)])
    K = torch.cat([wide["K"], narrow["K"], wide["K"][:1]])
    Rr, tr, reg, info = run_colmap(images, K, seed=0, num_threads=2)
    assert reg.tolist() == [True, True, True, True, False], info
    assert info["intrinsics_moved_px"] < 1e-6
    err, _ = pairwise_rotation_errors(Rr[:4], R, reg[:4])
    assert float(err.max()) < 1.0
    assert torch.equal(Rr[4], torch.eye(3, dtype=torch.float64)) and not tr[4].any()


class _CornerSequence:
    """The corner as a world-like sequence, for :func:`dense_control`."""

    def __init__(self, category, seed, n_frames, image_size):
        self.R, self.t = scenes.corner_cameras(n_frames, 40.0, seed=seed, shuffle=False)  # a video
        self.size = image_size
        out = scenes.render_corner(self.R[:1], self.t[:1], image_size)
        self.orbit = type(
            "Orbit", (), {"K": out["K"].expand(n_frames, 3, 3), "R": self.R, "t": self.t}
        )

    def render(self, frames):
        return {"rgb": scenes.render_corner(self.R[frames], self.t[frames], self.size)["images"]}


def test_dense_control_on_an_easy_sequence():
    out = dense_control(
        "corner", seed=0, n_frames=6, image_size=384, make_sequence=_CornerSequence, num_threads=2
    )
    assert out["registered"] == 1.0 and out["rra@15"] == 1.0
    assert abs(out["arc_degrees"] - 40.0) < 0.5


@pytest.mark.slow  # about 25 s on two idle cores (render 50 frames at 512 px, then COLMAP)
def test_dense_control_on_the_world_meets_its_target():
    from sparsepose_lite.world import TEST_CATEGORIES

    out = dense_control(TEST_CATEGORIES[0], seed=0, n_frames=50, image_size=512)
    assert out["registered"] >= 0.9 and out["rra@15"] >= 0.9, out
