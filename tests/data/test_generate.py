"""``generate``: layout, exact ground truth, reproducible bytes, resume after interruption, the
check of finished sequences, Ctrl-C, the help."""

from __future__ import annotations

import hashlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from sparsepose_lite import cli
from sparsepose_lite.cameras import project
from sparsepose_lite.data import co3d, sequence_writer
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
    monkeypatch.setattr(sequence_writer, "_world", lambda: dot_world)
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


@pytest.mark.parametrize("damage", ["altered", "truncated", "missing", "no record"])
def test_rerun_restores_a_damaged_finished_sequence(fake, tmp_path, capsys, damage):
    _run(tmp_path)
    before = tree_digest(tmp_path)
    seq_dir = tmp_path / "ball" / gen.sequence_name("ball", 1, 5)
    png = seq_dir / "images" / "frame000003.png"
    data = png.read_bytes()
    if damage == "altered":  # one byte of the image data, same size
        png.write_bytes(data[:60] + bytes([data[60] ^ 0xFF]) + data[61:])
    elif damage == "truncated":
        png.write_bytes(data[: len(data) // 2])
    elif damage == "missing":
        png.unlink()
    else:  # a part file that records no files (as written before it did)
        part = co3d.read_json(seq_dir / gen.PART_FILE)
        co3d.write_json(seq_dir / gen.PART_FILE, {k: v for k, v in part.items() if k != "files"})
    assert gen.check_sequence(seq_dir) is not None
    capsys.readouterr()
    summary = _run(tmp_path)
    assert summary["written"] == 1 and summary["rewritten"] == 1
    assert png.read_bytes() == data and tree_digest(tmp_path) == before  # byte-identical again
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(seq_dir) in line and "rendering the sequence again" in line
    if damage != "no record":
        assert "images/frame000003.png" in line
    assert _run(tmp_path)["written"] == 0  # and now it passes its check


def test_many_damaged_sequences_are_named_five_at_most(fake, tmp_path, capsys):
    _run(tmp_path, sequences_per_category=4, frames=2)  # 8 sequences
    for part in tmp_path.glob(f"*/*/{gen.PART_FILE}"):
        part.write_bytes(b"{")  # unreadable
    capsys.readouterr()
    assert _run(tmp_path, sequences_per_category=4, frames=2)["rewritten"] == 8
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 6 and all("is unreadable" in x for x in lines[:5])
    assert lines[5] == "... 8 finished sequences in all failed their check"


def test_check_sequence_reads_the_record(fake, tmp_path):
    _run(tmp_path, sequences_per_category=1, frames=2)
    seq_dir = tmp_path / "ball" / gen.sequence_name("ball", 0, 5)
    record = co3d.read_json(seq_dir / gen.PART_FILE)["files"]
    assert len(record) == 2 * 4  # image, mask, depth, depth mask of each frame
    mask = seq_dir / "masks" / "frame000002.png"
    assert record["masks/frame000002.png"] == {
        "bytes": mask.stat().st_size,
        "sha256": hashlib.sha256(mask.read_bytes()).hexdigest(),
    }
    assert gen.check_sequence(seq_dir) is None
    assert "unfinished" in gen.check_sequence(tmp_path / "ball" / "no_such_sequence")
    mask.write_bytes(mask.read_bytes() + b"\0")
    assert gen.check_sequence(seq_dir) == (
        f"masks/frame000002.png has {record['masks/frame000002.png']['bytes'] + 1} bytes, "
        f"not the {record['masks/frame000002.png']['bytes']} recorded"
    )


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


def test_help_shows_the_defaults_and_what_they_make(fake, capsys):
    assert cli.main(["generate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    options = {"--sequences-per-category N": 10, "--frames F": 100, "--image-size S": 128,
               "--seed K": 0, "--categories CATEGORIES [CATEGORIES ...]": "all of them",
               "--image-format {png,jpg}": "png", "--background BACKGROUND": "world",
               "--workers W": 2}  # fmt: skip
    for option, default in options.items():  # each option's own help ends with its default
        assert re.search(re.escape(option) + rf" [^-]*\(default: {default}\)", text), option
    # the fake world has 2 train categories and 1 test category
    assert "--split train: 2 categories x 10 x 100 = 2,000 frames of 128 x 128" in text
    assert "--split test: 1 categories x 10 x 100 = 1,000 frames of 128 x 128" in text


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


@pytest.mark.slow
@pytest.mark.skipif(not real_world_available(), reason="sparsepose_lite.world not available")
def test_ctrl_c_ends_the_run_at_once_every_time_and_a_rerun_completes_it(tmp_path):
    # the real command, 2 workers; SIGINT to its whole process group (as Ctrl-C and `timeout -s
    # INT` send it) as soon as a sequence is done: it exits with 130 within 10 s, workers and
    # all, 5 times in a row; the rerun completes the root, equal to an uninterrupted run
    out = tmp_path / "run"
    job = dict(split="train", categories=["mug", "chair"], sequences_per_category=10, frames=20,
               image_size=32, seed=0, background="plain")  # fmt: skip
    argv = [sys.executable, "-m", "sparsepose_lite.cli", "generate", "--out", str(out),
            "--split", "train", "--categories", "mug", "chair", "--sequences-per-category", "10",
            "--frames", "20", "--image-size", "32", "--background", "plain", "--workers", "2",
            "--quiet"]  # fmt: skip
    n_done = lambda: len(list(out.glob(f"*/*/{gen.PART_FILE}")))
    left_running = 0
    for _ in range(5):
        before = n_done()
        proc = subprocess.Popen(argv, start_new_session=True, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while n_done() == before and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert proc.poll() is None and n_done() > before, "no sequence was finished in 60 s"
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        rc = proc.wait(timeout=10)
        while time.monotonic() - t0 < 10:  # no worker outlives the run
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            raise AssertionError("worker processes still running 10 s after Ctrl-C")
        assert rc == 130 and "interrupted; finished work is kept" in proc.stderr.read()
        left_running += len(list(out.glob("*/.tmp-*")))  # a sequence it did not wait for
    assert left_running > 0 and n_done() < 20
    summary = gen.generate(out, workers=2, progress=False, **job)
    assert summary["sequences"] == 20 and not list(out.glob("*/.tmp-*"))
    gen.generate(tmp_path / "ref", workers=2, progress=False, **job)
    assert tree_digest(out) == tree_digest(tmp_path / "ref")


@pytest.mark.parametrize(
    "option, expected",
    [
        (
            ["--image-size", "7"],
            "--image-size 7: below the smallest image side the model takes, 16",
        ),
        (["--workers", "-3"], "--workers must be 0 or more"),
    ],
)
def test_cli_generate_refuses_a_useless_size_or_worker_count(
    fake, tmp_path, capsys, option, expected
):
    argv = ["generate", "--out", str(tmp_path / "root"), "--split", "test", "--frames", "2"]
    rc = cli.main([*argv, "--sequences-per-category", "1", "--quiet", *option])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith(f"sparsepose-lite generate: error: {expected}"), err
    assert len(err.splitlines()) == 1 and not (tmp_path / "root").exists()
