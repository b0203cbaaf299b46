"""Does a refiner trained from the search's own poses improve them? (log section 18e)

The shipped refiner was trained from the initializer's starts and from perturbed true poses;
after the ground yaw search it changes RRA@15 by -0.7 points. This script trains the paper's
refiner (:class:`sparsepose_lite.model.refiner.PoseRefiner`, the shipped model's shape) on
*starts the refiner will meet*: the search's poses on sequences of the train categories, and
scores it from the search's poses on development sequences of the held-out categories (seed
31337 + C, which no training, evaluation or test set uses), against the search alone and the
shipped refiner.

``--features`` chooses what the refiner samples:

- ``shipped``: the shipped encoder's feature map (``encoder_input="paired"``: each crop stacked
  with view 0), what the shipped refiner reads;
- ``FILE``: the frozen encoder of a ``sparsepose-lite pretrain-encoder`` file (one crop at a
  time), e.g. one trained with ``--dense-weight 1`` to match features across views (18c).
- ``oracle``: features that match across views by construction (18i): each crop pixel's
  surface point in the world (rendered depth, true camera) as random Fourier features whose
  directions and phases are drawn anew for every photo set (so no feature says where the
  world's axes are), average-pooled to the shipped encoder's 16 x 16 grid.

The encoders are frozen, so their feature maps are computed once per sequence; training runs
the refiner alone, every step supervised (``loss_on_all_steps``).

    python docs/experiments/refiner_from_search.py --features shipped --minutes 20
    python docs/experiments/refiner_from_search.py --features enc_dense.pt --minutes 20
    python docs/experiments/refiner_from_search.py --features oracle --minutes 20
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import time

import torch
import torch.nn.functional as F

from sparsepose_lite._checks import load_torch_file
from sparsepose_lite.cameras import canonicalize
from sparsepose_lite.data.crops import crop_nearest, crop_resize
from sparsepose_lite.data.dataset import collate, to_model_batch
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.metrics import aggregate_metrics, camera_metrics
from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.model.config import SparsePoseConfig
from sparsepose_lite.model.encoders import build_encoder
from sparsepose_lite.model.losses import SparsePoseLoss
from sparsepose_lite.model.refiner import PoseRefiner, ball_center_and_radius, sample_ball
from sparsepose_lite.model.searched_poses import searched_crops
from sparsepose_lite.rotations import axis_angle_to_matrix
from sparsepose_lite.world import make_sequence

DEV_SEED = 31_337
#: The oracle features: frequencies, wavelengths (in orbit radii) and the pooled grid's cell.
ORACLE_FREQS, ORACLE_WAVELENGTHS, ORACLE_CELL = 16, (0.6, 0.03), 4


def crop_ball(K, R, t, mask, S: int = 64):
    """Centre ``c (B, 3)`` (the principal rays' intersection) and the radius ``(B,)`` each
    ``S``-pixel crop sees at its distance to ``c``, averaged over the real views."""
    c, _ = ball_center_and_radius(R, t, mask)
    centres = -(R.transpose(-1, -2) @ t[..., None])[..., 0]
    half = (centres - c[:, None]).norm(dim=-1) * (S / 2) / K[..., 0, 0]
    w = mask.to(half.dtype)
    return c, (half * w).sum(-1) / w.sum(-1)


def hull_points(masks, K, R, t, mask, n: int, generator=None, S: int = 64):
    """``n`` points of the views' visual hull ``(B, n, 3)``: of ``16 n`` candidates in the crop
    ball, those where the product of the real views' ``masks (B, C, 1, S, S)`` is highest (where
    fewer than ``n`` fall inside the hull, the rest are the candidates nearest to it: the crops
    are cut around the object, so its hull fills a good part of the crop ball)."""
    c, rho = crop_ball(K, R, t, mask, S)
    cand = sample_ball(c, rho, 16 * n, generator)  # (B, P, 3)
    x = torch.einsum("bcij,bpj->bcpi", R, cand) + t[:, :, None]
    uv = torch.einsum("bcij,bcpj->bcpi", K, x)
    uv = uv[..., :2] / uv[..., 2:].clamp_min(1e-6)
    B, C, P = uv.shape[:3]
    grid = ((2 * uv + 1) / S - 1).reshape(B * C, P, 1, 2)
    val = F.grid_sample(masks.reshape(B * C, 1, S, S).to(uv.dtype), grid, align_corners=False)
    val = val.reshape(B, C, P) * (x[..., 2] > 0)
    score = (val.clamp_min(1e-6).log() * mask[..., None]).sum(1)  # (B, P)
    idx = score.topk(n, dim=1).indices
    return torch.gather(cand, 1, idx[..., None].expand(-1, -1, 3))


class HullRefiner(PoseRefiner):
    """The paper's refiner with its probes in the views' visual hull (log 18f): set ``masks``
    and ``K`` of the batch before calling it."""

    masks: torch.Tensor | None = None
    K: torch.Tensor | None = None

    def draw_points(self, R, t, mask, generator=None):
        return hull_points(self.masks, self.K, R, t, mask, self.cfg.n_points, generator)


def oracle_points(sample, idx, boxes, S: int = 64) -> torch.Tensor:
    """``(C, 4, S, S)``: each crop pixel's surface point in the world, in orbit radii, and
    whether it has one, for the crops ``boxes`` of the frames ``idx`` of ``sample``'s
    sequence (re-rendered with depth)."""
    cat, wseed = sample["category"], int(sample["sequence_name"].rsplit("_w", 1)[1])
    H = sample["images"].shape[-1]
    frames = sample["frame_indices"][idx]
    with torch.no_grad():
        r = make_sequence(cat, wseed, 100, H).render(frames.tolist())
    K, R, t = r["K"].double(), r["R"].double(), r["t"].double()
    radius = float((R.transpose(-1, -2) @ t[..., None]).norm(dim=1).mean())
    ys, xs = torch.meshgrid(torch.arange(H), torch.arange(H), indexing="ij")
    pix = torch.stack([xs, ys, torch.ones_like(xs)], -1).double().reshape(-1, 3)
    out = []
    for j in range(len(frames)):
        d = r["depth"][j, 0].double().reshape(-1, 1)
        x_w = ((torch.linalg.inv(K[j]) @ pix.T).T * d - t[j]) @ R[j] / radius  # R^T (x - t)
        x = torch.cat([x_w, (d > 0).double()], 1).T.reshape(4, H, H).float()
        out.append(crop_nearest(x, boxes[j], S))
    return torch.stack(out)


def oracle_features(points: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """``(C, 2 F, S / cell, S / cell)`` random Fourier features of :func:`oracle_points`, their
    directions and phases drawn from ``gen`` (module docstring, ``oracle``)."""
    lo, hi = (2 * math.pi / w for w in ORACLE_WAVELENGTHS)
    mags = torch.logspace(math.log10(lo), math.log10(hi), ORACLE_FREQS)
    dirs = F.normalize(torch.randn(ORACLE_FREQS, 3, generator=gen), dim=1)
    phase = 2 * math.pi * torch.rand(ORACLE_FREQS, generator=gen)
    arg = torch.einsum("fk,ckhw->cfhw", mags[:, None] * dirs, points[:, :3].float())
    arg = arg + phase[None, :, None, None]
    f = torch.cat([arg.sin(), arg.cos()], 1) * points[:, 3:]
    return F.avg_pool2d(f, ORACLE_CELL) if ORACLE_CELL > 1 else f


def perturbed_start(b: dict, deg: float, gen: torch.Generator) -> dict:
    """``b`` with every view but the first turned about the crop ball's centre by a random
    rotation of angle ``|N(0, deg)|`` (a start redrawn at every use)."""
    R0, t0 = b["R0"], b["t0"]
    B, C = R0.shape[:2]
    c, _ = ball_center_and_radius(R0, t0, b["mask"])  # (B, 3)
    axis = F.normalize(torch.randn(B, C, 3, generator=gen), dim=-1)
    angle = torch.randn(B, C, 1, generator=gen).abs() * math.radians(deg)
    angle[:, 0] = 0
    Q = axis_angle_to_matrix(axis * angle)
    R = R0 @ Q
    t = t0 + torch.einsum("bcij,bj->bci", R0, c) - torch.einsum("bcij,bj->bci", R, c)
    return {**b, "R0": R, "t0": t}


def feature_reader(model, features: str):
    """``(read, dim)``: ``read(crops (C, 3, S, S)) -> (C, D, h, w)`` of the frozen encoder the
    refiner samples (module docstring)."""
    if features == "oracle":
        return None, 2 * ORACLE_FREQS
    if features == "shipped":
        enc, paired = model.encoder.eval(), model.cfg.encoder_input == "paired"
        dim = model.encoder.feature_dim
    else:
        state = load_torch_file(features, what="encoder file")
        cfg = SparsePoseConfig.from_dict(state["config"])
        enc = build_encoder(cfg, load_weights=False).eval()
        enc.load_state_dict(state["encoder"])
        paired, dim = cfg.encoder_input == "paired", enc.feature_dim

    @torch.no_grad()
    def read(x: torch.Tensor) -> torch.Tensor:
        if paired:
            x = torch.cat([x, x[:1].expand_as(x)], 1)
        return enc(x)[0]

    return read, dim


def searched_sets(
    model, read, split: str, per_cat: int, views, seed: int, subsets: int, render: int = 128
):
    """Sequences of ``split`` (``per_cat`` per category, rendered with ``max(views)`` views),
    each searched on ``subsets`` random view subsets of a size in ``views``: a list of dicts
    with the crops' ``fmap``, ``K``, ``masks`` (the view head's) and
    ``true_masks``, the search's ``R0, t0`` and the truth ``R, t`` (canonical
    frame of the subset's first view), and the ``category``. Frames are rendered at ``render``
    pixels (the search downsamples them to its side; the crops are cut from them)."""
    rng = random.Random(seed)
    gen = torch.Generator().manual_seed(seed)
    ds = heldout_dataset(max(views), per_cat, render, split=split, seed=seed, full_frames=True)
    items = []
    for i in range(len(ds)):
        sample = ds[i]
        mb = to_model_batch(collate([sample]), "cpu")
        sizes = [max(views)] + [rng.choice(views) for _ in range(subsets - 1)]
        for size in sizes[:subsets]:
            idx = torch.tensor(sorted(rng.sample(range(max(views)), size)))
            frames, K = mb["images"][0, idx], mb["K"][0, idx]
            crops, _ = searched_crops(model, frames, K)
            points = oracle_points(sample, idx, crops["boxes"]) if read is None else None
            fmap = read(crops["images"]) if points is None else oracle_features(points, gen)
            true_masks = torch.stack([
                crop_resize(sample["masks"][j].float(), box, 64)
                for j, box in zip(idx.tolist(), crops["boxes"], strict=True)
            ])  # fmt: skip
            R, t = canonicalize(mb["R"][0, idx].double(), mb["t"][0, idx].double(),
                                degenerate="fallback")  # fmt: skip
            items.append({
                "fmap": fmap, "points": points, "K": crops["K"], "masks": crops["masks"],
                "true_masks": true_masks,
                "R0": crops["R_canonical"], "t0": crops["t_canonical"],
                "R": R.float(), "t": t.float(), "category": sample["category"],
            })  # fmt: skip
    return items


def batches(items, batch: int, rng: random.Random, redraw: torch.Generator | None = None):
    """Random batches of items with the same number of views; with ``redraw``, each oracle
    item's features drawn anew at every use."""
    by_c: dict[int, list] = {}
    for it in items:
        by_c.setdefault(len(it["R"]), []).append(it)
    while True:
        group = rng.choice([g for g in by_c.values() if g])
        group = rng.sample(group, min(batch, len(group)))
        if redraw is not None:
            group = [{**g, "fmap": oracle_features(g["points"], redraw)} for g in group]
        yield stack(group)


