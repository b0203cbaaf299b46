"""``predict`` on rendered frames with known poses scores what ``evaluate`` scores on them."""

import inspect
import json
import shutil

import pytest
import torch

from sparsepose_lite.cli import build_parser
from sparsepose_lite.data import co3d
from sparsepose_lite.evaluation import evaluate, problem_seed
from sparsepose_lite.files import read_jsonl
from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.predict import DEFAULT_METHOD, predict_folder

from .conftest import SAMPLE

METRICS = ("rra@10", "rra@15", "rra@30", "cc@0.1", "cc@0.2", "t@0.2")


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """``evaluate`` of sparsepose and identity on one 5-view robot sequence of the sample."""
    out = tmp_path_factory.mktemp("eval")
    evaluate(SAMPLE, ["sparsepose", "identity"], [5], 1, out, categories=["robot"], progress=False)
    return {r["method"]: r for r in read_jsonl(out / "records.jsonl")}


def frames_as_photos(record, folder):
    """The record's frames, in the order the method saw them, as plain files with their masks
    in ``folder/masks`` and their true K in ``folder/K.json``; returns the sequence index."""
    seq = next(
        s
        for s in co3d.load_category(SAMPLE, record["category"])
        if s.sequence_name == record["sequence"]
    )
    number_to_index = {f.frame_number: i for i, f in enumerate(seq.frames)}
    (folder / "photos").mkdir(parents=True)
    (folder / "masks").mkdir()
    cams = []
    for k, number in enumerate(record["frame_numbers"]):
        frame = seq.frames[number_to_index[number]]
        name = f"{k}_frame{number:06d}"  # sorted by name: the evaluation's order
        shutil.copy(SAMPLE / frame.image_path, folder / "photos" / f"{name}.jpg")
        shutil.copy(SAMPLE / frame.mask_path, folder / "masks" / f"{name}.png")
        cams.append({"file": f"{name}.jpg", "K": seq.K[number_to_index[number]].tolist()})
    (folder / "K.json").write_text(json.dumps({"cameras": cams}))
    return seq


@pytest.mark.parametrize("method", ["sparsepose", "identity"])
def test_predict_scores_what_evaluate_scores_on_the_same_frames(evaluated, tmp_path, method):
    record = evaluated[method]
    frames_as_photos(record, tmp_path)
    seed = problem_seed(0, record["category"], record["sequence"], 5)
    poses = predict_folder(
        tmp_path / "photos",
        method,
        intrinsics=tmp_path / "K.json",
        masks=tmp_path / "masks",
        seed=seed,
    )
    R_gt = torch.tensor(record["R_gt"], dtype=torch.float64)
    t_gt = torch.tensor(record["t_gt"], dtype=torch.float64)
    ours = camera_metrics(poses.R, poses.t, R_gt, t_gt)
    for key in METRICS:
        assert ours[key] == pytest.approx(record[key], abs=1e-9), key
    # the very poses, not only their scores
    assert torch.allclose(poses.R, torch.tensor(record["R"], dtype=torch.float64), atol=1e-4)
    assert torch.allclose(poses.t, torch.tensor(record["t"], dtype=torch.float64), atol=1e-4)
    assert poses.guesses == []


def test_the_field_of_view_gives_the_same_poses_as_the_true_K(evaluated, tmp_path):
    record = evaluated["sparsepose"]
    seq = frames_as_photos(record, tmp_path)
    fx = float(seq.K[0, 0, 0])
    fov = 2 * torch.rad2deg(torch.atan(torch.tensor(32.0 / fx))).item()  # 64 px wide
    seed = problem_seed(0, record["category"], record["sequence"], 5)
    a = predict_folder(
        tmp_path / "photos", "sparsepose", fov=fov, masks=tmp_path / "masks", seed=seed
    )
    assert a.cameras[0].K[0, 0].item() == pytest.approx(fx, rel=1e-6)
    assert torch.allclose(a.R, torch.tensor(record["R"], dtype=torch.float64), atol=1e-4)


def test_the_default_method_is_one_named_constant():
    assert inspect.signature(predict_folder).parameters["method"].default == DEFAULT_METHOD
    parser = build_parser()
    args = parser.parse_args(["predict", "x", "--out", "o"])
    assert args.method == DEFAULT_METHOD
    from sparsepose_lite.baselines import method_info

    assert method_info(DEFAULT_METHOD).needs_checkpoint  # a learned method


def test_options_a_method_does_not_use_are_noted(photo_folder, tmp_path):
    (tmp_path / "masks").mkdir()
    for p in photo_folder.iterdir():
        shutil.copy(p, tmp_path / "masks")
    with pytest.warns(UserWarning, match="--checkpoint is not used by the method identity"):
        poses = predict_folder(
            photo_folder, "identity", fov=60.0, checkpoint="x.pt", masks=tmp_path / "masks"
        )
    assert [n.split(" is not used")[0] for n in poses.notes] == ["--checkpoint", "--masks"]


def _rendered_photos(folder, category, seed, background):
    """Five frames around one world sequence, as 64 px PNGs; their focal length in pixels."""
    import numpy as np
    from PIL import Image

    from sparsepose_lite.world import make_sequence

    out = make_sequence(category, seed, 100, 64, background=background).render([0, 25, 50, 75, 99])
    folder.mkdir()
    for k, rgb in enumerate(out["rgb"]):
        pixels = (rgb.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
        Image.fromarray(pixels).save(folder / f"{k}.png")
    return float(out["K"][0, 0, 0])


@pytest.mark.parametrize(
    "category, seed, background, warns",
    [("couch", 1000, "world", False), ("wineglass", 1003, "plain", True)],
)
def test_the_search_warns_when_it_finds_no_ground(
    tmp_path, capsys, category, seed, background, warns
):
    from sparsepose_lite.cli import main

    photos, out = tmp_path / "photos", tmp_path / "out"
    focal = _rendered_photos(photos, category, seed, background)
    rc = main(["predict", str(photos), "--method", "search", "--focal-px", str(focal)]
              + ["--out", str(out)])  # fmt: skip
    warned = [ln for ln in capsys.readouterr().err.splitlines() if "ground search" in ln]
    cameras = json.loads((out / "cameras.json").read_text())
    assert rc == 0 and len(cameras["info"]["agreement"]) == 5
    flagged = [c for c in cameras["cameras"] if "warning" in c]
    # the confidence is the agreement clipped to [0, 1], flagged where the search warns
    agreement = cameras["info"]["agreement"]
    assert [c["confidence"] for c in cameras["cameras"]] == [min(max(a, 0), 1) for a in agreement]
    assert [c["flagged"] for c in cameras["cameras"]] == [
        ("warning" in c) for c in cameras["cameras"]
    ]
    if warns:
        assert len(warned) == 1 and warned[0].startswith("sparsepose-lite predict: warning: the")
        assert "found no ground to match" in warned[0]
        assert [n for n in cameras["notes"] if "found no ground" in n]
        assert len(flagged) == 5 and "matched no other photo's ground" in flagged[0]["warning"]
    else:
        assert not warned and not flagged and min(cameras["info"]["agreement"]) > 0.5
