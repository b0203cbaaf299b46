"""CO3D format: encodings, schema, cameras, and every kind of bad input."""

from __future__ import annotations

import gzip
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from sparsepose_lite.camera_conversions import pytorch3d_from_opencv
from sparsepose_lite.cameras import look_at, project
from sparsepose_lite.data import co3d
from sparsepose_lite.data.dataset import CO3DDataset

from . import dot_world

# ----------------------------------------------------------------------------- encodings


def test_depth_png_holds_float16_bits(tmp_path):
    # 1.0 in float16 is 0x3C00 = 15360, 2.5 is 0x4100 = 16640: the PNG's uint16 values are these
    p = tmp_path / "d.png"
    co3d.atomic_write_bytes(p, co3d.encode_depth(np.array([[1.0, 2.5], [0.0, np.inf]])))
    from PIL import Image

    raw = np.array(Image.open(p), dtype=np.uint16)
    assert raw.tolist() == [[15360, 16640], [0, 0]]
    assert co3d.load_depth(p).tolist() == [[1.0, 2.5], [0.0, 0.0]]
    assert co3d.load_depth(p, scale_adjustment=2.0).tolist() == [[2.0, 5.0], [0.0, 0.0]]


def test_depth_round_trip_float16_precision(tmp_path):
    d = np.random.default_rng(0).uniform(0.5, 20.0, (16, 24)).astype(np.float32)
    p = tmp_path / "d.png"
    co3d.atomic_write_bytes(p, co3d.encode_depth(d, scale_adjustment=0.5))
    back = co3d.load_depth(p, 0.5)
    assert back.shape == d.shape
    assert np.abs(back / d - 1).max() < 1e-3  # float16 has a 2^-11 relative step


def test_depth_beyond_float16_raises():
    with pytest.raises(ValueError, match="float16"):
        co3d.encode_depth(np.full((2, 2), 1e6))


def test_mask_and_image_round_trip(tmp_path):
    m = np.array([[0.0, 1.0], [0.5, 0.2]])
    co3d.atomic_write_bytes(tmp_path / "m.png", co3d.encode_mask(m))
    assert np.allclose(co3d.load_mask(tmp_path / "m.png"), np.round(m * 255) / 255)
    rgb = np.random.default_rng(1).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    co3d.atomic_write_bytes(tmp_path / "i.png", co3d.encode_image(rgb, "png"))
    assert (co3d.load_image(tmp_path / "i.png") == rgb).all()


def test_jgz_is_deterministic_and_gzip_json(tmp_path):
    obj = [{"b": 1, "a": [1.5, None]}]
    co3d.write_jgz(tmp_path / "x.jgz", obj)
    first = (tmp_path / "x.jgz").read_bytes()
    co3d.write_jgz(tmp_path / "x.jgz", obj)
    assert (tmp_path / "x.jgz").read_bytes() == first
    assert first[4:8] == b"\0\0\0\0"  # gzip mtime field is zero
    with gzip.open(tmp_path / "x.jgz", "rt") as f:
        assert json.load(f) == obj


def test_frame_relpaths_follow_co3d():
    p = co3d.frame_relpaths("apple", "110_13051_23361", 7, "jpg")
    assert p["image"] == "apple/110_13051_23361/images/frame000007.jpg"
    assert p["mask"] == "apple/110_13051_23361/masks/frame000007.png"
    assert p["depth"] == "apple/110_13051_23361/depths/frame000007.jpg.geometric.png"
    assert p["depth_mask"] == "apple/110_13051_23361/depth_masks/frame000007.png"


# ----------------------------------------------------------------------------- fixtures


def _cameras(n: int, H: int, W: int):
    ang = torch.linspace(0, 2.0, n, dtype=torch.float64)
    eye = torch.stack([3 * torch.cos(ang), 3 * torch.sin(ang), torch.full_like(ang, 1.0)], -1)
    R, t = look_at(eye, torch.zeros(3, dtype=torch.float64))
    K = torch.tensor(
        [[60.0, 0, W / 2 - 0.5], [0, 62.0, H / 2 + 1.0], [0, 0, 1]], dtype=torch.float64
    ).expand(n, 3, 3)
    return K, R, t