def stack(group) -> dict[str, torch.Tensor]:
    keys = ("fmap", "K", "masks", "R0", "t0", "R", "t")
    out = {k: torch.stack([g[k] for g in group]) for k in keys}
    out["mask"] = torch.ones(out["R"].shape[:2], dtype=torch.bool)
    return out


def run_refiner(refiner, b, generator=None) -> dict[str, torch.Tensor]:
    """``R_steps, t_steps (T+1, B, C, ...)`` of ``refiner`` from the batch's search poses."""
    R_list, t_list = [b["R0"]], [b["t0"]]
    if isinstance(refiner, HullRefiner):
        refiner.masks, refiner.K = b["masks"], b["K"]
    for R, t in refiner(b["fmap"], b["K"], (64, 64), b["mask"], b["R0"], b["t0"], generator):
        R_list.append(R)
        t_list.append(t)
    return {"R_steps": torch.stack(R_list), "t_steps": torch.stack(t_list)}


def score(items, refiner, seed: int = 0) -> list[float]:
    """Mean RRA@15 over categories (as the held-out metrics average) at every refiner step."""
    gen = torch.Generator().manual_seed(seed)
    per_step: dict[int, list] = {}
    was = refiner.training
    refiner.eval()
    with torch.no_grad():
        for it in items:
            b = stack([it])
            out = run_refiner(refiner, b, gen)
            for k in range(out["R_steps"].shape[0]):
                m = camera_metrics(out["R_steps"][k, 0].double(), out["t_steps"][k, 0].double(),
                                   b["R"][0].double(), b["t"][0].double())  # fmt: skip
                per_step.setdefault(k, []).append({"category": it["category"], **m})
    refiner.train(was)
    return [aggregate_metrics(per_step[k])["mean"]["rra@15"] for k in sorted(per_step)]


