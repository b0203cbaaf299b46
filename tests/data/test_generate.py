"""``generate``: layout, exact ground truth, reproducible bytes, resume after interruption."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from sparsepose_lite import cli
from sparsepose_lite.cameras import project
from sparsepose_lite.data import co3d
from sparsepose_lite.data import generate as gen

from . import dot_world
from .fake_world import real_world_available


def tree_digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _run(out, **kw):
    args = dict(
        split="train",
        sequences_per_category=2,
        frames=6,
        image_size=32,
        seed=5,
        workers=1,
        progress=False,
    )
    args.update(kw)
    return gen.generate(out, **args)


def test_layout_and_exact_ground_truth(fake, tmp_path):
    summary = _run(tmp_path)
    assert summary == {**summary, "sequences": 4, "frames": 24, "written": 4}
    name = gen.sequence_name("ball", 1, 5)
    seq_dir = tmp_path / "ball" / name
    for sub, suffix in [
        ("images", ".png"),
        ("masks", ".png"),
        ("depths", ".png.geometric.png"),
        ("depth_masks", ".png"),
    ]:
        assert sorted(p.name for p in (seq_dir / sub).iterdir()) == [
            f"frame{i:06d}{suffix}" for i in range(1, 7)
        ]
    lists = co3d.read_json(tmp_path / "ball" / "set_lists" / "set_lists_synthetic.json")
    assert len(lists["train"]) == 12 and lists["val"] == [] and lists["test"] == []

    seqs = co3d.load_category(tmp_path, "ball")
    assert [s.sequence_name for s in seqs] == [gen.sequence_name("ball", i, 5) for i in range(2)]
    world_seq = fake.make_sequence("ball", gen.sequence_seed(5, "ball", 1), 6, 32)
    s = seqs[1]
    assert torch.allclose(s.K, world_seq.orbit.K.double(), atol=1e-9)
    assert torch.allclose(s.R, world_seq.orbit.R.double(), atol=1e-12)
    assert torch.allclose(s.t, world_seq.orbit.t.double(), atol=1e-12)
    r = world_seq.render([3])
    f = s.frames[3]
    assert f.frame_number == 4 and f.image_size_hw == (32, 32)
    depth = co3d.load_depth(tmp_path / f.depth_path, f.depth_scale_adjustment)
    d0 = r["depth"][0, 0].numpy()
    hit = d0 > 0
    assert np.abs(depth[hit] / d0[hit] - 1).max() < 1e-3 and (depth[~hit] == 0).all()
    assert (co3d.load_mask(tmp_path / f.mask_path) == r["mask"][0, 0].numpy()).all()
    assert f.mask_mass == float(r["mask"][0].sum())
    rgb = co3d.load_image(tmp_path / f.image_path)
    assert np.abs(rgb / 255.0 - r["rgb"][0].permute(1, 2, 0).numpy()).max() <= 0.5 / 255 + 1e-6


def test_written_cameras_put_known_points_where_the_world_drew_them(tmp_path, monkeypatch):
    # a world of dots on a plane, ray-cast on OpenCV's grid, written by generate: PyTorch3D's
    # own projection of each dot (its NDC, then its rasterizer's pixel grid, by hand) from the
    # written annotation lands on the centroid of the dot's pixels in the written mask, and so
    # does the OpenCV camera the loader reads back
    monkeypatch.setattr(gen, "_world", lambda: dot_world)
    _run(tmp_path, sequences_per_category=1, frames=3, image_size=64)
    (s,) = co3d.load_category(tmp_path, "dots")
    entries = co3d.read_jgz(tmp_path / "dots" / co3d.FRAME_ANNOTATIONS)
    for rec, entry, K_i, R_i, t_i in zip(s.frames, entries, s.K, s.R, s.t, strict=True):
        vp = entry["viewpoint"]
        R, T, focal, pp = (torch.tensor(vp[k], dtype=torch.float64)
                           for k in ("R", "T", "focal_length", "principal_point"))  # fmt: skip
        X = dot_world.DOTS @ R + T
        ndc = focal * X[:, :2] / X[:, 2:] + pp
        uv = torch.stack(dot_world.pixels_of_ndc(ndc[:, 0], ndc[:, 1], 64, 64, "ndc_isotropic"), -1)
        mask = co3d.load_mask(tmp_path / rec.mask_path).astype(np.float64)
        assert dot_world.centroid_errors(mask, uv.numpy()).max() < 0.05
        uv_cv = project(dot_world.DOTS, K_i, R_i, t_i)[0]
        assert dot_world.centroid_errors(mask, uv_cv.numpy()).max() < 0.05


# CO3D's own loader (co3d/dataset/data_types.py) raises KeyError on keys its dataclasses lack
FRAME_KEYS = {
    "": {
        "sequence_name",
        "frame_number",
        "frame_timestamp",
        "image",
        "depth",
        "mask",
        "viewpoint",
        "meta",
    },
    "image": {"path", "size"},
    "depth": {"path", "scale_adjustment", "mask_path"},
    "mask": {"path", "mass"},
    "viewpoint": {"R", "T", "focal_length", "principal_point", "intrinsics_format"},
}
SEQUENCE_KEYS = {"sequence_name", "category", "video", "point_cloud", "viewpoint_quality_score"}


def test_annotations_use_exactly_co3d_schema(fake, tmp_path):
    _run(tmp_path, sequences_per_category=1, frames=2)
    frames = co3d.read_jgz(tmp_path / "bead" / co3d.FRAME_ANNOTATIONS)
    for f in frames:
        assert set(f) == FRAME_KEYS[""]
        for key in ("image", "depth", "mask", "viewpoint"):
            assert set(f[key]) == FRAME_KEYS[key]
        assert f["viewpoint"]["intrinsics_format"] == "ndc_isotropic"
        assert all(isinstance(v, float) for row in f["viewpoint"]["R"] for v in row)
    seqs = co3d.read_jgz(tmp_path / "bead" / co3d.SEQUENCE_ANNOTATIONS)
    assert [set(s) for s in seqs] == [SEQUENCE_KEYS]


def test_jpeg_images(fake, tmp_path):
    _run(tmp_path, sequences_per_category=1, frames=4, image_format="jpg")
    (s,) = co3d.load_category(tmp_path, "ball")
    assert s.frames[0].image_path.endswith("images/frame000001.jpg")
    assert s.frames[0].depth_path.endswith("depths/frame000001.jpg.geometric.png")
    from sparsepose_lite.data.dataset import CO3DDataset

    assert CO3DDataset(tmp_path, num_views=3, image_size=16)[0]["images"].shape == (3, 3, 16, 16)


def test_same_seed_same_bytes_other_seed_other_bytes(fake, tmp_path):
    _run(tmp_path / "a")
    _run(tmp_path / "b")
    _run(tmp_path / "c", seed=6)
    a, b, c = (tree_digest(tmp_path / x) for x in "abc")
    assert a == b
    assert a["ball/frame_annotations.jgz"] != c.get("ball/frame_annotations.jgz")


def test_interrupted_run_resumes(fake, tmp_path, monkeypatch):
    _run(tmp_path / "ref")
    out = tmp_path / "run"
    calls = []
    real = gen.write_sequence

    def crash_on_third(**kw):
        calls.append(kw["index"])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(**kw)

    monkeypatch.setattr(gen, "write_sequence", crash_on_third)
    with pytest.raises(KeyboardInterrupt):
        _run(out)
    # two sequences finished; no annotations yet; plus a stale temp folder of a killed worker
    assert not (out / "ball" / co3d.FRAME_ANNOTATIONS).exists()
    (out / "bead" / ".tmp-bead_s5_0001-99999" / "images").mkdir(parents=True)
    written = []
    monkeypatch.setattr(
        gen, "write_sequence", lambda **kw: written.append(kw["index"]) or real(**kw)
    )
    summary = _run(out)
    assert summary["written"] == 2 and len(written) == 2
    assert tree_digest(out) == tree_digest(tmp_path / "ref")  # the resumed set equals a clean one


def test_asking_for_fewer_keeps_the_finished_sequences_indexed(fake, tmp_path):
    # regression: `reproduce --quick` (1 per category) after `--full` (13) rebuilt the
    # annotations from the first sequence only, and the other 12 vanished from the index
    _run(tmp_path, sequences_per_category=3)
    full = tree_digest(tmp_path)
    summary = _run(tmp_path, sequences_per_category=1)
    assert summary["written"] == 0 and summary["sequences"] == 3 * 2  # 2 fake categories
    assert [s.sequence_name for s in co3d.load_category(tmp_path, "ball")] == [
        gen.sequence_name("ball", i, 5) for i in range(3)
    ]
    assert tree_digest(tmp_path) == full


def test_settings_mismatch_refuses_to_mix(fake, tmp_path):
    _run(tmp_path)
    with pytest.raises(ValueError, match=r"other settings .*image_size"):
        _run(tmp_path, image_size=48)
    _run(tmp_path, sequences_per_category=3)  # more sequences with the same settings is fine
    assert len(co3d.load_category(tmp_path, "ball")) == 3


def test_bad_arguments(fake, tmp_path):
    with pytest.raises(ValueError, match="not train categories"):
        _run(tmp_path, categories=["globe"])
    with pytest.raises(ValueError, match="--frames must be positive"):
        _run(tmp_path, frames=0)


def test_cli_generate(fake, tmp_path, capsys):
    rc = cli.main(
        [
            "generate",
            "--out",
            str(tmp_path),
            "--split",
            "test",
            "--sequences-per-category",
            "1",
            "--frames",
            "4",
            "--image-size",
            "24",
            "--workers",
            "1",
            "--quiet",
        ]
    )
    assert rc == 0
    assert "1 sequences, 4 frames" in capsys.readouterr().out
    assert co3d.list_categories(tmp_path) == ["globe"]
    rc = cli.main(
        ["generate", "--out", str(tmp_path), "--split", "test", "--frames", "0", "--quiet"]
    )
    assert rc == 2 and "--frames must be positive" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(not real_world_available(), reason="sparsepose_lite.world not available yet")
def test_real_world_workers_give_identical_bytes(tmp_path):
    from sparsepose_lite.world import TRAIN_CATEGORIES

    cats = list(TRAIN_CATEGORIES[:2])
    kw = dict(
        split="train",
        sequences_per_category=1,
        frames=3,
        image_size=32,
        seed=0,
        categories=cats,
        progress=False,
    )
    gen.generate(tmp_path / "one", workers=1, **kw)
    gen.generate(tmp_path / "two", workers=2, **kw)
    assert tree_digest(tmp_path / "one") == tree_digest(tmp_path / "two")
    assert os.path.getsize(tmp_path / "one" / cats[0] / co3d.FRAME_ANNOTATIONS) > 0