def write_fixture(
    root: Path,
    n: int = 4,
    H: int = 40,
    W: int = 56,
    fmt: str = "ndc_isotropic",
    edit=None,
    category: str = "apple",
    seq: str = "110_13051_23361",
) -> tuple:
    """A one-sequence CO3D category written by hand; ``edit(entries)`` may break it first."""
    K, R, t = _cameras(n, H, W)
    Rp, Tp, fp, pp = pytorch3d_from_opencv(K, R, t, (H, W), fmt)
    entries = []
    yy, xx = np.mgrid[:H, :W]
    for i in range(n):
        rel = co3d.frame_relpaths(category, seq, i + 1, "jpg")
        rgb = np.stack([xx * 4 % 256, yy * 5 % 256, np.full_like(xx, 40 * i)], -1).astype(np.uint8)
        mask = ((xx - W / 2) ** 2 + (yy - H / 2) ** 2 < (H / 3) ** 2).astype(np.float32)
        co3d.atomic_write_bytes(root / rel["image"], co3d.encode_image(rgb, "jpg"))
        co3d.atomic_write_bytes(root / rel["mask"], co3d.encode_mask(mask))
        co3d.atomic_write_bytes(root / rel["depth"], co3d.encode_depth(np.full((H, W), 2.0)))
        entries.append(
            co3d.make_frame_annotation(
                seq,
                i + 1,
                i / 30,
                rel["image"],
                (H, W),
                Rp[i],
                Tp[i],
                fp[i],
                pp[i],
                fmt,
                mask_path=rel["mask"],
                mask_mass=co3d.mask_mass(mask),
                depth_path=rel["depth"],
            )
        )
    if edit is not None:
        edit(entries)
    co3d.write_jgz(root / category / co3d.FRAME_ANNOTATIONS, entries)
    co3d.write_jgz(
        root / category / co3d.SEQUENCE_ANNOTATIONS, [co3d.make_sequence_annotation(seq, category)]
    )
    return K, R, t


@pytest.mark.parametrize("fmt", co3d.INTRINSICS_FORMATS)
def test_cameras_read_back_exactly(tmp_path, fmt):
    K, R, t = write_fixture(tmp_path, fmt=fmt)
    (s,) = co3d.load_category(tmp_path, "apple")
    assert s.sequence_name == "110_13051_23361" and len(s) == 4
    assert (
        torch.allclose(s.K, K, atol=1e-9)
        and torch.allclose(s.R, R, atol=1e-12)
        and torch.allclose(s.t, t, atol=1e-12)
    )


def test_hand_worked_pytorch3d_viewpoint(tmp_path):
    # PyTorch3D camera R = I, T = (0, 0, 3), f = 2 (NDC), p = (0.1, 0), image 100 x 200 (H x W),
    # ndc_isotropic: s = 50 px per NDC unit -> fx = fy = 100; NDC 0 is the image centre, which
    # is ((200 - 1) / 2, (100 - 1) / 2) = (99.5, 49.5) on OpenCV's grid (top-left pixel centre at
    # (0, 0)), so cx = 99.5 - 0.1 * 50 = 94.5, cy = 49.5; OpenCV axes flip x and y:
    # R = diag(-1, -1, 1), t = (0, 0, 3).
    def edit(entries):
        entries[:] = entries[:1]
        entries[0]["image"]["size"] = [100, 200]
        entries[0]["viewpoint"].update(
            R=np.eye(3).tolist(), T=[0, 0, 3], focal_length=[2, 2], principal_point=[0.1, 0]
        )

    write_fixture(tmp_path, n=1, edit=edit)
    (s,) = co3d.load_category(tmp_path, "apple")
    assert s.K[0].tolist() == [[100, 0, 94.5], [0, 100, 49.5], [0, 0, 1]]
    assert s.R[0].tolist() == [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]
    assert s.t[0].tolist() == [0, 0, 3]


@pytest.mark.parametrize("fmt", co3d.INTRINSICS_FORMATS)
def test_principal_point_at_ndc_zero_is_the_image_centre(tmp_path, fmt):
    # 80 x 64 (W x H), principal point at NDC 0: the centre of the image, between pixels 39 and
    # 40 across and 31 and 32 down, so cx = (80 - 1) / 2 = 39.5 and cy = (64 - 1) / 2 = 31.5
    # in either format (not 40 and 32, the centre on a grid whose origin is the image corner)
    def edit(entries):
        entries[:] = entries[:1]
        entries[0]["image"]["size"] = [64, 80]
        entries[0]["viewpoint"].update(principal_point=[0, 0], intrinsics_format=fmt)

    write_fixture(tmp_path, n=1, edit=edit)
    (s,) = co3d.load_category(tmp_path, "apple")
    assert (s.K[0, 0, 2].item(), s.K[0, 1, 2].item()) == (39.5, 31.5)