def by_views(items):
    out: dict[int, list] = {}
    for it in items:
        out.setdefault(len(it["R"]), []).append(it)
    return dict(sorted(out.items()))


def report(name: str, items, refiner) -> str:
    cells, gains = [], []
    for C, group in by_views(items).items():
        steps = score(group, refiner)
        cells.append(f"C={C}: {100 * steps[0]:.1f} -> {100 * steps[-1]:.1f}")
        gains.append(steps[-1] - steps[0])
    return f"{name}: " + "; ".join(cells) + f"; mean gain {100 * sum(gains) / len(gains):+.1f}"


def train(
    refiner, cfg, items, dev, minutes: float, lr: float, batch: int, seed: int,
    redraw: bool = False, start_noise: float = 0.0,
):  # fmt: skip
    loss_fn = SparsePoseLoss(dataclasses.replace(cfg, loss_on_all_steps=True))
    opt = torch.optim.AdamW(refiner.parameters(), lr=lr, weight_decay=1e-4)
    rng = random.Random(seed)
    gen = torch.Generator().manual_seed(seed)
    deadline, step, t0 = time.perf_counter() + 60 * minutes, 0, time.perf_counter()
    refiner.train()
    for b in batches(items, batch, rng, gen if redraw else None):
        if start_noise:
            b = perturbed_start(b, start_noise, gen)
        if time.perf_counter() > deadline:
            break
        frac = (time.perf_counter() - t0) / (60 * minutes)
        for g in opt.param_groups:
            g["lr"] = lr * 0.5 * (1 + math.cos(math.pi * min(1.0, frac)))
        loss, logs = loss_fn(run_refiner(refiner, b, gen), b)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(refiner.parameters(), 1.0)
        opt.step()
        step += 1
        if step % 200 == 0:
            secs = time.perf_counter() - t0
            deg = f"{logs['rot_deg_init']:.1f} -> {logs['rot_deg_final']:.1f}"
            print(f"step {step} ({secs:.0f} s): loss {logs['loss']:.4f}, deg {deg}", flush=True)
        if step % 1000 == 0 and dev:
            print("  dev steps:", [round(100 * v, 1) for v in score(dev[:64], refiner)], flush=True)
    return step


