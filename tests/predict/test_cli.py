"""``sparsepose-lite predict`` as a new user runs it, and every bad input: one line, exit 2,
nothing written."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sparsepose_lite.cli import main
from sparsepose_lite.predict import DEFAULT_METHOD
from sparsepose_lite.predict.exports import EXPORTS

from ..model.conftest import nan_model_checkpoint
from .conftest import write_photo


def run(capsys, *args):
    code = main(["predict", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err.strip().splitlines()


def test_a_folder_of_plain_photos_gives_every_export(robot_folder, tmp_path, capsys):
    code, out, err = run(capsys, robot_folder, "--fov", 50, "--out", tmp_path / "out")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(EXPORTS)
    assert out.startswith(f"{DEFAULT_METHOD} (shipped checkpoint): 5 of 5 photos placed")
    assert "frame000009.jpg" in out and "wrote" in out
    # the one guess, said in one line and recorded
    assert err == [
        "sparsepose-lite predict: warning: no --masks: each photo is cropped to its centred "
        "square, on the guess that the object fills the middle of every photo (give --masks DIR "
        "for crops around the object)"
    ]
    cams = json.loads((tmp_path / "out" / "cameras.json").read_text())
    assert cams["method"] == DEFAULT_METHOD and len(cams["guesses"]) == 1
    assert cams["checkpoint"]["shipped"] is True
    # each camera's confidence, flagged below the threshold (the pose kept), said on the terminal
    threshold = cams["confidence"]["threshold"]
    assert 0 < threshold < 1 and "reference passes" in cams["confidence"]["meaning"]
    assert all(0 <= c["confidence"] <= 1 for c in cams["cameras"])
    assert all(c["flagged"] == (c["confidence"] < threshold) for c in cams["cameras"])
    assert all(c["registered"] and c["R"] is not None for c in cams["cameras"])
    flagged = [Path(c["file"]).name for c in cams["cameras"] if c["flagged"]]
    assert flagged  # these five frames span most of the orbit: the passes disagree
    assert f"5 of 5 photos placed, {len(flagged)} flagged (confidence below {threshold:g})" in out
    assert out.count(" flagged  K from") == len(flagged)
    assert (
        f"flagged, probably wrong (their poses are kept in the files): {', '.join(flagged)}\n"
        in out
    )


@pytest.mark.parametrize("method", ["opencv", "colmap"])
def test_a_classical_method_runs_on_full_frames(robot_folder, tmp_path, capsys, method):
    pytest.importorskip({"opencv": "cv2", "colmap": "pycolmap"}[method])
    code, out, err = run(
        capsys, robot_folder, "--method", method, "--fov", 50, "--out", tmp_path / "out"
    )
    assert code == 0, err
    assert out.startswith(f"{method}: ") and err == []  # no crop, no guess
    assert "flagged" not in out and "confidence" not in out
    cams = json.loads((tmp_path / "out" / "cameras.json").read_text())
    assert cams["method"] == method and cams["checkpoint"] is None
    assert cams["confidence"] is None and not any("confidence" in c for c in cams["cameras"])


def test_mixed_sizes_are_allowed_each_with_its_K(tmp_path, capsys):
    write_photo(tmp_path / "in" / "a.png", size=(48, 64))
    write_photo(tmp_path / "in" / "b.png", size=(60, 40))
    code, _, err = run(
        capsys, tmp_path / "in", "--method", "identity", "--fov", 90, "--out", tmp_path / "out"
    )
    assert code == 0 and any("photos of different sizes: each has its own K" in e for e in err)
    K = [c["K"] for c in json.loads((tmp_path / "out" / "cameras.json").read_text())["cameras"]]
    assert K[0][0][0] == pytest.approx(32.0) and K[1][0][0] == pytest.approx(20.0)
    assert (K[0][0][2], K[1][1][2]) == (31.5, 29.5)


def test_a_very_large_photo_is_downscaled_first_and_keeps_its_own_K(tmp_path, capsys):
    write_photo(tmp_path / "in" / "big.jpg", size=(2400, 4100))  # past 2048: by 3
    write_photo(tmp_path / "in" / "small.jpg", size=(240, 410))
    code, _, err = run(capsys, tmp_path / "in", "--fov", 60, "--out", tmp_path / "out")
    assert code == 0
    note = "downscaled before anything else (big.jpg by 3); K follows exactly"
    assert any(note in e for e in err)
    cams = json.loads((tmp_path / "out" / "cameras.json").read_text())["cameras"]
    assert (cams[0]["width"], cams[0]["height"]) == (4100, 2400)
    assert cams[0]["K"][0][2] == 2049.5  # the photo as stored, not the downscaled one


def corrupt(folder):
    write_photo(folder / "a.png")
    (folder / "b.jpg").write_bytes(b"\xff\xd8\xff\xe0 this is no JPEG")


def too_few(folder):
    write_photo(folder / "a.png")


def too_many(folder):
    for i in range(17):
        write_photo(folder / f"p{i:02d}.png", size=(8, 8))


def two_photos(folder):
    write_photo(folder / "a.png")
    write_photo(folder / "c.png", seed=1)


def tiny_photos(folder):
    write_photo(folder / "a.png", size=(2, 2))
    write_photo(folder / "c.png", size=(2, 2), seed=1)


def no_images(folder):
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("no photos")


@pytest.mark.parametrize(
    "make, options, message",
    [
        (corrupt, ["--fov", "50"], "b.jpg: not a readable image"),
        (too_few, ["--fov", "50"], "got 1 photo; poses need at least 2"),
        (too_many, ["--fov", "50"], "got 17 photos; give at most 16"),
        (no_images, ["--fov", "50"], "no images in this folder"),
        (
            tiny_photos,
            ["--fov", "50"],
            "a.png: 2x2 pixels: below the smallest image side the model takes, 16 pixels",
        ),  # fmt: skip
        (two_photos, ["--fov", "50", "--method", "nope"], "unknown method 'nope'"),
        (two_photos, ["--fov", "0"], "--fov: expected degrees between 0 and 180"),
        (
            two_photos,
            [],
            "a.png: no focal length in its EXIF, so its intrinsics are unknown; "
            "give the horizontal field of view, --fov DEG",
        ),
        (two_photos, ["--fov", "50", "--masks", "nowhere"], "--masks nowhere: no such folder"),
        (two_photos, ["--intrinsics", "nowhere.json"], "nowhere.json: file not found"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_leaves_earlier_files_whole(
    robot_folder, tmp_path, capsys, monkeypatch, make, options, message
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    assert run(capsys, robot_folder, "--method", "identity", "--fov", 50, "--out", out)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    make(tmp_path / "in")
    code, stdout, err = run(capsys, tmp_path / "in", *options, "--out", out)
    assert code == 2 and stdout == ""
    assert len(err) == 1 and err[0].startswith("sparsepose-lite predict: error: ")
    assert message in err[0] and "Traceback" not in err[0]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize(
    "where, problem", [("file", "exists and is not a folder"), ("file/run", "is a file")]
)
def test_an_out_that_cannot_be_a_folder_is_refused_first(
    photo_folder, tmp_path, capsys, where, problem
):
    (tmp_path / "file").write_text("x")
    code, out, err = run(capsys, photo_folder, "--fov", 50, "--out", tmp_path / where)
    assert code == 2 and out == "" and len(err) == 1
    assert str(tmp_path / where) in err[0] and problem in err[0]


def test_masks_make_object_centred_crops_and_no_guess(robot_folder, tmp_path, capsys):
    from .conftest import ROBOT

    (tmp_path / "masks").mkdir()
    for p in robot_folder.iterdir():
        shutil.copy(ROBOT / "masks" / f"{p.stem}.png", tmp_path / "masks")
    code, _, err = run(
        capsys,
        robot_folder,
        "--fov",
        50,
        "--masks",
        tmp_path / "masks",
        "--method",
        "sparsepose",
        "--out",
        tmp_path / "out",
    )
    assert code == 0 and err == []
    cams = json.loads((tmp_path / "out" / "cameras.json").read_text())
    assert cams["guesses"] == [] and all(c["registered"] for c in cams["cameras"])


def test_an_exif_orientation_is_noted(tmp_path, capsys):
    for name in ("a.jpg", "b.jpg"):
        write_photo(tmp_path / "in" / name, exif={0xA405: 28, 0x0112: 6})
    code, _, err = run(capsys, tmp_path / "in", "--method", "identity", "--out", tmp_path / "o")
    assert code == 0 and any("EXIF orientation not applied (a.jpg, b.jpg)" in e for e in err)
    cams = json.loads((tmp_path / "o" / "cameras.json").read_text())["cameras"]
    assert cams[0]["intrinsics_from"] == "EXIF FocalLengthIn35mmFilm 28 mm"
    assert np.isclose(cams[0]["K"][0][0], 28 * 80 / np.hypot(36, 24))
    with Image.open(tmp_path / "o" / "cameras.png") as im:
        assert im.format == "PNG"


def test_out_is_never_the_photo_folder_and_a_second_run_reads_only_photos(tmp_path, capsys):
    for name in ("a.png", "b.png"):
        write_photo(tmp_path / "in" / name, seed=len(name))
    argv = [tmp_path / "in", "--method", "identity", "--fov", 90]
    for extra in ([], ["--force"]):  # --force does not make it safe
        code, _, err = run(capsys, *argv, "--out", tmp_path / "in", *extra)
        assert code == 2 and len(err) == 1, err
        assert err[0].startswith(f"sparsepose-lite predict: error: --out {tmp_path / 'in'}: is ")
        assert "the photo folder" in err[0] and "pick another --out" in err[0], err
    assert sorted(p.name for p in (tmp_path / "in").iterdir()) == ["a.png", "b.png"]
    # a subfolder of it is not read as photos: two runs into it see the same two photos
    for _ in range(2):
        code, _, err = run(capsys, *argv, "--out", tmp_path / "in" / "poses")
        assert code == 0, err
        cams = json.loads((tmp_path / "in" / "poses" / "cameras.json").read_text())
        assert [c["file"] for c in cams["cameras"]] == ["../a.png", "../b.png"]


def test_a_checkpoint_giving_non_finite_poses_is_refused(photo_folder, tmp_path, capsys):
    ckpt = nan_model_checkpoint(tmp_path / "nan.pt")
    out = tmp_path / "out"
    rc = main(
        ["predict", str(photo_folder), "--method", "sparsepose", "--fov", "50"]
        + ["--checkpoint", str(ckpt), "--out", str(out)]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith("sparsepose-lite predict: error: sparsepose: non-finite")
    assert "nan.pt: its weights are broken" in err[-1] and not (out / "cameras.json").exists()
