"""What limits the novel-view fit on the true cameras, and how far its pose refinement pulls
wrong cameras in (``docs/learnability.md``, section 22, "The novel-view fit").

    python docs/experiments/nvs_fit_settings.py DATA [--sequences 4] [--views 9]
        [--set steps=1600 resolutions=16,24,32,48,64 ...] [--perturb 5]

``DATA`` is a CO3D-format root with masks (the log's: ``sparsepose-lite generate --split test
--sequences-per-category 1 --frames 60 --image-size 128 --seed 31337``, a seed no test set
uses). Each of the first ``--sequences`` sequences (categories in turn, as ``nvs`` takes them)
is fit from its true cameras with :class:`~sparsepose_lite.nvs.fit.FitSettings` (the defaults,
changed by ``--set NAME=VALUE``), and its 4 held-out frames are scored as ``nvs`` scores them.
``--perturb D`` first turns every camera but camera 0 by D degrees about a random axis through
its centre; the cameras' median rotation error (after the similarity alignment onto the truth)
is printed before and after the fit. One line per sequence, then the means.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import fields
from pathlib import Path

import torch

from sparsepose_lite.evaluation.problems import EvaluationProblems
from sparsepose_lite.evaluation.run import root_categories
from sparsepose_lite.nvs.fit import (
    FitSettings,
    align_similarity,
    fit_field,
    render_views,
    white_background,
)
from sparsepose_lite.nvs.run import case_views, held_out_positions, score_images
from sparsepose_lite.rotations import axis_angle_to_matrix, geodesic_angle


def parse_settings(pairs: list[str]) -> FitSettings:
    """``["steps=800", "resolutions=16,32"]`` -> :class:`FitSettings` with those changed."""
    kinds = {f.name: f for f in fields(FitSettings)}
    changes = {}
    for pair in pairs:
        name, value = pair.split("=", 1)
        default = getattr(FitSettings(), name)
        if isinstance(default, tuple):
            changes[name] = tuple(int(v) for v in value.split(","))
        elif kinds[name].type in ("int",):
            changes[name] = int(value)
        else:
            changes[name] = float(value)
    return FitSettings(**changes)


def turned(R: torch.Tensor, t: torch.Tensor, degrees: float, seed: int):
    """Cameras ``(C, 3, 3), (C, 3)`` each but camera 0 turned by ``degrees`` about a random
    axis through its centre."""
    g = torch.Generator().manual_seed(seed)
    omega = torch.randn(len(R), 3, generator=g, dtype=R.dtype)
    omega = omega / omega.norm(dim=-1, keepdim=True) * math.radians(degrees)
    omega[0] = 0
    dR = axis_angle_to_matrix(omega)
    return dR @ R, (dR @ t[..., None])[..., 0]


def rotation_error(R, t, R_gt, t_gt) -> float:
    """Median degrees between cameras ``R, t`` aligned onto the truth and the truth."""
    A = align_similarity(R.double(), t.double(), R_gt.double(), t_gt.double())
    R_a, _ = A.cameras(R.double(), t.double())
    return float(torch.rad2deg(geodesic_angle(R_a, R_gt.double())).median())


def one_case(problems, case, settings, size: int, perturb: float, seed: int) -> dict:
    """Fit one sequence from its (perturbed) true cameras; PSNR, SSIM, errors, seconds."""
    s = problems.sample(case)
    inputs = problems.dataset(case.views, size)[case.index]
    R_gt, t_gt = s["R"].double(), s["t"].double()
    R0, t0 = turned(R_gt, t_gt, perturb, seed) if perturb else (R_gt, t_gt)
    field, R_fit, t_fit, info = fit_field(
        inputs["images"], inputs["masks"], inputs["K"], R0, t0, settings
    )
    B = align_similarity(R_fit.double(), t_fit.double(), R_gt, t_gt).inverse()
    positions = held_out_positions(len(case.sequence), s["frame_indices"].tolist(), 4)
    held = case_views(problems, case, positions, size)
    R_h, t_h = B.cameras(held["R"].double(), held["t"].double())
    renders = render_views(field, held["K"], R_h, t_h, (size, size))
    psnr, ssim = score_images(white_background(held["images"], held["masks"]), renders)
    before, after = rotation_error(R0, t0, R_gt, t_gt), rotation_error(R_fit, t_fit, R_gt, t_gt)
    return dict(psnr=psnr, ssim=ssim, before=before, after=after, seconds=info["seconds"])


def line(row: dict) -> str:
    """One row of the printout."""
    return (
        f"PSNR {row['psnr']:5.2f}  SSIM {row['ssim']:.3f}  "
        f"error {row['before']:5.2f} -> {row['after']:5.2f} deg  {row['seconds']:4.0f} s"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data")
    parser.add_argument("--sequences", type=int, default=4)
    parser.add_argument("--views", type=int, default=9)
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE")
    parser.add_argument("--perturb", type=float, default=0.0, metavar="DEGREES")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    settings = parse_settings(args.set)
    root = Path(args.data)
    problems = EvaluationProblems(root, root_categories(root, None), 0)
    rows, started = [], time.perf_counter()
    for k, case in enumerate(problems.cases(args.views, args.sequences, per_category=False)):
        row = one_case(problems, case, settings, args.image_size, args.perturb, seed=k)
        rows.append(row)
        print(f"{case.category:14s} {line(row)}")
    mean = {k: sum(r[k] for r in rows) / len(rows) for k in rows[0]}
    print(f"mean           {line(mean)} per fit ({time.perf_counter() - started:.0f} s in all)")


if __name__ == "__main__":
    main()
