"""The research drivers kept in ``docs/experiments/`` run as their README and the model card
give them (here on fewer sequences) and print their tables."""

import json
import math
import re
import runpy
from pathlib import Path

import pytest
import torch

from sparsepose_lite.data.views import view_batch
from sparsepose_lite.model import PipelineConfig, PosePipeline, SparsePoseConfig, save_model
from sparsepose_lite.search import GroundYawSearch, SearchConfig
from sparsepose_lite.search.polar import ground_frames
from sparsepose_lite.search.view_head import view_targets
from sparsepose_lite.world import TEST_CATEGORIES

EXPERIMENTS = Path(__file__).parent.parent / "docs" / "experiments"


def driver(name: str, what: str = "main"):
    """``what`` (default: the ``main``) of ``docs/experiments/NAME.py`` (imported, not run)."""
    return runpy.run_path(str(EXPERIMENTS / f"{name}.py"), run_name="driver")[what]


def test_every_driver_is_listed_in_the_readme():
    readme = (EXPERIMENTS / "README.md").read_text()
    assert "research-log-runs" in readme
    drivers = sorted(p.name for p in EXPERIMENTS.glob("*.py"))
    assert "window_eval.py" in drivers
    assert [d for d in drivers if f"`{d}" not in readme] == []


@pytest.mark.slow
def test_window_eval_prints_one_row_per_window(capsys):
    driver("window_eval")(["--sequences", "1", "--views", "3"])
    lines = capsys.readouterr().out.strip().splitlines()
    rows = {line.split(" | ")[0][2:]: line for line in lines[2:]}
    assert list(rows) == ["6 frames", "15 frames", "40 frames", "whole orbit"]
    pct = {w: [float(v) for v in re.findall(r"([\d.]+) %", row)] for w, row in rows.items()}
    assert all(len(v) == 12 and all(0 <= x <= 100 for x in v) for v in pct.values())
    # on 40-frame windows the model is above the identity floor (RRA@15 is the 2nd number, the
    # floor the 6th); the floor is near 0 on the whole orbit
    assert pct["40 frames"][1] > pct["40 frames"][5] + 10
    assert pct["whole orbit"][5] < 5


@pytest.mark.slow
def test_accuracy_by_angle_counts_every_ordered_pair(capsys):
    driver("accuracy_by_angle")(["--sequences", "1", "--views", "3"])
    out = capsys.readouterr().out
    first = out.split("\n\n")[0].splitlines()[1:-1]  # the bins, without header and correlation
    pairs = sum(int(line.split()[1]) for line in first)
    assert pairs == 8 * 1 * 3 * 2  # 8 test categories x 1 sequence x C (C - 1) ordered pairs
    assert "corr(true, predicted angle)" in out and "wrong way" in out


def test_the_gravity_prior_is_the_middle_of_the_worlds_up_directions():
    """search_ablations' PRIOR_UP lies within 10 degrees of the mean true up direction of
    held-out frames (a camera above the horizon looks down: the up direction has a negative z
    in its frame)."""
    b = view_batch(TEST_CATEGORIES, 32, 8, 2, seed=1, step=0)
    up = view_targets(b["K"], b["R"], b["t"], b["ground_z"])["up"].double().mean(0)
    prior = torch.tensor(driver("search_ablations", "PRIOR_UP"), dtype=torch.float64)
    cos = float(up @ prior / (up.norm() * prior.norm()))
    assert math.degrees(math.acos(min(1.0, cos))) < 10.0, (up, prior)


def test_search_ablations_variants_each_change_one_step_of_the_shipped_stage(tmp_path):
    ns = runpy.run_path(str(EXPERIMENTS / "search_ablations.py"), run_name="driver")
    torch.manual_seed(0)
    cfg = PipelineConfig(SparsePoseConfig(refine_steps=1, n_points=8), SearchConfig(n_angles=36))
    pipe = PosePipeline.build(cfg).eval()
    images = torch.rand(3, 3, 64, 64)
    K = torch.tensor([[55.0, 0, 31.5], [0, 55.0, 31.5], [0, 0, 1]]).expand(3, 3, 3)
    same = ns["variant"](pipe, GroundYawSearch, {}).search(images, K)
    assert torch.equal(same["R"], pipe.search(images, K)["R"])
    with torch.no_grad():
        geo = pipe.search.view_geometry(images, K)
        prior = ns["variant"](pipe, ns["PriorGravity"], {}).search.view_geometry(images, K)
    assert torch.equal(prior["foot"], geo["foot"])
    assert torch.allclose(prior["up"], torch.tensor(ns["PRIOR_UP"], dtype=torch.float64))
    frames = ns["variant"](pipe, ns["ImagePlane"], {}).search.grid_frames(geo["up"], geo["foot"])
    assert torch.allclose(frames[..., 0], ground_frames(geo["up"])[..., 0])
    toward = -geo["foot"] / geo["foot"].norm(dim=-1, keepdim=True)
    assert torch.allclose(frames[..., 2], toward)  # the plane faces the camera
    for other in (0, 2):  # y is perpendicular to both
        assert float((frames[..., 1] * frames[..., other]).sum(-1).abs().max()) < 1e-9
    # its arguments parse and it refuses a model without a search stage
    save_model(PosePipeline.build(PipelineConfig(cfg.model)), tmp_path / "plain.pt")
    with pytest.raises(SystemExit, match="no search stage"):
        ns["main"]([str(tmp_path / "plain.pt"), "--sequences", "1", "--views", "3"])


