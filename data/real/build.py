"""Rebuild this benchmark's CO3D-format folders from its sources (see README.md).

    python data/real/build.py SOURCES OUT

``SOURCES`` holds one folder per capture (``apple``, ``fox``, ``kitchen``, ``statue``) with the
source's photos and, for each capture, its reference: ``gt_cameras.npz`` (the CO3D annotation
PoseDiffusion ships with its apple frames), ``transforms.json`` (instant-ngp's COLMAP poses of
its fox) or ``ref.json`` (pycolmap over every photo, written by :func:`colmap_reference`:
``python data/real/build.py --colmap PHOTOS WORKDIR LONG_SIDE``).
Each photo is stored as a JPEG whose longer side is ``LONG_SIDE`` pixels, with its camera in
CO3D's annotation format (PyTorch3D, ``ndc_isotropic``); frames without a reference pose are
left out.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pycolmap
import torch
from PIL import Image

from sparsepose_lite.camera_conversions import (
    opencv_from_colmap,
    opencv_from_opengl_c2w,
    opencv_from_pytorch3d,
    pytorch3d_from_opencv,
)
from sparsepose_lite.data import co3d

LONG_SIDE = 512
JPEG_QUALITY = 88


def _photos(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))


def _scaled_K(K: torch.Tensor, s_x: float, s_y: float) -> torch.Tensor:
    """Pixel intrinsics of an image resized by ``(s_x, s_y)`` (pixel centres at integers)."""
    K = K.clone()
    K[0, 0], K[0, 2] = K[0, 0] * s_x, (K[0, 2] + 0.5) * s_x - 0.5
    K[1, 1], K[1, 2] = K[1, 1] * s_y, (K[1, 2] + 0.5) * s_y - 0.5
    return K


def reference(folder: Path) -> dict[str, tuple]:
    """``{photo stem: (K, R, t, (H, W))}``: OpenCV cameras of the photos that have one, K for
    the size ``(H, W)`` it was made at."""
    photos = _photos(folder)
    f64 = torch.float64
    if (folder / "gt_cameras.npz").is_file():  # CO3D annotation (PyTorch3D, full frame)
        d = np.load(folder / "gt_cameras.npz")
        n = len(photos)
        W, H = Image.open(photos[0]).size
        K, R, t = opencv_from_pytorch3d(
            torch.tensor(d["gtR"], dtype=f64), torch.tensor(d["gtT"], dtype=f64),
            torch.tensor(d["gtFL"], dtype=f64), torch.zeros(n, 2, dtype=f64), (H, W),
        )  # fmt: skip
        return {p.stem: (K[i], R[i], t[i], (H, W)) for i, p in enumerate(photos)}
    if (folder / "transforms.json").is_file():  # instant-ngp / NeRF: OpenGL camera-to-world
        d = json.loads((folder / "transforms.json").read_text())
        K = torch.tensor(
            [[d["fl_x"], 0, d["cx"] - 0.5], [0, d["fl_y"], d["cy"] - 0.5], [0, 0, 1]], dtype=f64
        )
        out = {}
        for fr in d["frames"]:
            R, t = opencv_from_opengl_c2w(torch.tensor(fr["transform_matrix"], dtype=f64))
            out[Path(fr["file_path"]).stem] = (K, R, t, (int(d["h"]), int(d["w"])))
        return out
    ref = json.loads((folder / "ref.json").read_text())  # pycolmap
    out = {}
    for name, fr in ref["frames"].items():
        K, R, t = opencv_from_colmap(
            torch.tensor(fr["qwxyz"], dtype=f64), torch.tensor(fr["t"], dtype=f64),
            torch.tensor(fr["params"], dtype=f64),
        )  # fmt: skip
        out[Path(name).stem] = (K, R, t, (fr["wh"][1], fr["wh"][0]))
    return out


def colmap_reference(photos: Path, work: Path, long_side: int = 640, seed: int = 0) -> dict:
    """pycolmap over every photo of ``photos`` at ``long_side`` px: SIFT, exhaustive matching,
    incremental mapping with one shared ``SIMPLE_PINHOLE`` camera whose focal length is
    refined; the largest model's poses go to ``work/ref.json`` (and are returned)."""
    img_dir = work / "images"
    img_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for f in _photos(photos):
        im = Image.open(f).convert("RGB")
        s = long_side / max(im.size)
        im.resize((round(im.size[0] * s), round(im.size[1] * s)), Image.LANCZOS).save(
            img_dir / f"{f.stem}.png"
        )
        names.append(f"{f.stem}.png")
    db = work / "database.db"
    db.unlink(missing_ok=True)
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "SIMPLE_PINHOLE"
    cpu = pycolmap.Device.cpu
    pycolmap.extract_features(
        db, img_dir, image_names=names, camera_mode=pycolmap.CameraMode.SINGLE,
        reader_options=reader, device=cpu,
    )  # fmt: skip
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = seed
    pycolmap.match_exhaustive(db, verification_options=verification, device=cpu)
    opts = pycolmap.IncrementalPipelineOptions()
    opts.min_model_size, opts.random_seed, opts.extract_colors = 2, seed, False
    opts.ba_refine_principal_point = False
    (work / "sparse").mkdir(exist_ok=True)
    models = pycolmap.incremental_mapping(db, img_dir, work / "sparse", options=opts)
    best = max(models.values(), key=lambda r: r.num_reg_images())
    frames = {}
    for image in best.images.values():
        if image.has_pose:
            pose, cam = image.cam_from_world(), best.cameras[image.camera_id]
            x, y, z, w = (float(q) for q in pose.rotation.quat)
            frames[image.name] = {
                "qwxyz": [w, x, y, z], "t": [float(v) for v in pose.translation],
                "params": [float(v) for v in cam.params], "wh": [cam.width, cam.height],
            }  # fmt: skip
    ref = {"photos": names, "models": len(models), "frames": frames}
    (work / "ref.json").write_text(json.dumps(ref, indent=1))
    return ref


