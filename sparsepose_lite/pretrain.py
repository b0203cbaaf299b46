"""Pretraining the CNN encoder on the synthetic world, the CPU stand-in for DINO.

The paper freezes a DINO ViT-B/8 that was pretrained on millions of images. A from-scratch CNN
trained only on pose labels learns the camera prior and nothing else (``DESIGN.md``, "What is
already known"). The synthetic world, though, gives dense free labels for every image, and
this module pretrains the encoder on them once, after which :mod:`sparsepose_lite.train` can
freeze it (``RunConfig.encoder_checkpoint``), as the paper freezes DINO. This is a
**departure** from the paper, measured with and without in the model card.

The pretext task here is *per-image scene geometry in the camera frame*:

* ``up``: the world's up direction (gravity) in camera coordinates, ``R e_z`` -- what the
  ground plane, the horizon and the upright object say about the camera's pitch and roll;
* ``light``: the direction towards the scene's (world-fixed) light in camera coordinates,
  ``R l`` -- what shading and the contact shadow say about where the camera is around the
  object.

Two non-parallel directions known in two cameras' frames fix their relative rotation, so
features that encode both make wide-baseline relative rotations a smooth function that
``T_init`` and ``N_init`` can learn quickly. Both heads are linear on the global vector, so
the information must be present in it. (Real scenes have gravity and consistent lighting too;
whether a DINO encoder exposes them as well is an open question this stand-in does not answer.)

``sparsepose-lite pretrain-encoder --out encoder.pt --minutes 8`` trains it; the file holds the
encoder's config fields and state dict and loads with ``weights_only=True``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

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


def _batch(step_seed: int, categories, cfg: PretrainConfig, n_seq: int):
    """Render ``n_seq * views`` crops with their camera-frame up and light directions."""
    import numpy as np
    import torch

    from .data.dataset import assemble_views
    from .world import make_sequence

    rng = np.random.default_rng(step_seed)
    imgs, ups, lights = [], [], []
    for _ in range(n_seq):
        cat = categories[int(rng.integers(len(categories)))]
        seq = make_sequence(cat, int(rng.integers(2**31 - 1)), n_frames=100, image_size=cfg.image_size)
        idx = np.sort(rng.choice(100, size=cfg.views_per_sequence, replace=False))
        with torch.no_grad():
            r = seq.render(idx.tolist())
        ix = torch.as_tensor(idx)
        v = assemble_views(r["rgb"].float(), r["mask"].float(), seq.orbit.K[ix], seq.orbit.R[ix],
                           seq.orbit.t[ix], cfg.image_size, 0.1, 0.4)
        R = seq.orbit.R[ix].float()
        imgs.append(v["images"])
        ups.append(R[:, :, 2])  # R @ e_z
        lights.append(R @ seq.scene.light.float())
    return torch.cat(imgs), torch.cat(ups), torch.cat(lights)


def _angles_deg(pred, target):
    import torch

    cos = torch.nn.functional.cosine_similarity(pred, target, dim=-1).clamp(-1, 1)
    return torch.rad2deg(torch.acos(cos))


def build_pretrain_model(cfg: PretrainConfig):
    """The model preset's CNN encoder with a linear 6-number head on its global vector."""
    import torch

    from .model.config import get_preset
    from .model.encoders import build_encoder

    mcfg = get_preset(cfg.model_preset).replace(image_size=cfg.image_size, freeze_encoder=False)
    if mcfg.encoder != "cnn":
        raise ValueError(f"pretraining is for the CNN encoder; preset {cfg.model_preset!r} "
                         f"uses {mcfg.encoder!r}")
    encoder = build_encoder(mcfg)
    head = torch.nn.Linear(encoder.global_dim, 6)
    return mcfg, encoder, head