@pytest.mark.parametrize("fmt", co3d.INTRINSICS_FORMATS)
@pytest.mark.parametrize("hw", [(64, 80), (80, 64)])
def test_known_points_land_where_the_ray_caster_drew_them(tmp_path, fmt, hw):
    # dots on a plane, ray-cast through PyTorch3D's own NDC pixel grid from PyTorch3D cameras
    # (principal points off centre, fx != fy), written as CO3D annotations and read back by the
    # loader: each dot's centre, projected by the loaded OpenCV camera, lands on the centroid of
    # the dot's pixels (a camera off by half a pixel misses by 0.7 px)
    H, W = hw
    dot_world.write_pytorch3d_category(tmp_path, H, W, fmt)
    (s,) = co3d.load_category(tmp_path, "dots")
    annotations = co3d.read_jgz(tmp_path / "dots" / co3d.FRAME_ANNOTATIONS)
    for rec, entry, K_i, R_i, t_i in zip(s.frames, annotations, s.K, s.R, s.t, strict=True):
        mask = co3d.load_mask(tmp_path / rec.mask_path).astype(np.float64)
        uv = project(dot_world.DOTS, K_i, R_i, t_i)[0].numpy()
        assert dot_world.centroid_errors(mask, uv).max() < 0.05
        # the fixture agrees with itself: PyTorch3D's projection onto its grid, by hand
        vp = {k: torch.tensor(v, dtype=torch.float64) for k, v in entry["viewpoint"].items()
              if k != "intrinsics_format"}  # fmt: skip
        X = dot_world.DOTS @ vp["R"] + vp["T"]
        ndc = vp["focal_length"] * X[:, :2] / X[:, 2:] + vp["principal_point"]
        uv_p3d = torch.stack(dot_world.pixels_of_ndc(ndc[:, 0], ndc[:, 1], H, W, fmt), -1)
        assert dot_world.centroid_errors(mask, uv_p3d.numpy()).max() < 0.05


def test_set_lists_filter_frames(tmp_path):
    write_fixture(tmp_path)
    lists = {
        "train": [["110_13051_23361", 1, "x"], ["110_13051_23361", 3, "y"]],
        "val": [],
        "test": [["110_13051_23361", 2, "z"]],
    }
    co3d.write_json(tmp_path / "apple" / "set_lists" / "set_lists_fewview_dev.json", lists)
    (s,) = co3d.load_category(tmp_path, "apple", "fewview_dev", ("train",))
    assert [f.frame_number for f in s.frames] == [1, 3]
    with pytest.raises(FileNotFoundError, match="set_lists_other.json"):
        co3d.load_category(tmp_path, "apple", "other")


# ----------------------------------------------------------------------------- bad input


def test_missing_root_and_category(tmp_path):
    with pytest.raises(FileNotFoundError, match="dataset root not found"):
        CO3DDataset(tmp_path / "nope")
    write_fixture(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"categories \['pear'\]"):
        CO3DDataset(tmp_path, categories=["pear"])


def test_missing_sequence_annotations(tmp_path):
    write_fixture(tmp_path)
    (tmp_path / "apple" / co3d.SEQUENCE_ANNOTATIONS).unlink()
    with pytest.raises(FileNotFoundError, match="sequence_annotations.jgz"):
        co3d.load_category(tmp_path, "apple")


def test_corrupt_annotation_file(tmp_path):
    write_fixture(tmp_path)
    (tmp_path / "apple" / co3d.FRAME_ANNOTATIONS).write_bytes(b"not gzip at all")
    with pytest.raises(ValueError, match=r"frame_annotations.jgz: not a readable gzip JSON"):
        co3d.load_category(tmp_path, "apple")


def test_frame_without_viewpoint_is_skipped_with_warning(tmp_path):
    write_fixture(tmp_path, edit=lambda e: e[1].update(viewpoint=None))
    with pytest.warns(UserWarning, match=r"frame 2\): no viewpoint .*skipped"):
        (s,) = co3d.load_category(tmp_path, "apple")
    assert [f.frame_number for f in s.frames] == [1, 3, 4]


def test_unknown_intrinsics_format_names_file_and_field(tmp_path):
    write_fixture(tmp_path, edit=lambda e: e[2]["viewpoint"].update(intrinsics_format="pixels"))
    with pytest.raises(
        ValueError,
        match=r"frame_annotations.jgz \(sequence '110_13051_23361', frame 3\): "
        r"unknown viewpoint.intrinsics_format 'pixels'",
    ):
        co3d.load_category(tmp_path, "apple")