def test_the_correspondence_probe_maps_a_view_onto_itself_and_finds_exact_matches():
    crop_views = driver("correspondence_probe", "crop_views")
    correspondences = driver("correspondence_probe", "correspondences")
    nn_error = driver("correspondence_probe", "nearest_neighbour_error")
    make_sequence = driver("correspondence_probe", "make_sequence")
    v = crop_views(make_sequence("robot", 3), [0, 4], 32)
    gen = torch.Generator().manual_seed(0)
    ia, uv, on_object = correspondences(v, 0, 0, 10_000, gen)
    assert ia.numel() > 0.9 * 32 * 32 and 0 < int(on_object.sum()) < ia.numel()
    pixels = torch.stack([ia % 32, ia // 32], 1).float()
    torch.testing.assert_close(uv, pixels, atol=1e-3, rtol=0)  # every pixel onto itself
    feats = torch.randn(8, 32, 32, generator=gen)
    assert float(nn_error(feats, feats, ia, uv).max()) < 1e-3  # identical maps: exact matches
    ia, uv, _ = correspondences(v, 0, 1, 10_000, gen)  # another view: fewer, moved pixels
    assert 0 < ia.numel() < 32 * 32
    assert float((uv - torch.stack([ia % 32, ia // 32], 1).float()).norm(dim=1).median()) > 0.5


@pytest.mark.slow
def test_the_correspondence_probe_prints_its_table(capsys):
    driver("correspondence_probe")(["--sequences", "1", "--size", "32", "--most", "50"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("NN within 2 px") and len(lines) == 8
    assert [line.split()[0] for line in lines[2:]] == ["shipped"] * 2 + ["random"] * 2 + ["rgb"] * 2


def test_the_matching_loss_falls_when_features_agree_at_correspondences():
    info_nce = driver("matching_features", "info_nce")
    gen = torch.Generator().manual_seed(0)
    fa = torch.randn(16, 8, 8, generator=gen)
    ia = torch.arange(0, 32 * 32, 37)
    uv = torch.stack([ia % 32, ia // 32], 1).float()  # each pixel's correspondence: itself
    same, other = info_nce(fa, fa, ia, uv, 0.07), info_nce(fa, torch.randn(16, 8, 8), ia, uv, 0.07)
    assert float(same) < float(other) and float(other) > 0.5 * math.log(32 * 32)


def test_the_correspondence_probe_reads_a_pretrained_encoder_file(tmp_path):
    from sparsepose_lite.model.encoders import build_encoder

    encoder_file = driver("correspondence_probe", "encoder_file")
    cfg = SparsePoseConfig(cnn_channels=(8, 16, 32, 64), feature_dim=8, global_dim=16)
    torch.manual_seed(0)
    net = build_encoder(cfg, load_weights=False)
    torch.save({"config": cfg.to_dict(), "encoder": net.state_dict()}, tmp_path / "enc.pt")
    images = torch.rand(3, 3, 32, 32)
    with torch.no_grad():
        torch.testing.assert_close(encoder_file(tmp_path / "enc.pt")(images)[0], net(images)[0])


@pytest.mark.slow
def test_camera_confidence_scores_every_learned_method(capsys):
    driver("camera_confidence")(["--sequences", "1", "--views", "3"])
    out = capsys.readouterr().out
    methods = ("sparsepose", "init", "sparsepose-sync", "search", "sparsepose-search")
    for method in methods:  # 8 test categories x 1 sequence x 2 windows x 3 cameras
        assert f"\n{method}: 48 cameras, " in out
    aurocs = [float(v) for v in re.findall(r"AUROC ([\d.]+)", out)]
    assert len(aurocs) == 11 and all(0 <= v <= 1 for v in aurocs)
    assert out.count("  threshold: ") == len(methods)


def test_real_confidence_splits_the_cameras_by_set_and_threshold(tmp_path, capsys):
    from sparsepose_lite.files import atomic_write_text
    from sparsepose_lite.rotations import axis_angle_to_matrix

    R_gt = torch.eye(3).expand(3, 3, 3)
    wrong = R_gt.clone()
    wrong[2] = axis_angle_to_matrix(torch.tensor([0.0, 0.0, 1.2]))  # camera 2 off by 69 deg
    key = {"views": 3, "sequence": "s"}
    records = [  # the first is replaced by a rerun's record of the same problem
        {"method": "sparsepose-sync", "category": "apple", "R": R_gt.tolist(),
         "R_gt": R_gt.tolist(), "info": {"confidence": [0.1, 0.1, 0.1]}, **key},
        {"method": "sparsepose-sync", "category": "apple", "R": wrong.tolist(),
         "R_gt": R_gt.tolist(), "info": {"confidence": [0.9, 0.8, 0.3]}, **key},
        {"method": "sparsepose-sync", "category": "statue", "R": R_gt.tolist(),
         "R_gt": R_gt.tolist(), "info": {"confidence": [0.9, 0.9, 0.9]}, **key},
        {"method": "opencv", "category": "apple", "R": R_gt.tolist(), "R_gt": R_gt.tolist(),
         "info": {}, **key},
    ]  # fmt: skip
    atomic_write_text(tmp_path / "records.jsonl", "".join(json.dumps(r) + "\n" for r in records))
    atomic_write_text(tmp_path / "evaluate.json", json.dumps({"frame_window": 8}))
    driver("real_confidence")([str(tmp_path)])
    rows = [r for r in capsys.readouterr().out.splitlines() if "sparsepose-sync" in r]
    assert len(rows) == 2  # one per set; opencv has no confidence
    report, tune = (r.split(" | ") for r in rows)
    assert report[2:5] == ["3", "66.7 %", "1.000"] and report[-2:] == ["100.0 % (2)", "0.0 % (1) |"]
    assert tune[2:5] == ["3", "100.0 %", "-"] and tune[-1] == "- |"


def test_the_real_photo_table_reads_a_rerun_s_records_in_place_of_those_before(tmp_path):
    from sparsepose_lite.files import atomic_write_text

    table = runpy.run_path(str(EXPERIMENTS.parents[1] / "results/real/table.py"))["table"]
    table.__globals__["HERE"] = tmp_path
    old, new = ({"method": "search", "views": 3, "category": "apple", "sequence": "s",
                 "rra@15": v} for v in (0.0, 1.0))  # fmt: skip
    (tmp_path / "orbit/seed0").mkdir(parents=True)
    lines = "".join(json.dumps(r) + "\n" for r in (old, new))
    atomic_write_text(tmp_path / "orbit/seed0/records.jsonl", lines)
    got = table("orbit", ["apple"], "rra@15")
    assert got.startswith("1 captures x 1 seeds = 1 problems per cell")
    assert got.endswith("| search | 100.0 |")


def test_resample_gap_hands_the_search_downsampled_frames_with_their_cameras():
    from sparsepose_lite.data.crops import resize_frames

    seen = []
    run = driver("resample_gap", "downsampled")(lambda b, g: seen.append(b) or {}, 16, False)
    images = torch.rand(2, 3, 3, 32, 32)
    K = torch.tensor([[40.0, 0, 15.5], [0, 40.0, 15.5], [0, 0, 1]]).expand(2, 3, 3, 3)
    run({"images": images, "K": K, "mask": torch.ones(2, 3, dtype=torch.bool)}, None)
    want_images, want_K = resize_frames(images.reshape(6, 3, 32, 32), K, (16, 16))
    assert seen[0]["images"].shape == (2, 3, 3, 16, 16)
    assert torch.equal(seen[0]["images"].reshape(6, 3, 16, 16), want_images)
    assert torch.equal(seen[0]["K"], want_K.float()) and seen[0]["K"][0, 0, 0, 0] == 20.0


def test_resample_gap_runs_on_one_sequence_per_category(capsys):
    driver("resample_gap")(["--sequences", "1", "--views", "3", "--scales", "2",
                            "--head-sequences", "2"])  # fmt: skip
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| rendered")]
    assert len(rows) == 1 and rows[0].startswith("| rendered at 128, downsampled |")
    assert all(0 <= float(v) <= 100 for v in rows[0].split("|")[2:5])


def test_hull_points_lie_in_every_views_mask_and_the_crop_ball_is_what_a_crop_sees(monkeypatch):
    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    crop_ball = driver("refiner_from_search", "crop_ball")
    hull_points = driver("refiner_from_search", "hull_points")
    # three cameras 2 units from the origin, looking at it, f = 64 on 64-pixel crops
    angles = torch.tensor([0.0, 0.6, -0.8])
    R = torch.stack([
        torch.tensor([[math.cos(a), 0, -math.sin(a)], [0, 1, 0], [math.sin(a), 0, math.cos(a)]])
        for a in angles
    ])[None]  # fmt: skip
    t = torch.tensor([0.0, 0.0, 2.0]).expand(1, 3, 3)
    K = torch.tensor([[64.0, 0, 31.5], [0, 64.0, 31.5], [0, 0, 1]]).expand(1, 3, 3, 3)
    mask = torch.ones(1, 3, dtype=torch.bool)
    c, rho = crop_ball(K, R, t, mask)
    assert torch.allclose(c, torch.zeros(1, 3), atol=1e-4)
    assert torch.allclose(rho, torch.tensor([1.0]), atol=1e-4)  # 2 x (32 / 64)
    # masks: a disc of radius 20 px at the centre of every view (an object filling its crop, as
    # the crops are cut): the hull is about the ball of radius 0.6, 22 % of the crop ball
    yy, xx = torch.meshgrid(torch.arange(64.0), torch.arange(64.0), indexing="ij")
    disc = (((xx - 31.5) ** 2 + (yy - 31.5) ** 2) < 400).float()
    masks = disc.expand(1, 3, 1, 64, 64)
    pts = hull_points(masks, K, R, t, mask, 32, torch.Generator().manual_seed(0))
    assert pts.shape == (1, 32, 3)
    x = torch.einsum("bcij,bpj->bcpi", R, pts) + t[:, :, None]
    uv = torch.einsum("bcij,bcpj->bcpi", K, x)
    uv = uv[..., :2] / uv[..., 2:]
    assert ((uv - 31.5).norm(dim=-1) < 20.5).all()  # inside every view's disc


def test_a_refiner_drawing_hull_points_reads_the_batchs_masks(monkeypatch):
    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    script = runpy.run_path(str(EXPERIMENTS / "refiner_from_search.py"), run_name="driver")
    HullRefiner, run_refiner = script["HullRefiner"], script["run_refiner"]
    cfg = SparsePoseConfig(refine_steps=2, n_points=8)
    B, C = 2, 3
    batch = {
        "fmap": torch.randn(B, C, 16, 4, 4),
        "K": torch.tensor([[64.0, 0, 31.5], [0, 64.0, 31.5], [0, 0, 1]]).expand(B, C, 3, 3),
        "masks": torch.ones(B, C, 1, 64, 64),
        "R0": torch.eye(3).expand(B, C, 3, 3),
        "t0": torch.tensor([0.0, 0.0, 2.0]).expand(B, C, 3),
        "mask": torch.ones(B, C, dtype=torch.bool),
    }
    out = run_refiner(HullRefiner(cfg, 16), batch, torch.Generator().manual_seed(0))
    assert out["R_steps"].shape == (3, B, C, 3, 3) and torch.isfinite(out["t_steps"]).all()


def test_oracle_features_of_one_surface_point_agree_across_views(monkeypatch):
    """18i's oracle feature maps: at two views' projections of the same surface point (from
    the rendered depth and the true cameras of the crops) the features agree far more than at
    random pairs of pixels."""
    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    oracle_points = driver("refiner_from_search", "oracle_points")
    oracle_features = driver("refiner_from_search", "oracle_features")
    from sparsepose_lite.cameras import crop_resize_intrinsics
    from sparsepose_lite.data.crops import crop_nearest, square_box
    from sparsepose_lite.world import make_sequence

    seq = make_sequence("mug", 7, 100, 128)
    frames = torch.tensor([0, 9])  # about 32 degrees apart on the orbit
    r = seq.render(frames.tolist())
    boxes = torch.stack([square_box(r["mask"][i, 0].float(), 0.1, 0.4) for i in range(2)])
    sample = {"category": "mug", "sequence_name": "mug_w7", "images": r["rgb"],
              "frame_indices": frames}  # fmt: skip
    points = oracle_points(sample, torch.arange(2), boxes)
    f = oracle_features(points, torch.Generator().manual_seed(0))
    assert f.shape == (2, 32, 16, 16)
    Kc = torch.stack([crop_resize_intrinsics(r["K"][i].double(), boxes[i].double(), (64, 64))
                      for i in range(2)])  # fmt: skip
    R, t = r["R"].double(), r["t"].double()
    d = crop_nearest(r["depth"][0].float(), boxes[0], 64)[0].double().reshape(-1, 1)
    ys, xs = torch.meshgrid(torch.arange(64), torch.arange(64), indexing="ij")
    pix = torch.stack([xs, ys, torch.ones_like(xs)], -1).double().reshape(-1, 3)
    x_w = ((torch.linalg.inv(Kc[0]) @ pix.T).T * d - t[0]) @ R[0]
    x_b = x_w @ R[1].T + t[1]
    uv = (x_b @ Kc[1].T)[:, :2] / x_b[:, 2:]
    ok = (uv > 2).all(1) & (uv < 61).all(1) & (d[:, 0] > 0)

    def read(fm, uv):
        grid = ((2 * uv + 1) / 64 - 1).float().reshape(1, -1, 1, 2)
        return torch.nn.functional.grid_sample(fm[None], grid, align_corners=False)[0, :, :, 0].T

    fa, fb = read(f[0], pix[ok, :2]), read(f[1], uv[ok])
    same = torch.nn.functional.cosine_similarity(fa, fb, dim=1).median()
    perm = torch.randperm(len(fb), generator=torch.Generator().manual_seed(1))
    other = torch.nn.functional.cosine_similarity(fa, fb[perm], dim=1).median()
    assert ok.sum() > 500 and same > 0.7 and other < 0.4, (int(ok.sum()), same, other)


@pytest.mark.slow
def test_nvs_fit_settings_parses_settings_and_prints_each_sequence(capsys):
    settings = driver("nvs_fit_settings", "parse_settings")(
        ["steps=5", "resolutions=8,12", "pose_lr=0.002", "rays=64"]
    )
    assert (settings.steps, settings.resolutions, settings.pose_lr) == (5, (8, 12), 0.002)
    assert settings.rays == 64 and isinstance(settings.rays, int)
    argv = ["data/synthetic/sample", "--sequences", "1", "--views", "3", "--image-size", "16"]
    driver("nvs_fit_settings")([*argv, "--set", "steps=3", "rays=64", "--perturb", "5"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and lines[1].startswith("mean") and "PSNR" in lines[0]
    before = float(lines[0].split("error")[1].split("->")[0])
    assert 2.0 < before < 5.0  # two of three cameras turned by 5 degrees, after the alignment


@pytest.mark.slow
def test_search_then_ba_pulls_perturbed_cameras_toward_the_truth():
    """The bundle adjustment of 18h, started from the true cameras of a short arc of the
    committed sample turned by 4 degrees each, brings the relative rotations back within a
    degree (COLMAP's matches of 512-pixel frames, points triangulated from the start)."""
    from sparsepose_lite.baselines import get_method
    from sparsepose_lite.evaluation.problems import EvaluationProblems
    from sparsepose_lite.rotations import axis_angle_to_matrix

    bundle_adjust_from = driver("search_then_ba", "bundle_adjust_from")
    sample = Path(__file__).parent.parent / "data" / "synthetic" / "sample"
    problems = EvaluationProblems(sample, ["robot"], 0, frame_window=15)
    case = problems.cases(4, 1)[0]
    truth = problems.sample(case)
    full = problems.problem(case, get_method("colmap", num_threads=1))
    R_gt, t_gt = truth["R"].double(), truth["t"].double()
    gen = torch.Generator().manual_seed(0)
    axes = torch.nn.functional.normalize(
        torch.randn(4, 3, generator=gen, dtype=torch.float64), dim=1
    )
    R0 = axis_angle_to_matrix(axes * math.radians(4.0)) @ R_gt

    def pair_errors(R):
        rel, rel_gt = (
            R[:, None] @ R.transpose(-1, -2)[None],
            R_gt[:, None] @ R_gt.transpose(-1, -2)[None],
        )
        cos = ((rel_gt.transpose(-1, -2) @ rel).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
        return torch.rad2deg(torch.arccos(cos.clamp(-1, 1)))[~torch.eye(4, dtype=torch.bool)]

    R, t, info = bundle_adjust_from(full.images, full.K, R0, t_gt, full.seed)
    assert info["points"] > 50 and min(info["observed"]) > 0, info
    before, after = pair_errors(R0).max(), pair_errors(R).max()
    assert before > 4.0 and after < 1.0, (before, after)
