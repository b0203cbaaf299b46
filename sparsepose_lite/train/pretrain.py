"""Pretraining the CNN encoder on the synthetic world, the CPU stand-in for DINO.

The paper freezes a DINO ViT-B/8 that was pretrained on millions of images. A from-scratch CNN
trained only on pose labels learns the camera prior and nothing else: trained for 10-15 CPU
minutes, such a pose regressor stayed at the floors on held-out objects (RRA@15 0.3-4.4 %;
``docs/learnability.md``, its opening). The synthetic world, though, gives dense free labels
for every image, and this module pretrains the encoder on them once, after which
:func:`sparsepose_lite.train.train` can freeze it (``sparsepose-lite train --encoder FILE``,
the model config's ``encoder_weights``), as the paper freezes DINO. This is a **departure**
from the paper; section 1 of ``docs/learnability.md`` measures what each task bought.

The pretext task here is *per-image scene geometry in the camera frame*:

* ``up``: the world's up direction (gravity) in camera coordinates, ``R e_z`` -- what the
  ground plane, the horizon and the upright object say about the camera's pitch and roll;
* ``light``: the direction towards the scene's (world-fixed) light in camera coordinates,
  ``R l`` -- what shading and the contact shadow say about where the camera is around the
  object.

Two non-parallel directions known in two cameras' frames fix their relative rotation, so
features that encode both make wide-baseline relative rotations a smooth function that
``T_init`` and ``N_init`` could learn quickly. Both heads are linear on the global vector, so
the information must be present in it. (Real scenes have gravity and consistent lighting too;
whether a DINO encoder exposes them as well is an open question this stand-in does not answer.)

A second task (``dense_weight``) trains the *feature map* the refiner samples: InfoNCE over
exact cross-view pixel correspondences, which the renderer's depth gives for free (thousands
of labelled matches per image pair, against one pose label per sequence) -- view-invariant
local features, as DINO's are.

``sparsepose-lite pretrain-encoder --out encoder.pt --minutes 8`` trains it; the file holds the
encoder's config fields and state dict and loads with ``weights_only=True``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic_torch_save
from ..model.config import get_preset

# torch, tqdm and the modules that import torch (cameras, data.crops, world, model.encoders) load
# inside the functions: this module is read by --help (sparsepose_lite.cli), which answers without
# torch.

ENCODER_VERSION = "sparsepose-lite-encoder/1"


@dataclass(frozen=True)
class PretrainConfig:
    """Encoder pretraining settings (the encoder's own shape comes from the model preset)."""

    model_preset: str = "cpu"
    image_size: int = 64
    steps: int = 3000
    sequences_per_batch: int = 8
    views_per_sequence: int = 8
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    eval_every: int = 250
    eval_sequences: int = 24
    geometry_weight: float = 1.0
    """Weight of the per-image up/light directions task (0 = off)."""
    dense_weight: float = 0.0
    """Weight of the dense cross-view correspondence task (0 = off)."""
    dense_samples: int = 96
    """Pixels sampled per view pair for the correspondence loss."""
    temperature: float = 0.1


def pretext_batch(step_seed: int, categories, cfg: PretrainConfig, n_seq: int) -> dict:
    """Render ``n_seq * views`` object-centred crops with their labels.

    Returns a dict: ``images (N, 3, S, S)``, ``up``, ``light`` ``(N, 3)`` (camera frame),
    ``depth (N, S, S)`` (crop, nearest), ``K (N, 3, 3)`` (crop), ``R (N, 3, 3)``, ``t (N, 3)``.
    The views of one sequence are consecutive and in a random order (pairs ``(i, i+1)`` of
    one sequence then have random baselines).
    """
    import torch

    from ..data.crops import assemble_views, crop_nearest
    from ..world import make_sequence

    rng = np.random.default_rng(step_seed)
    parts: dict[str, list] = {k: [] for k in ("images", "up", "light", "depth", "K", "R", "t")}
    for _ in range(n_seq):
        cat = categories[int(rng.integers(len(categories)))]
        seq = make_sequence(
            cat, int(rng.integers(2**31 - 1)), n_frames=100, image_size=cfg.image_size
        )
        idx = rng.choice(100, size=cfg.views_per_sequence, replace=False)
        with torch.no_grad():
            r = seq.render(idx.tolist())
        ix = torch.as_tensor(idx)
        v = assemble_views(
            r["rgb"].float(),
            r["mask"].float(),
            seq.orbit.K[ix],
            seq.orbit.R[ix],
            seq.orbit.t[ix],
            cfg.image_size,
            0.1,
            0.4,
        )
        R = seq.orbit.R[ix].float()
        parts["images"].append(v["images"])
        parts["up"].append(R[:, :, 2])  # R @ e_z
        parts["light"].append(R @ seq.scene.light.float())
        parts["depth"].append(
            torch.stack(
                [
                    crop_nearest(d[0], b.long(), cfg.image_size)
                    for d, b in zip(r["depth"], v["boxes"], strict=False)
                ]
            )
        )
        parts["K"].append(v["K"])
        parts["R"].append(v["R"])
        parts["t"].append(v["t"])
    return {k: torch.cat(v) for k, v in parts.items()}


def correspondences(batch, views: int, n_samples: int, generator=None):
    """Exact pixel correspondences between views ``(i, i+1)`` of each sequence of a batch.

    ``n_samples`` pixels with depth are drawn in view i, lifted to 3D with the exact depth,
    and projected into view i+1; they are visible there when inside the image, in front of
    the camera and within 3% of the depth that view i+1 sees at that pixel.

    Args:
        batch: from :func:`pretext_batch` (``depth``, ``K``, ``R``, ``t``; views of a sequence
            consecutive, ``views`` per sequence).

    Returns:
        ``a (P,)``, ``b (P,)`` view indices of the pairs, ``uv_a (P, n, 2)``, ``uv_b (P, n, 2)``
        pixel coordinates (OpenCV), ``visible (P, n)`` bool.
    """
    import torch

    from ..cameras import project, unproject

    N, S = batch["depth"].shape[0], batch["depth"].shape[-1]
    a = torch.tensor([i for i in range(N) if i % views != views - 1])
    b = a + 1
    depth = batch["depth"]
    valid = (depth > 0).flatten(1).float()
    pix = torch.multinomial(valid[a] + 1e-9, n_samples, replacement=True, generator=generator)
    uv_a = torch.stack([pix % S, pix // S], -1).float()
    z_a = depth[a].flatten(1).gather(1, pix)
    X = unproject(uv_a, z_a, batch["K"][a], batch["R"][a], batch["t"][a])
    uv_b, z_b = project(X, batch["K"][b], batch["R"][b], batch["t"][b])
    xb, yb = uv_b[..., 0].round().long(), uv_b[..., 1].round().long()
    inside = (xb >= 0) & (xb < S) & (yb >= 0) & (yb < S) & (z_b > 0)
    d_b = depth[b].flatten(1).gather(1, yb.clamp(0, S - 1) * S + xb.clamp(0, S - 1))
    visible = inside & (z_a > 0) & ((d_b - z_b).abs() < 0.03 * z_b)
    return a, b, uv_a, uv_b, visible


def sample_at(fmap, uv, size: int):
    """Bilinear samples ``(P, D, n)`` of maps ``(P, D, h, w)`` covering a ``size``-pixel image."""
    import torch.nn.functional as F

    grid = (uv + 0.5) / size * 2 - 1
    return F.grid_sample(fmap, grid[:, None], align_corners=False)[:, :, 0]


def dense_correspondence_loss(
    fmap, batch, views: int, n_samples: int, temperature: float, generator=None
):
    """InfoNCE on the exact correspondences of :func:`correspondences`.

    Each sampled feature of view i must pick its own match (cosine similarity / temperature)
    among the matches of all samples of the pair in view i+1; invisible samples are ignored.

    Args:
        fmap: ``(N, D, h, w)`` feature maps (covering the whole crop).
        batch: from :func:`pretext_batch`.

    Returns:
        ``(loss, top1)``: the mean cross-entropy and the fraction of visible samples whose most
        similar candidate is the right one (chance: 1 / n_samples).
    """
    import torch
    import torch.nn.functional as F

    S = batch["depth"].shape[-1]
    a, b, uv_a, uv_b, vis = correspondences(batch, views, n_samples, generator)
    fa = F.normalize(sample_at(fmap[a], uv_a, S), dim=1)  # (P, D, n)
    fb = F.normalize(sample_at(fmap[b], uv_b, S), dim=1)
    logits = torch.einsum("pdi,pdj->pij", fa, fb) / temperature
    logits = logits.masked_fill(~vis[:, None, :], -1e4)
    target = torch.arange(n_samples).expand(len(a), n_samples)
    ce = F.cross_entropy(logits.flatten(0, 1), target.flatten(), reduction="none")
    w = vis.flatten().float()
    loss = (ce * w).sum() / w.sum().clamp_min(1)
    top1 = ((logits.argmax(-1) == target) & vis).sum() / vis.sum().clamp_min(1)
    return loss, float(top1)


def _angles_deg(pred, target):
    import torch

    cos = torch.nn.functional.cosine_similarity(pred, target, dim=-1).clamp(-1, 1)
    return torch.rad2deg(torch.acos(cos))


def build_pretrain_model(cfg: PretrainConfig):
    """The model preset's CNN encoder with a linear 6-number head on its global vector."""
    import torch

    from ..model.encoders import build_encoder

    mcfg = get_preset(cfg.model_preset).replace(image_size=cfg.image_size, freeze_encoder=False)
    if mcfg.encoder != "cnn":
        raise ValueError(
            f"pretraining is for the CNN encoder; preset {cfg.model_preset!r} uses {mcfg.encoder!r}"
        )
    encoder = build_encoder(mcfg)
    head = torch.nn.Linear(encoder.global_dim, 6)
    return mcfg, encoder, head


def _pretext_loss(encoder, head, b: dict, cfg: PretrainConfig, generator):
    """The weighted loss of the two tasks on a batch ``b`` of :func:`pretext_batch`."""
    import torch

    fmap, g = encoder(b["images"])
    loss = fmap.new_zeros(())
    if cfg.geometry_weight > 0:
        p = head(g)
        cos = torch.nn.functional.cosine_similarity
        loss = loss + cfg.geometry_weight * (
            (1 - cos(p[:, :3], b["up"], dim=-1)).mean()
            + (1 - cos(p[:, 3:], b["light"], dim=-1)).mean()
        )
    if cfg.dense_weight > 0:
        dl, _ = dense_correspondence_loss(
            fmap, b, cfg.views_per_sequence, cfg.dense_samples, cfg.temperature, generator
        )
        loss = loss + cfg.dense_weight * dl
    return loss


def _heldout_errors(encoder, head, val: dict, cfg: PretrainConfig) -> dict[str, float]:
    """Median angle errors (degrees) of the up and light directions on the held-out batch
    ``val``, and the correspondence top-1 among 64 candidates (fixed draws)."""
    import torch

    encoder.eval()
    with torch.no_grad():
        fmap, g = encoder(val["images"])
        p = head(g)
        _, top1 = dense_correspondence_loss(
            fmap, val, cfg.views_per_sequence, 64, cfg.temperature, torch.Generator().manual_seed(0)
        )
    encoder.train()
    return {
        "up_median_deg": _angles_deg(p[:, :3], val["up"]).median().item(),
        "light_median_deg": _angles_deg(p[:, 3:], val["light"]).median().item(),
        "match_top1": top1,
    }


def _save_encoder(out, cfg: PretrainConfig, mcfg, encoder, head, history, minutes) -> None:
    """The encoder file, written atomically (loads with ``weights_only=True``)."""
    state = {
        "version": ENCODER_VERSION,
        "config": mcfg.to_dict(),
        "pretrain": json.dumps(asdict(cfg)),
        "encoder": encoder.state_dict(),
        "head": head.state_dict(),
        "history": json.dumps(history),
        "minutes": minutes,
    }
    atomic_torch_save(state, out)


def pretrain_encoder(
    cfg: PretrainConfig,
    out: str | Path,
    max_minutes: float | None = None,
    progress: bool = True,
    log=print,
) -> dict[str, Any]:
    """Pretrain and save the encoder; returns held-out median angle errors (degrees).

    The geometry task trains the global vector; the correspondence task (``dense_weight``)
    trains the feature map the refiner samples (``to_features`` and the stages below it).

    Returns:
        the last evaluation (``step``, ``minutes``, ``up_median_deg``, ``light_median_deg``,
        ``match_top1``) and ``history``, every evaluation's row.
    """
    import torch
    from tqdm import tqdm

    from ..world import TEST_CATEGORIES, TRAIN_CATEGORIES

    torch.manual_seed(cfg.seed)
    mcfg, encoder, head = build_pretrain_model(cfg)
    params = list(encoder.parameters()) + list(head.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=cfg.steps, pct_start=0.05
    )
    val = pretext_batch(999_999, list(TEST_CATEGORIES), cfg, cfg.eval_sequences)
    history: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    deadline = None if max_minutes is None else t_start + 60 * max_minutes

    def evaluate(step: int) -> dict[str, Any]:
        err = _heldout_errors(encoder, head, val, cfg)
        row = {
            "step": step,
            "minutes": round((time.perf_counter() - t_start) / 60, 2),
            "up_median_deg": round(err["up_median_deg"], 2),
            "light_median_deg": round(err["light_median_deg"], 2),
            "match_top1": round(err["match_top1"], 4),
        }
        history.append(row)
        log(
            f"step {step}: held-out median error up {err['up_median_deg']:.1f} deg, light "
            f"{err['light_median_deg']:.1f} deg, correspondence top-1 "
            f"{100 * err['match_top1']:.1f}% (of 64)"
        )
        return row

    gen = torch.Generator().manual_seed(cfg.seed)
    evaluate(0)
    bar = tqdm(range(cfg.steps), desc="pretrain encoder", disable=not progress, dynamic_ncols=True)
    step = 0
    for step in bar:
        seed = cfg.seed * 1_000_003 + step
        b = pretext_batch(seed, list(TRAIN_CATEGORIES), cfg, cfg.sequences_per_batch)
        loss = _pretext_loss(encoder, head, b, cfg, gen)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        bar.set_postfix(loss=f"{float(loss.detach()):.3f}")
        if (step + 1) % cfg.eval_every == 0:
            evaluate(step + 1)
        if deadline is not None and time.perf_counter() > deadline:
            break
    bar.close()
    final = evaluate(step + 1)
    _save_encoder(out, cfg, mcfg, encoder, head, history, final["minutes"])
    return {"history": history, **final}


# ----------------------------------------------------------------------------- CLI


def configure_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="where to write the encoder file (.pt)")
    p.add_argument(
        "--preset",
        default="cpu",
        help="model preset whose CNN is pretrained (default: %(default)s)",
    )
    p.add_argument(
        "--steps",
        type=int,
        default=PretrainConfig.steps,
        help="training steps (default: %(default)s)",
    )
    p.add_argument("--minutes", type=float, help="stop after this much time")
    p.add_argument(
        "--image-size",
        type=int,
        default=PretrainConfig.image_size,
        help="side of the rendered crops in pixels (default: %(default)s)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the data and the weights (default: %(default)s)",
    )
    p.add_argument(
        "--geometry-weight",
        type=float,
        default=PretrainConfig.geometry_weight,
        help="weight of the up/light direction task (0 = off; default: %(default)s)",
    )
    p.add_argument(
        "--dense-weight",
        type=float,
        default=PretrainConfig.dense_weight,
        help="weight of the dense correspondence task (0 = off; default: %(default)s)",
    )
    p.add_argument("--no-progress", action="store_true")


def main(args: argparse.Namespace) -> int:
    cfg = PretrainConfig(
        model_preset=args.preset,
        steps=args.steps,
        image_size=args.image_size,
        seed=args.seed,
        geometry_weight=args.geometry_weight,
        dense_weight=args.dense_weight,
    )
    r = pretrain_encoder(cfg, args.out, max_minutes=args.minutes, progress=not args.no_progress)
    print(
        f"wrote {args.out}: held-out median error up {r['up_median_deg']:.1f} deg, "
        f"light {r['light_median_deg']:.1f} deg, correspondence top-1 "
        f"{100 * r['match_top1']:.1f}% after {r['minutes']:.1f} min"
    )
    return 0