def test_missing_and_malformed_viewpoint_fields(tmp_path):
    write_fixture(tmp_path, edit=lambda e: e[0]["viewpoint"].pop("focal_length"))
    with pytest.raises(ValueError, match=r"frame 1\): missing field viewpoint.focal_length"):
        co3d.load_category(tmp_path, "apple")
    write_fixture(tmp_path, edit=lambda e: e[0]["viewpoint"].update(T=[0, 1]))
    with pytest.raises(ValueError, match=r"viewpoint.T must have shape \(3,\)"):
        co3d.load_category(tmp_path, "apple")
    write_fixture(tmp_path, edit=lambda e: e[0]["viewpoint"].update(R=(2 * np.eye(3)).tolist()))
    with pytest.raises(ValueError, match="viewpoint.R is not a rotation"):
        co3d.load_category(tmp_path, "apple")
    write_fixture(tmp_path, edit=lambda e: e[0]["viewpoint"].update(focal_length=[0.0, 1.0]))
    with pytest.raises(ValueError, match="viewpoint.focal_length must be positive"):
        co3d.load_category(tmp_path, "apple")
    write_fixture(tmp_path, edit=lambda e: e[0]["viewpoint"].update(T=[0, float("nan"), 1]))
    with pytest.raises(ValueError, match="viewpoint.T holds non-finite"):
        co3d.load_category(tmp_path, "apple")


def test_missing_image_file_named(tmp_path):
    write_fixture(tmp_path)
    (tmp_path / "apple/110_13051_23361/images/frame000002.jpg").unlink()
    with pytest.raises(
        FileNotFoundError, match=r"frame000002.jpg: image file not found \(field image.path"
    ):
        CO3DDataset(tmp_path, num_views=2, image_size=16)


def test_corrupt_image_named_at_load(tmp_path):
    write_fixture(tmp_path, n=2)
    (tmp_path / "apple/110_13051_23361/images/frame000001.jpg").write_bytes(b"\xff\xd8garbage")
    ds = CO3DDataset(tmp_path, num_views=2, image_size=16, mode="eval")
    with pytest.raises(
        ValueError,
        match=r"frame000001.jpg: corrupt or unreadable image \(annotation field image.path\)",
    ):
        ds[0]


def test_image_size_mismatch_is_an_error_not_wrong_cameras(tmp_path):
    write_fixture(tmp_path, n=2, edit=lambda e: e[0]["image"].update(size=[41, 56]))
    ds = CO3DDataset(tmp_path, num_views=2, image_size=16, mode="eval")
    with pytest.raises(ValueError, match="image.size"):
        ds[0]


def test_empty_masks_skipped_like_co3d(tmp_path):
    write_fixture(tmp_path, edit=lambda e: e[3]["mask"].update(mass=0.0))
    with pytest.warns(UserWarning, match="empty mask"):
        (s,) = co3d.load_category(tmp_path, "apple")
    assert len(s) == 3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (s,) = co3d.load_category(tmp_path, "apple", remove_empty_masks=False)
    assert len(s) == 4


def test_frame_of_unlisted_sequence(tmp_path):
    write_fixture(tmp_path, edit=lambda e: e[0].update(sequence_name="ghost"))
    with pytest.raises(ValueError, match="'ghost', which sequence_annotations.jgz does not list"):
        co3d.load_category(tmp_path, "apple")


def test_missing_mask_and_depth_files_named_at_load(tmp_path):
    write_fixture(tmp_path, n=2)
    (tmp_path / "apple/110_13051_23361/masks/frame000002.png").unlink()
    (tmp_path / "apple/110_13051_23361/depths/frame000001.jpg.geometric.png").unlink()
    ds = CO3DDataset(tmp_path, num_views=2, image_size=16, mode="eval")
    with pytest.raises(
        FileNotFoundError, match=r"frame000002.png: file not found \(annotation field mask.path\)"
    ):
        ds[0]
    ds = CO3DDataset(tmp_path, num_views=2, image_size=16, mode="eval", load_depth=True)
    ds.sequences[0].frames[1].mask_path = None  # no mask: the crop falls back to the full image
    with pytest.raises(
        FileNotFoundError, match=r"geometric.png: file not found \(annotation field depth.path\)"
    ):
        ds[0]