def main(argv: list[str] | None = None) -> None:
    global ORACLE_CELL
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default=str(shipped_checkpoint()))
    ap.add_argument(
        "--features", default="shipped", help="'shipped', 'oracle' or a pretrain-encoder file"
    )
    ap.add_argument("--init", choices=("shipped", "new"), default="new")
    ap.add_argument("--points", choices=("ball", "hull"), default="ball")
    ap.add_argument("--train-per-cat", type=int, default=8)
    ap.add_argument("--subsets", type=int, default=3)
    ap.add_argument("--dev-per-cat", type=int, default=6)
    ap.add_argument("--minutes", type=float, default=20)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--render", type=int, default=128, help="side of the rendered full frames")
    ap.add_argument("--redraw", action="store_true", help="oracle features drawn at every use")
    ap.add_argument("--refine-steps", type=int, default=None, help="default: the model's")
    ap.add_argument("--oracle-cell", type=int, default=ORACLE_CELL,
                    help="pixels per oracle feature cell (4: the encoder grid)")  # fmt: skip
    ap.add_argument("--start-noise", type=float, default=0.0,
                    help="training starts turned by |N(0, DEG)| per view at every use")  # fmt: skip
    ap.add_argument("--save", default=None, help="write the trained refiner's state dict here")
    args = ap.parse_args(argv)
    ORACLE_CELL = args.oracle_cell
    model = load_model(args.model).eval()
    read, dim = feature_reader(model, args.features)
    t0 = time.perf_counter()
    dev = []
    for C in (3, 5, 9):
        dev += searched_sets(
            model, read, "test", args.dev_per_cat, [C], DEV_SEED + C, 1, args.render
        )
    print(f"dev: {len(dev)} sets in {time.perf_counter() - t0:.0f} s", flush=True)
    pool = searched_sets(model, read, "train", args.train_per_cat, list(range(3, 10)), 4_242,
                         args.subsets, args.render)  # fmt: skip
    print(f"train pool: {len(pool)} sets in {time.perf_counter() - t0:.0f} s", flush=True)
    if args.features == "shipped":
        print(report("shipped refiner", dev, model.refiner), flush=True)
    torch.manual_seed(args.seed)
    cfg = model.cfg.replace(refine_steps=args.refine_steps or model.cfg.refine_steps)
    refiner = (HullRefiner if args.points == "hull" else PoseRefiner)(cfg, dim)
    if args.init == "shipped":
        refiner.load_state_dict(model.refiner.state_dict())
    print(report("untrained", dev, refiner) if args.init == "new" else "", flush=True)
    steps = train(refiner, cfg, pool, dev, args.minutes, args.lr, args.batch, args.seed,
                  args.redraw, args.start_noise)  # fmt: skip
    print(f"trained {steps} steps in {args.minutes} min", flush=True)
    name = f"trained from the search ({args.features}, {args.points}, init {args.init})"
    print(report(name, dev, refiner))
    print("train pool:", report("same", pool[:96], refiner))
    if args.save:
        torch.save(refiner.state_dict(), args.save)


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
