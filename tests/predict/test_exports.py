import json
import warnings

import numpy as np
import pytest
import torch
from PIL import Image

from sparsepose_lite.camera_conversions import opencv_from_colmap, opencv_from_opengl_c2w
from sparsepose_lite.cameras import look_at
from sparsepose_lite.predict import exports, predict_folder
from sparsepose_lite.predict.picture import frustum_scale, looked_at
from sparsepose_lite.predict.run import PhotoCamera, PredictedPoses

from .conftest import write_photo

IDENTITY_Q = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)


def made_poses(tmp_path, sizes=((48, 64), (48, 64), (48, 64)), registered=(True, True, True)):
    """Cameras on a circle looking at the origin, with distinct K, for photos of ``sizes``."""
    n = len(sizes)
    ang = torch.linspace(0, 1.5, n, dtype=torch.float64)
    eye = torch.stack([3 * torch.cos(ang), 3 * torch.sin(ang), torch.full_like(ang, 1.0)], -1)
    R, t = look_at(eye, torch.zeros(n, 3, dtype=torch.float64))
    cams = []
    for i, (H, W) in enumerate(sizes):
        path = write_photo(tmp_path / "photos" / f"p{i}.png", size=(H, W), seed=i)
        K = torch.tensor(
            [[50.0 + i, 0, (W - 1) / 2 + i], [0, 51.0, (H - 1) / 2], [0, 0, 1]], dtype=torch.float64
        )
        cams.append(PhotoCamera(path, (H, W), K, R[i], t[i], registered[i], "test"))
    thumbs = [np.zeros((8, 10, 3), np.uint8) for _ in sizes]
    return PredictedPoses(cams, "test-method", ["a guess"], ["a note"], thumbnails=thumbs)


def test_pycolmap_loads_the_model_with_our_cameras(tmp_path):
    pycolmap = pytest.importorskip("pycolmap")
    poses = made_poses(tmp_path, registered=(True, False, True))
    out = tmp_path / "out"
    exports.write_exports(poses, out)
    rec = pycolmap.Reconstruction(str(out))
    assert sorted(im.name for im in rec.images.values()) == ["p0.png", "p2.png"]
    for im in rec.images.values():
        i = int(im.name[1])
        cam = rec.cameras[im.camera_id]
        assert (cam.width, cam.height) == (64, 48)
        pose = im.cam_from_world()
        xyzw = torch.tensor(np.asarray(pose.rotation.quat), dtype=torch.float64)
        K, R, t = opencv_from_colmap(
            xyzw[[3, 0, 1, 2]], torch.tensor(np.asarray(pose.translation)), torch.tensor(cam.params)
        )
        assert torch.allclose(K, poses.cameras[i].K, atol=1e-9)
        assert torch.allclose(R, poses.cameras[i].R, atol=1e-9)
        assert torch.allclose(t, poses.cameras[i].t, atol=1e-9)


def test_transforms_json_round_trips_through_the_converters(tmp_path):
    poses = made_poses(tmp_path, sizes=((48, 64), (40, 30), (48, 64)))
    out = tmp_path / "out"
    exports.write_exports(poses, out)
    data = json.loads((out / "transforms.json").read_text())
    assert data["camera_model"] == "OPENCV" and "fl_x" not in data  # sizes differ: per frame
    assert len(data["frames"]) == 3
    for i, frame in enumerate(data["frames"]):
        cam = poses.cameras[i]
        assert (out / frame["file_path"]).resolve() == cam.file.resolve()
        R, t = opencv_from_opengl_c2w(torch.tensor(frame["transform_matrix"], dtype=torch.float64))
        assert torch.allclose(R, cam.R, atol=1e-12) and torch.allclose(t, cam.t, atol=1e-12)
        params = torch.tensor([frame[k] for k in ("fl_x", "fl_y", "cx", "cy")], dtype=torch.float64)
        K, _, _ = opencv_from_colmap(IDENTITY_Q, torch.zeros(3, dtype=torch.float64), params)
        assert torch.allclose(K, cam.K, atol=1e-12) and (frame["w"], frame["h"]) == cam.size[::-1]
    # nerfstudio's grid: the centre of the top-left pixel is (0.5, 0.5)
    assert data["frames"][0]["cx"] == pytest.approx(31.5 + 0.5)