def build_capture(folder: Path, out: Path, category: str) -> int:
    """Write one capture as category ``category`` (one sequence); returns its frame count."""
    ref = reference(folder)
    seq = f"{category}_0"
    frames = []
    for number, photo in enumerate([p for p in _photos(folder) if p.stem in ref], start=1):
        K, R, t, (h, w) = ref[photo.stem]
        im = Image.open(photo).convert("RGB")
        scale = LONG_SIDE / max(im.size)
        W, H = round(im.size[0] * scale), round(im.size[1] * scale)
        im = im.resize((W, H), Image.LANCZOS)
        K = _scaled_K(K, W / w, H / h)
        rel = co3d.frame_relpaths(category, seq, number)
        co3d.atomic_write_bytes(
            out / rel["image"], co3d.encode_image(np.asarray(im), "jpg", JPEG_QUALITY)
        )
        Rp, Tp, f, p = pytorch3d_from_opencv(K, R, t, (H, W))
        frames.append(
            co3d.make_frame_annotation(
                seq,
                number,
                float(number),
                rel["image"],
                (H, W),
                Rp,
                Tp,
                f,
                p,
                meta={"source_photo": photo.name},
            )  # fmt: skip
        )
    co3d.write_jgz(out / category / co3d.FRAME_ANNOTATIONS, frames)
    co3d.write_jgz(
        out / category / co3d.SEQUENCE_ANNOTATIONS, [co3d.make_sequence_annotation(seq, category)]
    )
    return len(frames)


if __name__ == "__main__":
    if sys.argv[1] == "--colmap":
        ref = colmap_reference(Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4]))
        print(len(ref["frames"]), "of", len(ref["photos"]), "photos registered")
        sys.exit(0)
    sources, target = Path(sys.argv[1]), Path(sys.argv[2])
    for cap in sorted(p for p in sources.iterdir() if p.is_dir()):
        print(cap.name, build_capture(cap, target, cap.name), "frames")
