"""The committed real-photo benchmark ``data/real``: every capture loads with the CO3D reader,
every frame has its photo and a camera, and ``evaluate`` scores a capture."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from sparsepose_lite import cli
from sparsepose_lite.data import co3d
from sparsepose_lite.files import read_jsonl

REAL = Path(__file__).resolve().parents[2] / "data" / "real"
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason="no committed real-photo benchmark")


def test_every_capture_and_frame_loads_with_its_photo_and_camera():
    splits = json.loads((REAL / "splits.json").read_text())
    captures = co3d.list_categories(REAL)
    assert sorted(splits["tune"] + splits["report"]) == captures
    assert not set(splits["tune"]) & set(splits["report"])
    for c in captures:
        (seq,) = co3d.load_category(REAL, c, check_files=True)
        assert len(seq) >= 8, c
        for rec in seq.frames:
            rgb = co3d.load_image(REAL / rec.image_path, "image.path")
            assert rgb.shape[:2] == rec.image_size_hw and max(rgb.shape[:2]) <= 512
        assert torch.isfinite(seq.K).all() and (seq.K[:, 0, 0] > 0).all()
        eye = torch.eye(3, dtype=seq.R.dtype).expand_as(seq.R)
        assert torch.allclose(seq.R @ seq.R.transpose(1, 2), eye, atol=1e-6), c


def test_the_benchmark_stays_small():
    files = [os.path.join(d, f) for d, _, names in os.walk(REAL) for f in names]
    assert sum(os.path.getsize(f) for f in files) < 8_000_000


def test_evaluate_scores_one_capture(tmp_path, capsys):
    out = tmp_path / "eval"
    rc = cli.main(
        ["evaluate", "--data", str(REAL), "--categories", "statue", "--methods", "identity",
         "--views", "3", "--sequences", "1", "--out", str(out), "--quiet"]
    )  # fmt: skip
    assert rc == 0 and "RRA@15" in capsys.readouterr().out
    (rec,) = read_jsonl(out / "records.jsonl")
    assert rec["category"] == "statue" and len(rec["frame_numbers"]) == 3
    assert 0.0 <= rec["rra@15"] <= 1.0 and rec["registered"] == 1.0
