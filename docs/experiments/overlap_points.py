"""Where the refiner's points fall: the fraction seen by every view, and on the object in every
view, for three ways of drawing them (log section 18f).

- ``ball``: the paper's: uniform in the ball at the principal rays' least-squares intersection
  ``c``, radius ``r / 2`` (``r``: the cameras' mean distance to ``c``);
- ``crop ball``: the same centre, the radius each crop sees at the distance of ``c`` (half the
  crop's side over the focal, times that distance, averaged over the views);
- ``hull``: 16x as many candidates drawn in the crop ball, kept where the product of the views'
  object-mask values (the search's view head, as the refiner would have them) is highest: points
  in the views' visual hull.

Measured on the development sequences of the held-out categories (seed 31337 + C, the search's
crops of frames rendered at 128), with the true poses and with the search's.

    python docs/experiments/overlap_points.py --per-cat 4
"""

from __future__ import annotations

import argparse

import torch
import torch.nn.functional as F
from refiner_from_search import DEV_SEED, crop_ball, hull_points, searched_sets

from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.model.refiner import ball_center_and_radius, sample_ball


def project(points, K, R, t):
    """Pixel coordinates ``(C, P, 2)`` and depth ``(C, P)`` of ``points (P, 3)``."""
    x = torch.einsum("cij,pj->cpi", R, points) + t[:, None]
    uv = torch.einsum("cij,cpj->cpi", K, x)
    return uv[..., :2] / uv[..., 2:].clamp_min(1e-6), x[..., 2]


def mask_values(masks, uv, z, S: int):
    """Each view's mask at the points (0 outside the image or behind): ``(C, P)``."""
    grid = ((2 * uv + 1) / S - 1)[:, :, None]  # (C, P, 1, 2)
    val = F.grid_sample(masks, grid, align_corners=False, padding_mode="zeros")[:, 0, :, 0]
    inside = (uv >= -0.5).all(-1) & (uv <= S - 0.5).all(-1) & (z > 0)
    return val * inside, inside


def draw(rule: str, item, R, t, n: int, gen):
    mask = torch.ones(1, len(R), dtype=torch.bool)
    if rule == "ball":
        c, r = ball_center_and_radius(R[None], t[None], mask)
        return sample_ball(c, r / 2, n, gen)[0]
    if rule == "crop ball":
        return sample_ball(*crop_ball(item["K"][None], R[None], t[None], mask), n, gen)[0]
    return hull_points(item["masks"][None], item["K"][None], R[None], t[None], mask, n, gen)[0]


def fractions(items, rule: str, poses: str, n: int = 64) -> tuple[float, float]:
    gen = torch.Generator().manual_seed(0)
    seen = obj = 0.0
    for it in items:
        R, t = (it["R"], it["t"]) if poses == "true" else (it["R0"], it["t0"])
        pts = draw(rule, it, R, t, n, gen)
        uv, z = project(pts, it["K"], it["R"], it["t"])  # scored with the truth
        val, inside = mask_values(it["true_masks"], uv, z, 64)
        seen += inside.all(0).float().mean().item()
        obj += (val > 0.5).all(0).float().mean().item()
    return 100 * seen / len(items), 100 * obj / len(items)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-cat", type=int, default=4)
    args = ap.parse_args(argv)
    model = load_model(str(shipped_checkpoint())).eval()
    read = lambda x: x[:, :1]  # noqa: E731  (no features needed)
    print("| points | poses | C | in every view % | on the object in every view % |")
    print("|---|---|---|---:|---:|")
    for C in (3, 5, 9):
        items = searched_sets(model, read, "test", args.per_cat, [C], DEV_SEED + C, 1)
        for rule in ("ball", "crop ball", "hull"):
            for poses in ("true", "search"):
                seen, obj = fractions(items, rule, poses)
                print(f"| {rule} | {poses} | {C} | {seen:.1f} | {obj:.1f} |", flush=True)


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