def pretrain_encoder(cfg: PretrainConfig, out: str | Path, max_minutes: float | None = None,
                     progress: bool = True, log=print) -> dict[str, Any]:
    """Pretrain and save the encoder; returns held-out median angle errors (degrees).

    The feature-map projection (``to_features``) gets no gradient from this task: it stays as
    initialised, and the pose training that follows trains it unless frozen with the rest.
    """
    import torch
    from tqdm import tqdm

    from .world import TEST_CATEGORIES, TRAIN_CATEGORIES

    torch.manual_seed(cfg.seed)
    mcfg, encoder, head = build_pretrain_model(cfg)
    params = list(encoder.parameters()) + list(head.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=cfg.steps,
                                                pct_start=0.05)
    val = _batch(999_999, list(TEST_CATEGORIES), cfg, cfg.eval_sequences)
    history = []
    t_start = time.perf_counter()
    deadline = None if max_minutes is None else t_start + 60 * max_minutes

    def evaluate(step):
        encoder.eval()
        with torch.no_grad():
            _, g = encoder(val[0])
            p = head(g)
        encoder.train()
        e_up = _angles_deg(p[:, :3], val[1]).median().item()
        e_light = _angles_deg(p[:, 3:], val[2]).median().item()
        row = {"step": step, "minutes": round((time.perf_counter() - t_start) / 60, 2),
               "up_median_deg": round(e_up, 2), "light_median_deg": round(e_light, 2)}
        history.append(row)
        log(f"step {step}: held-out median error up {e_up:.1f} deg, light {e_light:.1f} deg")
        return row

    evaluate(0)
    bar = tqdm(range(cfg.steps), desc="pretrain encoder", disable=not progress, dynamic_ncols=True)
    step = 0
    for step in bar:
        images, up, light = _batch(cfg.seed * 1_000_003 + step, list(TRAIN_CATEGORIES), cfg,
                                   cfg.sequences_per_batch)
        _, g = encoder(images)
        p = head(g)
        loss = (1 - torch.nn.functional.cosine_similarity(p[:, :3], up, dim=-1)).mean() + \
               (1 - torch.nn.functional.cosine_similarity(p[:, 3:], light, dim=-1)).mean()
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
    state = {"version": ENCODER_VERSION, "config": mcfg.to_dict(), "pretrain": json.dumps(asdict(cfg)),
             "encoder": encoder.state_dict(), "head": head.state_dict(),
             "history": json.dumps(history), "minutes": final["minutes"]}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    torch.save(state, tmp)
    os.replace(tmp, out)
    return {"history": history, **final}


def load_pretrained_encoder(path: str | Path, model) -> None:
    """Load an encoder file written by :func:`pretrain_encoder` into ``model.encoder``.

    Raises:
        FileNotFoundError: no such file.
        ValueError: another version, or an encoder of another shape than ``model``'s.
    """
    import torch

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"encoder checkpoint {path} not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # a corrupt or foreign file
        raise ValueError(f"{path}: not a readable encoder checkpoint ({err.__class__.__name__})") from None
    if not isinstance(state, dict) or state.get("version") != ENCODER_VERSION:
        raise ValueError(f"{path}: not a {ENCODER_VERSION} file (got version "
                         f"{state.get('version') if isinstance(state, dict) else None!r})")
    own = model.encoder.state_dict()
    theirs = state["encoder"]
    bad = [k for k in own if k not in theirs or theirs[k].shape != own[k].shape]
    missing_ok = [k for k in bad if k.startswith("to_features")]
    bad = [k for k in bad if k not in missing_ok]
    if bad:
        raise ValueError(f"{path}: encoder shape differs from the model's at {bad[:4]} "
                         "(pretrained with another model preset?)")
    own.update({k: v for k, v in theirs.items() if k in own and k not in missing_ok})
    model.encoder.load_state_dict(own)


# ----------------------------------------------------------------------------- CLI


def configure_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="where to write the encoder file (.pt)")
    p.add_argument("--preset", default="cpu", help="model preset whose CNN is pretrained")
    p.add_argument("--steps", type=int, default=PretrainConfig.steps)
    p.add_argument("--minutes", type=float, help="stop after this much time")
    p.add_argument("--image-size", type=int, default=PretrainConfig.image_size)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true")


def main(args: argparse.Namespace) -> int:
    cfg = PretrainConfig(model_preset=args.preset, steps=args.steps, image_size=args.image_size,
                         seed=args.seed)
    r = pretrain_encoder(cfg, args.out, max_minutes=args.minutes, progress=not args.no_progress)
    print(f"wrote {args.out}: held-out median error up {r['up_median_deg']:.1f} deg, "
          f"light {r['light_median_deg']:.1f} deg after {r['minutes']:.1f} min")
    return 0