def test_shared_intrinsics_sit_at_the_top_and_unplaced_photos_are_left_out(tmp_path):
    poses = made_poses(tmp_path, registered=(True, True, False))
    for i, c in enumerate(poses.cameras):  # one K for all
        poses.cameras[i] = PhotoCamera(
            c.file, c.size, poses.cameras[0].K, c.R, c.t, c.registered, c.intrinsics_from
        )
    out = tmp_path / "out"
    exports.write_exports(poses, out)
    data = json.loads((out / "transforms.json").read_text())
    assert (data["fl_x"], data["w"], data["h"]) == (50.0, 64, 48) and len(data["frames"]) == 2
    assert "fl_x" not in data["frames"][0]
    cams = json.loads((out / "cameras.json").read_text())
    assert cams["method"] == "test-method" and cams["guesses"] == ["a guess"]
    assert [c["registered"] for c in cams["cameras"]] == [True, True, False]
    assert cams["cameras"][2]["R"] is None and cams["cameras"][2]["K"] is not None
    R1 = torch.tensor(cams["cameras"][1]["R"], dtype=torch.float64)
    assert torch.allclose(R1, poses.cameras[1].R)


def test_cameras_json_reads_back_as_an_intrinsics_file(photo_folder, tmp_path):
    first = predict_folder(photo_folder, "identity", focal_px=77.0, out=tmp_path / "a")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        again = predict_folder(photo_folder, "identity", intrinsics=tmp_path / "a" / "cameras.json")
    assert torch.equal(again.K, first.K) and first.K[0, 0, 0] == 77.0


def test_the_picture_is_a_png_and_its_geometry(tmp_path):
    poses = made_poses(tmp_path, registered=(True, False, True))
    png = exports.write_exports(poses, tmp_path / "out")[-1]
    with Image.open(png) as im:
        assert im.format == "PNG" and min(im.size) > 100
    assert frustum_scale(np.zeros((4, 3))) == 0.3  # all in one place: a fixed size
    R, t = poses.R.numpy(), poses.t.numpy()
    assert np.allclose(looked_at(R, t), 0.0, atol=1e-9)  # they look at the origin
    assert looked_at(np.stack([np.eye(3)] * 2), np.array([[0.0, 0, 1], [1.0, 0, 1]])) is None


def test_a_failed_export_leaves_the_earlier_files_whole(tmp_path, monkeypatch):
    poses = made_poses(tmp_path)
    out = tmp_path / "out"
    exports.write_exports(poses, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    poses.cameras[0] = PhotoCamera(
        poses.cameras[0].file, (48, 64), poses.cameras[0].K, poses.cameras[1].R, poses.cameras[1].t
    )

    def broken(_):
        raise RuntimeError("the picture failed")

    monkeypatch.setattr(exports, "cameras_png", broken)
    with pytest.raises(RuntimeError):
        exports.write_exports(poses, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(before) == sorted(exports.EXPORTS)


def test_cameras_json_holds_each_confidence_and_flag_and_keeps_flagged_poses(tmp_path):
    from dataclasses import replace

    from sparsepose_lite.predict.cli import describe

    poses = made_poses(tmp_path)
    poses.cameras = [
        replace(c, confidence=conf, flagged=conf < 0.5)
        for c, conf in zip(poses.cameras, (1.0, 0.25, 0.75), strict=True)
    ]
    poses.confidence_threshold = 0.5
    out = tmp_path / "out"
    exports.write_exports(poses, out)
    cams = json.loads((out / "cameras.json").read_text())
    assert cams["confidence"]["threshold"] == 0.5 and "synthetic" in cams["confidence"]["flagged"]
    assert [(c["confidence"], c["flagged"]) for c in cams["cameras"]] == [
        (1.0, False), (0.25, True), (0.75, False)
    ]  # fmt: skip
    assert cams["cameras"][1]["registered"] and cams["cameras"][1]["R"] is not None
    assert len(json.loads((out / "transforms.json").read_text())["frames"]) == 3
    assert "p1.png" in (out / "images.txt").read_text()
    lines = describe(poses)
    assert lines[0] == "test-method: 3 of 3 photos placed, 1 flagged (confidence below 0.5)"
    assert "confidence 0.25  flagged  K from test" in lines[2]
    assert lines[-1] == "flagged, probably wrong (their poses are kept in the files): p1.png"


def test_a_method_without_confidence_writes_none_and_prints_no_flags(tmp_path):
    from sparsepose_lite.predict.cli import describe

    poses = made_poses(tmp_path)
    cams = exports.cameras_json(poses, tmp_path)
    assert cams["confidence"] is None and not any("flagged" in c for c in cams["cameras"])
    lines = describe(poses)
    assert lines[0] == "test-method: 3 of 3 photos placed" and len(lines) == 4
