"""``colmap``: COLMAP's incremental structure from motion through pycolmap, intrinsics fixed.

For one problem: the C images are written to a temporary folder as PNGs (``view_000.png`` ..,
in the given, shuffled order); SIFT features are extracted (``pycolmap.extract_features``)
with a ``PINHOLE`` camera holding the known intrinsics (one shared camera when all K are
equal, one per image otherwise; COLMAP's pixel centre is +0.5 from OpenCV's, converted by
:func:`sparsepose_lite.cameras.colmap_from_opencv`); all pairs are matched and verified
(``match_exhaustive``); ``incremental_mapping`` runs with focal length, principal point and
extra parameters held fixed. The largest reconstruction wins; its registered images give
``cam_from_world()`` poses, converted back by :func:`~sparsepose_lite.cameras.opencv_from_colmap`.
Images that it did not register -- all of them when mapping fails, which pycolmap 4.2.1
reports by returning an empty dict -- are returned unregistered and count as failures.

COLMAP's defaults are kept except ``min_model_size`` (default 10, which would discard every
reconstruction of 3-9 views; here 2) and fixed random seeds. At 256 px a prototype found too
few SIFT features even with dense views: the evaluator renders 512 px images for it.

:func:`dense_control` runs the same on a dense orbit (50 frames): the check that the
classical pipeline, the conventions and the synthetic textures work when views are dense.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
import torch
from PIL import Image

from .. import world
from ..cameras import colmap_from_opencv, opencv_from_colmap
from ..metrics import camera_metrics
from .base import PoseMethod, PoseProblem, PoseResult

__all__ = ["ColmapSfM", "run_colmap", "dense_control"]


def _write_png(path: Path, image: torch.Tensor) -> None:
    rgb = (
        (image.detach().cpu().clamp(0, 1).permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8)
    )
    Image.fromarray(rgb).save(path, compress_level=1)


def _params_string(params: torch.Tensor) -> str:
    return ",".join(f"{float(p):.10g}" for p in params)


def run_colmap(
    images: torch.Tensor,
    K: torch.Tensor,
    seed: int = 0,
    num_threads: int = -1,
    max_features: int = 8192,
    min_model_size: int = 2,
    workdir: str | Path | None = None,
    verbose: bool = False,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, Any]]:
    """COLMAP (SIFT, exhaustive matching, incremental mapping) with fixed PINHOLE intrinsics.

    Args:
        images: ``(C, 3, H, W)`` float in [0, 1].
        K: ``(C, 3, 3)`` pixel intrinsics (OpenCV).
        seed: random seed of RANSAC and the mapper.
        num_threads: threads for extraction, matching and mapping (-1: all cores).
        max_features: SIFT features per image.
        min_model_size: the smallest reconstruction COLMAP keeps.
        workdir: keep the database and images there (default: a temporary folder, deleted).
        verbose: let COLMAP log (INFO); by default it is silent (a failed reconstruction shows
            in the result: unregistered images, ``info["models"] == 0``).

    Returns:
        ``R (C, 3, 3)``, ``t (C, 3)`` float64 (identity / zero where unregistered),
        ``registered (C,)`` bool and an info dict (features, verified pairs, models, how far the
        returned intrinsics moved from the given ones in pixels).
    """
    old_level = pycolmap.logging.minloglevel
    pycolmap.logging.minloglevel = 0 if verbose else 3  # failures show in the result, not the log
    try:
        if workdir is not None:
            return _run_in(
                Path(workdir), images, K, seed, num_threads, max_features, min_model_size
            )
        with tempfile.TemporaryDirectory(prefix="sparsepose-colmap-") as tmp:
            return _run_in(Path(tmp), images, K, seed, num_threads, max_features, min_model_size)
    finally:
        pycolmap.logging.minloglevel = old_level


def _extract(db_path: Path, img_dir: Path, names, params, num_threads, max_features) -> list:
    """SIFT features of every image, each camera's known intrinsics stored as its prior;
    returns the number of features per image."""
    shared = bool(torch.allclose(params, params[:1].expand_as(params)))
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "PINHOLE"
    reader.camera_params = _params_string(params[0])
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = num_threads
    extraction.sift.max_num_features = max_features
    pycolmap.extract_features(
        db_path,
        img_dir,
        image_names=names,
        camera_mode=pycolmap.CameraMode.SINGLE if shared else pycolmap.CameraMode.PER_IMAGE,
        reader_options=reader,
        extraction_options=extraction,
        device=pycolmap.Device.cpu,
    )
    with pycolmap.Database.open(db_path) as db:
        by_name = {im.name: im for im in db.read_all_images()}
        for i, name in enumerate(names):  # the known intrinsics of each image, as a prior
            cam = db.read_camera(by_name[name].camera_id)
            cam.params = params[i].tolist()
            cam.has_prior_focal_length = True
            db.update_camera(cam)
        return [int(db.num_keypoints_for_image(by_name[n].image_id)) for n in names]


def _match(db_path: Path, seed, num_threads) -> int:
    """Exhaustive matching with geometric verification; returns the verified pairs."""
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = num_threads
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = int(seed)
    pycolmap.match_exhaustive(
        db_path,
        matching_options=matching,
        verification_options=verification,
        device=pycolmap.Device.cpu,
    )
    with pycolmap.Database.open(db_path) as db:
        return int(db.num_verified_image_pairs())


def _map(db_path: Path, img_dir: Path, out_dir: Path, seed, num_threads, min_model_size) -> dict:
    """Incremental mapping with the intrinsics held fixed; ``{index: Reconstruction}``, empty
    (not an exception) when mapping fails."""
    opts = pycolmap.IncrementalPipelineOptions()
    opts.min_model_size = int(min_model_size)
    opts.ba_refine_focal_length = False
    opts.ba_refine_principal_point = False
    opts.ba_refine_extra_params = False
    opts.mapper.abs_pose_refine_focal_length = False
    opts.mapper.abs_pose_refine_extra_params = False
    opts.random_seed = int(seed)
    opts.num_threads = num_threads
    opts.extract_colors = False
    return pycolmap.incremental_mapping(db_path, img_dir, out_dir, options=opts)


def _read_poses(model, names, K, R_out, t_out, reg) -> float:
    """Fill ``R_out, t_out, reg`` (OpenCV convention) from the registered images of ``model``;
    returns how far (px) its intrinsics moved from ``K`` (0 when held fixed)."""
    index = {name: i for i, name in enumerate(names)}
    moved = 0.0
    for image in model.images.values():
        if not image.has_pose:
            continue
        i = index[image.name]
        pose = image.cam_from_world()  # a method in pycolmap 4.x
        x, y, z, w = (float(v) for v in pose.rotation.quat)  # pycolmap stores (x, y, z, w)
        cam = model.cameras[image.camera_id]
        K_i, R_i, t_i = opencv_from_colmap(
            torch.tensor([w, x, y, z], dtype=torch.float64),
            torch.tensor(np.asarray(pose.translation), dtype=torch.float64),
            torch.tensor(list(cam.params), dtype=torch.float64),
        )
        moved = max(moved, float((K_i - K[i]).abs().max()))
        R_out[i], t_out[i], reg[i] = R_i, t_i, True
    return moved


def pinhole_params(K: torch.Tensor) -> torch.Tensor:
    """COLMAP ``PINHOLE`` params ``(C, 4)`` (fx, fy, cx, cy) of OpenCV ``K (C, 3, 3)``."""
    C = K.shape[0]
    eye, zero = torch.eye(3, dtype=K.dtype).expand(C, 3, 3), torch.zeros(C, 3, dtype=K.dtype)
    return colmap_from_opencv(K, eye, zero)[2]


def _run_in(root: Path, images, K, seed, num_threads, max_features, min_model_size):
    """:func:`run_colmap` inside the folder ``root``."""
    C = images.shape[0]
    K = torch.as_tensor(K, dtype=torch.float64).reshape(C, 3, 3)
    params = pinhole_params(K)
    R_out = torch.eye(3, dtype=torch.float64).repeat(C, 1, 1)
    t_out = torch.zeros(C, 3, dtype=torch.float64)
    reg = torch.zeros(C, dtype=torch.bool)
    info: dict[str, Any] = {}
    clock = time.perf_counter()
    img_dir, out_dir = root / "images", root / "sparse"
    img_dir.mkdir(parents=True, exist_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    db_path = root / "database.db"
    if db_path.exists():
        db_path.unlink()
    names = [f"view_{i:03d}.png" for i in range(C)]
    for name, img in zip(names, images, strict=True):
        _write_png(img_dir / name, img)

    info["features"] = _extract(db_path, img_dir, names, params, num_threads, max_features)
    info["seconds_extract"] = time.perf_counter() - clock
    info["verified_pairs"] = _match(db_path, seed, num_threads)
    info["seconds_match"] = time.perf_counter() - clock - info["seconds_extract"]
    models = _map(db_path, img_dir, out_dir, seed, num_threads, min_model_size)
    info["models"] = len(models)
    info["seconds_map"] = (
        time.perf_counter() - clock - info["seconds_extract"] - info["seconds_match"]
    )
    if not models:
        return R_out, t_out, reg, info
    best = max(models.values(), key=lambda r: r.num_reg_images())
    info["intrinsics_moved_px"] = _read_poses(best, names, K, R_out, t_out, reg)
    return R_out, t_out, reg, info


class ColmapSfM(PoseMethod):
    """COLMAP via pycolmap: SIFT, exhaustive matching, incremental mapping, intrinsics fixed.

    Args:
        image_size: the square side the evaluator renders for it (512: COLMAP needs detail).
        num_threads: -1 uses every core.
        max_features: SIFT features per image.
    """

    crop = False

    def __init__(
        self, image_size: int = 512, num_threads: int = -1, max_features: int = 8192
    ) -> None:
        self.image_size = int(image_size)
        self.num_threads = int(num_threads)
        self.max_features = int(max_features)

    def predict(self, problem: PoseProblem) -> PoseResult:
        R, t, reg, info = run_colmap(
            problem.images,
            problem.K,
            seed=problem.seed,
            num_threads=self.num_threads,
            max_features=self.max_features,
        )
        return PoseResult(R, t, reg, info=info)


def dense_control(
    category: str = "mug",
    seed: int = 0,
    n_frames: int = 50,
    image_size: int = 512,
    make_sequence=None,
    num_threads: int = -1,
    progress: bool = False,
) -> dict[str, Any]:
    """COLMAP on a dense orbit: ``n_frames`` frames of one synthetic sequence, in frame order.

    This is the evidence that the classical baseline is fair: the same pipeline that fails on
    3-9 wide-baseline views registers a dense video. (The target: at least 90% of 50
    frames registered, RRA@15 of at least 90%.) The orbit is the world's own (180-360 degrees
    of arc), sampled with ``n_frames`` frames.

    Args:
        category: the world category.
        seed: the world seed of the sequence (and of COLMAP's RANSAC).
        n_frames: frames of the orbit.
        image_size: render side in pixels.
        make_sequence: ``make_sequence(category, seed, n_frames=, image_size=)`` returning an
            object with ``.render(frames)`` and ``.orbit.K/.R/.t`` (default: the world's).
        num_threads: COLMAP's threads.
        progress: print timings.

    Returns:
        ``{"registered": fraction, "rra@15": ..., (all metrics), "frames", "seconds_render",
        "seconds_colmap", "arc_degrees", "category", "seed"}``.
    """
    if make_sequence is None:
        make_sequence = world.make_sequence
    t0 = time.perf_counter()
    seq = make_sequence(category, seed, n_frames=n_frames, image_size=image_size)
    frames = list(range(n_frames))
    chunks = [seq.render(frames[i : i + 10])["rgb"] for i in range(0, n_frames, 10)]
    images = torch.cat(chunks).float()
    t1 = time.perf_counter()
    if progress:
        print(
            f"dense control: rendered {n_frames} frames at {image_size} px in {t1 - t0:.1f} s",
            flush=True,
        )
    K, R_gt, t_gt = seq.orbit.K, seq.orbit.R, seq.orbit.t
    R, t, reg, info = run_colmap(images, K, seed=seed, num_threads=num_threads)
    t2 = time.perf_counter()
    metrics = camera_metrics(R, t, R_gt, t_gt, reg)
    z = R_gt[:, 2, :].double()  # viewing directions: the arc the orbit covers, in azimuth
    az = torch.atan2(z[:, 1], z[:, 0])
    arc = float(
        torch.rad2deg(torch.remainder(az[1:] - az[:-1] + math.pi, 2 * math.pi) - math.pi)
        .sum()
        .abs()
    )
    return {
        "category": category,
        "seed": seed,
        "frames": n_frames,
        "image_size": image_size,
        "registered": float(reg.double().mean()),
        **metrics,
        "arc_degrees": arc,
        "seconds_render": t1 - t0,
        "seconds_colmap": t2 - t1,
        "colmap": info,
    }
