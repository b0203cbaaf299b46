"""The novel-view harness: the renderer's rays and quadrature by hand, the fit on true poses,
pose refinement, the alignments, and the command line."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from sparsepose_lite.cameras import look_at, project
from sparsepose_lite.nvs.field import DENSITY_SHIFT, VoxelField, pixel_rays
from sparsepose_lite.nvs.fit import (
    FitSettings,
    Similarity,
    align_similarity,
    fit_field,
    render_views,
)
from sparsepose_lite.nvs.run import score_images
from sparsepose_lite.rotations import axis_angle_to_matrix, geodesic_angle

SAMPLE = "data/synthetic/sample"


def _raw(sigma: float) -> float:
    """The raw grid value whose density is ``sigma`` (inverse of softplus(raw + shift))."""
    return math.log(math.expm1(sigma)) - DENSITY_SHIFT


def test_rays_pass_through_pixel_centres():
    # docs/conventions.md's worked example: a camera at (2, 0, 0) looking at the origin, 64 x 48,
    # f = 60, principal point at the image centre (31.5, 23.5).
    R, t = look_at(torch.tensor([[2.0, 0, 0]]), torch.zeros(3))
    K = torch.tensor([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    o, d = pixel_rays(K.double(), R[0].double(), t[0].double(), (48, 64))
    assert torch.allclose(o[0], torch.tensor([2.0, 0, 0], dtype=torch.float64))
    # Pixel (u, v) = (46, 23): 14.5 px right of and 0.5 px above the centre, at depth 1.
    d_46 = d[23 * 64 + 46]
    expected = torch.tensor([-1.0, 14.5 / 60, 0.5 / 60], dtype=torch.float64)  # world axes
    assert torch.allclose(d_46, expected, atol=1e-12)
    # Every ray's point at depth 2 projects back onto its own pixel centre.
    uv, _ = project(o + 2 * d, K.double(), R[0].double(), t[0].double())
    v, u = torch.meshgrid(torch.arange(48.0), torch.arange(64.0), indexing="ij")
    assert torch.allclose(uv, torch.stack([u, v], -1).reshape(-1, 2).double(), atol=1e-9)


def test_constant_block_renders_its_opacity_and_colour():
    # A cube of side 2 * 0.5 of density 2 and colour sigmoid(0) = 0.5, seen head-on from z = -3:
    # the centre pixel's ray crosses 1.0 of it, so opacity = 1 - exp(-2) and the colour is
    # 0.5 * opacity + white * (1 - opacity).
    field = VoxelField(resolution=4, bound=0.5, samples=16)
    with torch.no_grad():
        field.density.fill_(_raw(2.0))
    K = torch.tensor([[20.0, 0, 7.0], [0, 20.0, 7.0], [0, 0, 1]])  # 15 x 15: pixel (7, 7)
    rgb, alpha = field.render_image(K, torch.eye(3), torch.tensor([0.0, 0, 3]), (15, 15))
    opacity = 1 - math.exp(-2.0)
    assert alpha[7, 7].item() == pytest.approx(opacity, abs=1e-5)
    assert rgb[:, 7, 7].tolist() == pytest.approx([1 - 0.5 * opacity] * 3, abs=1e-5)
    assert alpha[0, 0].item() == 0.0 and rgb[:, 0, 0].tolist() == [1.0, 1.0, 1.0]  # misses


def test_a_blob_is_brightest_at_its_projection():
    field = VoxelField(resolution=33, bound=1.0, samples=128)
    p = torch.tensor([0.25, -0.125, 0.0])  # on grid nodes (spacing 1/16)
    i = torch.round((p + 1) * 16).long()
    with torch.no_grad():
        field.density.fill_(-30.0)
        field.density[0, 0, i[2], i[1], i[0]] = _raw(50.0)  # grid order (D, H, W) = (z, y, x)
    R, t = look_at(torch.tensor([[0.3, -2.5, 0.8]]), torch.zeros(3))
    K = torch.tensor([[40.0, 0, 15.5], [0, 40.0, 15.5], [0, 0, 1]])
    _, alpha = field.render_image(K, R[0], t[0], (32, 32))
    uv, _ = project(p[None], K, R[0], t[0])
    v, u = divmod(int(alpha.argmax()), 32)
    assert (u, v) == tuple(torch.round(uv[0]).long().tolist())


def _scene(n: int, size: int = 24):
    """A two-coloured block rendered by a field from ``n`` cameras around it."""
    truth = VoxelField(resolution=16, bound=0.8, samples=48)
    with torch.no_grad():
        truth.density.fill_(-30.0)
        truth.density[..., 4:12, 5:11, 3:13] = _raw(30.0)
        truth.colour[:, 0, :, :, :8] = 3.0
        truth.colour[:, 2, :, :, 8:] = 3.0
    az = torch.linspace(0, 2 * math.pi, n + 1)[:-1]
    eye = torch.stack([2.5 * torch.cos(az), 2.5 * torch.sin(az), 1.0 + 0.3 * torch.sin(3 * az)], 1)
    R, t = look_at(eye, torch.zeros(3))
    f = size / (2 * math.tan(math.radians(25)))
    K = torch.tensor([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1]]).expand(n, 3, 3)
    with torch.no_grad():
        images, masks = [], []
        for k in range(n):
            rgb, a = truth.render_image(K[k], R[k].float(), t[k].float(), (size, size))
            images.append(rgb)
            masks.append(a[None])
    return torch.stack(images), torch.stack(masks), K, R.float(), t.float()


@pytest.mark.slow
def test_fit_on_true_poses_renders_held_out_views():
    images, masks, K, R, t = _scene(12)
    train, test = list(range(0, 12, 2)), list(range(1, 12, 2))
    settings = FitSettings(steps=150, rays=512, samples=32, resolutions=(12, 16), pose_lr=0)
    field, R_fit, t_fit, _ = fit_field(
        images[train], masks[train], K[train], R[train], t[train], settings
    )
    assert torch.equal(R_fit, R[train])
    psnr, ssim = score_images(
        images[test], render_views(field, K[test], R[test], t[test], (24, 24))
    )
    assert psnr > 22.0 and ssim > 0.8


@pytest.mark.slow
def test_pose_refinement_reduces_an_injected_error():
    # Each camera but camera 0 turned by 5 degrees about its own centre (a shift of about 2 px
    # at 24 x 24); the error is the mean pixel distance between the projections of the block's
    # corners by the (aligned) cameras and by the true ones.
    images, masks, K, R, t = _scene(8)
    g = torch.Generator().manual_seed(0)
    omega = torch.randn(8, 3, generator=g)
    omega = omega / omega.norm(dim=-1, keepdim=True) * math.radians(5.0)
    omega[0] = 0
    dR = axis_angle_to_matrix(omega)
    R_bad, t_bad = dR @ R, (dR @ t[..., None])[..., 0]
    corners = torch.cartesian_prod(*[torch.tensor([-0.3, 0.3], dtype=torch.float64)] * 3)

    def error(R_x, t_x):
        A = align_similarity(R_x.double(), t_x.double(), R.double(), t.double())
        uv, _ = project(corners[None], K.double(), *A.cameras(R_x.double(), t_x.double()))
        uv_true, _ = project(corners[None], K.double(), R.double(), t.double())
        return float((uv - uv_true).norm(dim=-1).mean())

    settings = FitSettings(steps=300, rays=512, samples=32, resolutions=(8, 12, 16), pose_lr=3e-3)
    _, R_fit, t_fit, _ = fit_field(images, masks, K, R_bad, t_bad, settings)
    before, after = error(R_bad, t_bad), error(R_fit, t_fit)
    assert before > 1.0 and after < 0.4 * before, (before, after)


def _median_rotation_error(R_x: torch.Tensor, t_x: torch.Tensor, R, t) -> float:
    """Median degrees between cameras ``(C, 3, 3), (C, 3)`` aligned onto ``R, t`` and those."""
    A = align_similarity(R_x.double(), t_x.double(), R.double(), t.double())
    R_a, _ = A.cameras(R_x.double(), t_x.double())
    return float(torch.rad2deg(geodesic_angle(R_a, R.double())).median())


def test_poses_are_held_during_the_warmup():
    images, masks, K, R, t = _scene(4, size=12)
    R_bad = axis_angle_to_matrix(torch.tensor([0.0, 0.1, 0.0])) @ R
    base = FitSettings(steps=6, rays=64, samples=8, resolutions=(8,), pose_lr=1e-2)
    _, R_held, t_held, _ = fit_field(
        images, masks, K, R_bad, t, replace(base, pose_warmup=5 / 6 + 1e-3)
    )
    assert torch.equal(R_held, R_bad) and torch.equal(t_held, t)
    _, R_moved, _, _ = fit_field(images, masks, K, R_bad, t, replace(base, pose_warmup=0.5))
    assert torch.equal(R_moved[0], R_bad[0])  # camera 0 holds the gauge
    assert not torch.allclose(R_moved[1:], R_bad[1:], atol=1e-4)


@pytest.mark.slow
def test_the_default_refinement_halves_errors_of_5_to_10_degrees():
    # Cameras 1..7 of 8 turned by 5 to 10 degrees about random axes through their centres; the
    # fit with the default steps and pose settings (a small grid and few rays for speed).
    images, masks, K, R, t = _scene(8)
    g = torch.Generator().manual_seed(1)
    omega = torch.randn(8, 3, generator=g)
    angles = torch.linspace(5.0, 10.0, 8)
    omega = omega / omega.norm(dim=-1, keepdim=True) * torch.deg2rad(angles)[:, None]
    omega[0] = 0
    dR = axis_angle_to_matrix(omega)
    R_bad, t_bad = dR @ R, (dR @ t[..., None])[..., 0]
    settings = replace(FitSettings(), rays=256, samples=24, resolutions=(8, 12, 16))
    _, R_fit, t_fit, _ = fit_field(images, masks, K, R_bad, t_bad, settings)
    before = _median_rotation_error(R_bad, t_bad, R, t)
    after = _median_rotation_error(R_fit, t_fit, R, t)
    assert before > 4.0 and after < 0.5 * before, (before, after)


def test_the_commands_fit_defaults_are_the_fits():
    import argparse

    from sparsepose_lite.nvs.cli import configure_parser
    from sparsepose_lite.reproduce import make_plan

    parser = argparse.ArgumentParser()
    configure_parser(parser)
    args = parser.parse_args(["--data", "d", "--out", "o"])
    fit = FitSettings()
    assert (args.steps, args.pose_lr, args.pose_warmup) == (fit.steps, fit.pose_lr, fit.pose_warmup)
    assert make_plan("full", checkpoint="m.pt", data=SAMPLE).nvs_steps == fit.steps


def test_alignment_undoes_a_similarity_and_places_coincident_cameras():
    eye = torch.tensor([[2.0, 0, 0.5], [0, 2, 0.3], [-2, 0.2, 0.8], [0.1, -2, 0.2]])
    R, t = look_at(eye.double(), torch.zeros(3, dtype=torch.float64))
    S = Similarity(0.3, axis_angle_to_matrix(torch.tensor([0.2, -0.4, 1.0])).double(),
                   torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64))  # fmt: skip
    R2, t2 = S.cameras(R, t)
    A = align_similarity(R2, t2, R, t)
    assert A.s == pytest.approx(1 / 0.3)
    R3, t3 = A.inverse().cameras(R, t)  # the truth carried into the other frame
    assert torch.allclose(R3, R2, atol=1e-6) and torch.allclose(t3, t2, atol=1e-6)
    # identity: all centres at one point -> every camera starts at the true camera 0
    R_id = torch.eye(3, dtype=torch.float64).expand(4, 3, 3)
    t_id = torch.tensor([0.0, 0, 2.5], dtype=torch.float64).expand(4, 3)
    R4, t4 = align_similarity(R_id, t_id, R, t).cameras(R_id, t_id)
    assert torch.allclose(R4, R[:1].expand(4, 3, 3), atol=1e-9)
    assert torch.allclose(t4, t[:1].expand(4, 3), atol=1e-9)


def _cli(*args):
    from sparsepose_lite.cli import main

    return main(["nvs", *map(str, args)])


def test_cli_writes_resumes_and_refuses_bad_input(tmp_path, monkeypatch, capsys):
    out = tmp_path / "nvs"
    common = ["--data", SAMPLE, "--views", "3", "--sequences", "1", "--heldout", "2"]
    common += ["--steps", "3", "--quiet", "--threads", "1", "--out", out]
    assert _cli(*common, "--methods", "gt,identity") == 0
    rows = (out / "nvs.csv").read_text().splitlines()
    assert rows[0].startswith("method,views,category,sequence,psnr,ssim,seconds")
    assert [r.split(",")[0] for r in rows[1:]] == ["gt", "identity"]
    assert (out / "nvs.png").stat().st_size > 10_000
    assert len(list((out / "renders").glob("*.png"))) == 3  # gt, identity, truth

    import sparsepose_lite.nvs.run as run

    def no_fit(*a, **k):
        raise AssertionError("a resumed run fit again")

    monkeypatch.setattr(run, "fit_field", no_fit)
    assert _cli(*common, "--methods", "gt,identity") == 0  # resumed: nothing fit again
    assert len((out / "records.jsonl").read_text().splitlines()) == 2
    capsys.readouterr()
    for bad in (
        ["--views", "1"],
        ["--methods", "nosuchmethod"],
        ["--steps", "0"],
        ["--data", tmp_path / "missing"],
        ["--steps", "4"],  # other settings than the folder's
    ):
        assert _cli(*common, "--methods", "gt", *bad) == 2, bad
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "error" in err[0], err


def test_reproduce_full_runs_novel_views_and_quick_does_not(tmp_path):
    import sparsepose_lite.reproduce as rp
    from sparsepose_lite.reproduce.run import run_novel_views

    assert rp.make_plan("quick", checkpoint="m.pt").nvs_views == []
    plan = rp.make_plan("full", checkpoint="m.pt", data=SAMPLE, methods=["identity", "random"])
    assert plan.nvs_views == [3, 9] and "novel views: 3 sequence(s)" in plan.describe()
    plan = rp.make_plan(
        "full", checkpoint="m.pt", data=SAMPLE, methods=["identity", "random"],
        nvs_views=[3], nvs_sequences=1, nvs_steps=2,
    )  # fmt: skip
    records = run_novel_views(plan, tmp_path, progress=False)
    assert [r["method"] for r in records] == ["gt", "identity"]  # random never looks
    assert (tmp_path / "nvs" / "nvs.csv").is_file()


@pytest.mark.parametrize(
    "option, expected",
    [
        (["--pose-lr", "-1"], "--pose-lr must be 0 (no pose refinement) or more, got -1.0"),
        (["--pose-lr", "nan"], "--pose-lr must be 0"),
        (["--pose-warmup", "1"], "--pose-warmup must be at least 0 and under 1"),
        (["--pose-warmup", "-0.1"], "--pose-warmup must be at least 0 and under 1"),
        (["--seconds", "0"], "--seconds must be more than 0"),
        (["--image-size", "8"], "--image-size 8: below the smallest image side"),
        (["--heldout", "0"], "--heldout 0: must be at least 2"),
        (["--heldout", "1"], "--heldout 1: must be at least 2"),
    ],
)
def test_cli_refuses_nonsensical_numbers_in_one_line(tmp_path, capsys, option, expected):
    (tmp_path / "root").mkdir()
    rc = _cli("--data", tmp_path / "root", "--out", tmp_path / "nvs", "--quiet", *option)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith(f"sparsepose-lite nvs: error: {expected}"), err
    assert len(err.splitlines()) == 1


def test_non_finite_poses_are_recorded_as_failed_and_warned(tmp_path, capsys):
    from sparsepose_lite.files import read_jsonl

    from ..model.conftest import nan_model_checkpoint

    ckpt = nan_model_checkpoint(tmp_path / "nan.pt")
    out = tmp_path / "nvs"
    rc = _cli(
        "--data", SAMPLE, "--views", "3", "--sequences", "1", "--heldout", "2", "--steps", "1",
        "--image-size", "16", "--methods", "sparsepose", "--checkpoint", ckpt, "--quiet",
        "--threads", "1", "--out", out,
    )  # fmt: skip
    warned = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert rc == 0 and len(warned) == 1, warned
    assert warned[0].startswith("sparsepose-lite nvs: warning: sparsepose failed on 1 of 1")
    assert "non-finite poses" in warned[0]
    (record,) = read_jsonl(out / "records.jsonl")
    assert record["failed"] == "non-finite poses"


def test_the_commands_default_methods_are_the_runs():
    from sparsepose_lite.command_options import parse_methods
    from sparsepose_lite.nvs import cli, methods, run

    assert run.DEFAULT_METHODS is methods.DEFAULT_METHODS
    assert parse_methods([cli.DEFAULT_OPTION]) == methods.DEFAULT_METHODS
    assert methods.DEFAULT_METHODS[0] == methods.GROUND_TRUTH == run.GROUND_TRUTH
