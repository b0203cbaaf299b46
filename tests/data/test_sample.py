"""The committed sample ``data/synthetic/sample``: small, complete, made by its README's command."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from sparsepose_lite.data import co3d
from sparsepose_lite.data import generate as gen
from sparsepose_lite.data.dataset import CO3DDataset

from .fake_world import real_world_available

SAMPLE = Path(__file__).resolve().parents[2] / "data" / "synthetic" / "sample"
pytestmark = pytest.mark.skipif(not SAMPLE.is_dir(), reason="no committed sample")


def test_sample_keeps_its_size_promise():
    # data/synthetic/README.md promises at most 5 MB: in bytes, and on disk, where every file
    # and folder takes whole 4 KiB blocks (what `du` counts on most file systems)
    files = [os.path.join(d, f) for d, _, names in os.walk(SAMPLE) for f in names]
    folders = [d for d, _, _ in os.walk(SAMPLE)]
    size = sum(os.path.getsize(f) for f in files)
    assert size < 5_000_000, f"sample is {size:,} bytes"
    blocks = sum(-(-os.path.getsize(f) // 4096) for f in files) + len(folders)
    assert blocks * 4096 < 5 * 2**20, f"sample takes {blocks * 4 / 1024:.2f} MiB in 4 KiB blocks"


def test_sample_loads():
    for split in ("train", "test"):
        settings = co3d.read_json(SAMPLE / f"generate_{split}.json")
        assert settings["frames"] == 9 and settings["image_size"] == 64 and settings["seed"] == 0
        ds = CO3DDataset(SAMPLE, num_views=9, image_size=32, mode="eval", subset_name="synthetic",
                         splits=(split,))  # fmt: skip
        cats = {s.category for s in ds.sequences}
        assert len(cats) == {"train": 16, "test": 8}[split]  # every category of the split ...
        assert len(ds) == len(cats) and all(len(s) == 9 for s in ds.sequences)  # ... once
        assert ds[0]["images"].shape == (9, 3, 32, 32)


@pytest.mark.slow
@pytest.mark.skipif(not real_world_available(), reason="sparsepose_lite.world not available")
def test_sample_matches_its_command(tmp_path):
    # regenerating one sequence with the README's settings must give the committed bytes; if
    # this fails, the world changed: rerun the commands in data/synthetic/README.md
    settings = co3d.read_json(SAMPLE / "generate_test.json")
    cat = sorted(co3d.list_categories(SAMPLE))[0]
    name = gen.write_sequence(tmp_path, cat, 0, settings["seed"], settings["frames"],
                              settings["image_size"], settings["image_format"],
                              settings["background"])  # fmt: skip
    fresh, committed = tmp_path / cat / name, SAMPLE / cat / name
    files = sorted(p.relative_to(committed) for p in committed.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(fresh) for p in fresh.rglob("*") if p.is_file())
    # the same content: annotations equal but for the files' own hashes and sizes, images and
    # depths equal up to the last bit of float rounding, which differs between CPUs (1 level
    # of a depth PNG on a few pixels, a JPEG byte here and there)
    stale = [str(f) for f in files if not same_content(fresh / f, committed / f)]
    assert not stale, f"data/synthetic/sample is stale ({len(stale)} files differ, e.g. {stale[0]})"


def same_content(a: Path, b: Path) -> bool:
    import json

    import numpy as np
    from PIL import Image

    if a.read_bytes() == b.read_bytes():
        return True
    if a.suffix == ".json":
        strip = lambda d: {k: v for k, v in d.items() if k != "files"} if isinstance(d, dict) else d
        return strip(json.loads(a.read_text())) == strip(json.loads(b.read_text()))
    if a.suffix in (".png", ".jpg"):
        x = np.asarray(Image.open(a)).astype(np.int64)
        y = np.asarray(Image.open(b)).astype(np.int64)
        if x.shape != y.shape:
            return False
        d = np.abs(x - y)
        if a.suffix == ".png":  # depths and masks: exact but for a few rounding flips
            return int(d.max()) <= 1 and float((d > 0).mean()) < 0.01
        return int(d.max()) <= 8 and float(d.mean()) < 0.5
    return False
