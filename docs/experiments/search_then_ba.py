"""How far does a classical refinement take the search's poses? (log section 18h)

For comparison only: the ground yaw search's poses refined by COLMAP's geometry instead of the
learned refiner. For each problem, COLMAP's SIFT features of the full frames (512 px, the
classical methods' input) are matched and verified exactly as the ``colmap`` method does; then,
instead of incremental mapping, points are triangulated from the search's poses
(``pycolmap.triangulate_points``, the point triangulator) and a bundle adjustment refines the
poses and the points with the intrinsics held fixed (``pycolmap.bundle_adjustment``). A view
with no triangulated point keeps the search's pose. Scored against the search alone and
COLMAP alone on the same views of development sequences of the held-out categories.

    sparsepose-lite generate --out data/generated/dev31337 --split test \\
        --sequences-per-category 4 --seed 31337
    python docs/experiments/search_then_ba.py --data data/generated/dev31337 --views 3 5 9
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pycolmap
import torch

from sparsepose_lite.baselines import get_method
from sparsepose_lite.baselines.colmap import (
    _extract,
    _match,
    _read_poses,
    _write_png,
    pinhole_params,
)
from sparsepose_lite.cameras import colmap_from_opencv
from sparsepose_lite.evaluation.problems import EvaluationProblems
from sparsepose_lite.metrics import aggregate_metrics, camera_metrics
from sparsepose_lite.model import shipped_checkpoint

KEYS = ("rra@10", "rra@15", "rra@30", "cc@0.2")
#: The triangulation's thresholds per round (ray angle error in degrees, reprojection error in
#: pixels of the 512-px frames): loose enough for the search's few-degree errors at first.
ROUNDS = ((10.0, 48.0), (5.0, 16.0), (2.0, 4.0))


def _prepared(root: Path, images, K, seed: int):
    """The images written, features extracted and pairs matched in ``root``: ``(db, img_dir,
    names, verified pairs)``."""
    params = pinhole_params(K)
    img_dir, db = root / "images", root / "database.db"
    img_dir.mkdir(parents=True, exist_ok=True)
    names = [f"view_{i:03d}.png" for i in range(images.shape[0])]
    for name, img in zip(names, images, strict=True):
        _write_png(img_dir / name, img)
    _extract(db, img_dir, names, params, 1, 8192)
    return db, img_dir, names, _match(db, seed, 1)


def bundle_adjust_from(images, K, R0, t0, seed: int = 0):
    """Triangulate COLMAP's verified matches from the start ``R0 (C, 3, 3), t0 (C, 3)`` and
    bundle-adjust poses and points, intrinsics fixed. Returns ``R, t`` (the start where a view
    has no point) and an info dict."""
    K = torch.as_tensor(K, dtype=torch.float64)
    R0, t0 = R0.double(), t0.double()
    with tempfile.TemporaryDirectory(prefix="search_ba_") as tmp:
        root = Path(tmp)
        db, img_dir, names, pairs = _prepared(root, images, K, seed)
        qvec, tvec, _ = colmap_from_opencv(K, R0, t0)
        rec = pycolmap.Reconstruction()
        with pycolmap.Database.open(db) as d:
            for cam in d.read_all_cameras():
                rec.add_camera_with_trivial_rig(cam)
            for im in d.read_all_images():
                i = names.index(im.name)
                w, x, y, z = (float(v) for v in qvec[i])
                pose = pycolmap.Rigid3d(pycolmap.Rotation3d([x, y, z, w]), tvec[i].numpy())
                new = pycolmap.Image(name=im.name, camera_id=im.camera_id, image_id=im.image_id)
                rec.add_image_with_trivial_frame(new, pose)
        out = root / "sparse"
        out.mkdir()
        ba = pycolmap.BundleAdjustmentOptions()
        ba.refine_focal_length = False
        ba.refine_principal_point = False
        ba.refine_extra_params = False
        ba.print_summary = False
        ba.ceres.loss_function_type = pycolmap.LossFunctionType.CAUCHY
        ba.ceres.solver_options.num_threads = 1
        for angle, reproj in ROUNDS:  # triangulate loosely, adjust, tighten
            opts = pycolmap.IncrementalPipelineOptions()
            opts.num_threads = 1
            tri = opts.triangulation
            tri.ignore_two_view_tracks = False
            tri.create_max_angle_error = tri.continue_max_angle_error = angle
            tri.re_max_angle_error = angle
            tri.merge_max_reproj_error = tri.complete_max_reproj_error = reproj
            opts.mapper.filter_max_reproj_error = reproj
            rec = pycolmap.triangulate_points(rec, db, img_dir, out, options=opts)
            if not rec.num_points3D():
                break
            pycolmap.bundle_adjustment(rec, ba)
        points = rec.num_points3D()
        observed = [
            sum(p.has_point3D() for p in im.points2D) for im in sorted(
                rec.images.values(), key=lambda im: names.index(im.name))
        ]  # fmt: skip
        R, t = R0.clone(), t0.clone()
        reg = torch.zeros(len(names), dtype=torch.bool)
        _read_poses(rec, names, K, R, t, reg)
        keep = torch.tensor([n == 0 for n in observed])  # no point: BA cannot move it
        R[keep], t[keep] = R0[keep], t0[keep]
    return R, t, {"verified_pairs": pairs, "points": points, "observed": observed}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--views", type=int, nargs="+", default=[3, 5, 9])
    ap.add_argument("--sequences", type=int, default=4, help="per category")
    ap.add_argument("--checkpoint", default=str(shipped_checkpoint()))
    args = ap.parse_args(argv)
    problems = EvaluationProblems(args.data)
    search = get_method("search", checkpoint=args.checkpoint)
    colmap = get_method("colmap", num_threads=1)
    t0 = time.perf_counter()
    for C in args.views:
        rows: dict[str, list] = {"search": [], "search+BA": [], "colmap": []}
        no_point = []
        for case in problems.cases(C, args.sequences):
            truth = problems.sample(case)
            res = search(problems.problem(case, search))
            full = problems.problem(case, colmap)
            R, t, info = bundle_adjust_from(full.images, full.K, res.R, res.t, full.seed)
            cm = colmap(full)
            no_point.append(sum(n == 0 for n in info["observed"]) / C)
            for name, (Ri, ti, reg) in {
                "search": (res.R, res.t, None),
                "search+BA": (R, t, None),
                "colmap": (cm.R, cm.t, cm.registered),
            }.items():
                m = camera_metrics(Ri, ti, truth["R"].double(), truth["t"].double(), reg)
                rows[name].append({"category": case.category, **m})
        cells = []
        for name, recs in rows.items():
            mean = aggregate_metrics(recs, KEYS)["mean"]
            cells.append(f"{name} " + " / ".join(f"{100 * mean[k]:.1f}" for k in KEYS))
        share = 100 * sum(no_point) / len(no_point)
        print(
            f"C={C} ({len(rows['search'])} seq, {time.perf_counter() - t0:.0f} s; "
            f"{' / '.join(KEYS)}): " + "; ".join(cells) + f"; views with no point {share:.1f} %",
            flush=True,
        )


if __name__ == "__main__":
    torch.set_num_threads(1)
    pycolmap.logging.minloglevel = 3
    main()
