"""The paper's ablations (Sec. 4) on the evaluation protocol: ``reproduce --full``'s step 3.

Every ablation of :data:`~sparsepose_lite.model.config.ABLATIONS` but (1) changes the refiner
alone (its points, its recurrence, its inputs) or its loss, so each is run as a fine-tune from
a shared trunk: the checkpoint's encoder and initializer, frozen, under a **fresh** refiner
built with the ablation's switch and trained alone (``train_only=("refiner",)``) for the same
budget, with the checkpoint's training views (its run config's curriculum), the loss on every
refinement step and the paper's adaptive robust kernel (``robust_scale_init="auto"``; the
plain loss in (6)). Ablation (1), the initial pose alone, needs no training: it is the
checkpoint's own initial estimate (method ``init``). Each is evaluated like the checkpoint,
on the same sequences, into ``OUT/ablations/NAME``.

A departure from the paper, which trains each variant end to end: retraining the trunk per
variant costs hours each on a CPU, and the trunk is what every variant shares.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from .. import train as training
from .._checks import load_torch_file
from ..evaluation import evaluate
from ..model import SparsePose, load_model
from ..model.config import ABLATIONS
from ..model.inference import save_model
from ..train import RunConfig, get_run_preset
from .plan import ABLATION_STEPS, Plan

#: The learning rate of each ablation's refiner (its steps: :data:`.plan.ABLATION_STEPS`).
ABLATION_LR = 1e-3
#: The paper's loss: every ablation but (6) trains with the adaptive robust kernel.
PAPER_LOSS = {"robust_loss": True, "robust_scale_init": "auto", "loss_on_all_steps": True}


def base_run_config(checkpoint: str | os.PathLike):
    """The :class:`~sparsepose_lite.train.RunConfig` the checkpoint was trained with, or the
    ``quick`` preset (with a note) when the checkpoint does not carry a readable one."""

    ckpt = load_torch_file(checkpoint, what="sparsepose-lite checkpoint")
    text = ckpt.get("run_config") if isinstance(ckpt, dict) else None
    if text:
        try:
            return RunConfig.from_dict(json.loads(text)), "the checkpoint's run config"
        except (ValueError, TypeError) as err:
            note = f"quick preset (the checkpoint's run config is unreadable: {err})"
            return get_run_preset("quick"), note
    return get_run_preset("quick"), "quick preset (the checkpoint carries no run config)"


def trunk_start(checkpoint: str | Path, switch: dict[str, Any], path: Path, seed: int) -> Path:
    """Write to ``path`` the start of one ablation: ``checkpoint``'s encoder and initializer
    under a fresh refiner (seeded by ``seed``) whose config has the paper's loss and
    ``switch``. Returns ``path``.

    Raises:
        ValueError: the trunk's weights do not fit the ablation's model (names the keys).
    """
    paper = load_model(checkpoint).paper
    cfg = paper.cfg.replace(**{**PAPER_LOSS, **switch})
    torch.manual_seed(seed)
    model = SparsePose(cfg, load_encoder_weights=False)
    model.initializer.load_state_dict(paper.initializer.state_dict())
    # a model whose refiner reads RGB has no feature head on its encoder: nothing else differs
    missing, unexpected = model.encoder.load_state_dict(paper.encoder.state_dict(), strict=False)
    odd = [k for k in (*missing, *unexpected) if not k.startswith("to_features.")]
    if odd:
        raise ValueError(f"the trunk of {checkpoint} does not fit the ablation {switch}: {odd}")
    save_model(model, path)
    return path


def ablation_config(base: RunConfig, start: Path, steps: int) -> RunConfig:
    """The run config of one ablation: ``base``'s data, views, batch and curriculum, the
    refiner alone trained from ``start`` for ``steps`` steps at :data:`ABLATION_LR`."""
    model_cfg = load_model(start).cfg.to_dict()
    model_cfg.pop("image_size")
    return replace(
        base,
        model_overrides=model_cfg,
        steps=steps,
        lr=ABLATION_LR,
        lr_decay_step=steps,
        init_from=str(start),
        train_only=("refiner",),
        refine_start="init",
    )


def run_ablations(plan: Plan, out: Path, progress: bool = True) -> dict[str, Any]:
    """Train (or resume) and evaluate every ablation into ``out/ablations/NAME`` (the run in
    ``NAME/run``), each from ``plan.checkpoint``'s trunk with the data and views of the run
    config it was trained with (:func:`base_run_config`). Returns the budget and each run's
    time."""
    base, source = base_run_config(plan.checkpoint)
    steps = int(plan.ablation_steps or ABLATION_STEPS)
    info: dict[str, Any] = {
        "budget": {
            "source": source,
            "recipe": "a fresh refiner trained alone on the checkpoint's frozen trunk",
            "steps": steps,
            "batch_size": base.batch_size,
            "lr": ABLATION_LR,
            "curriculum": base.curriculum,
            "data": base.data,
        },
        "runs": {},
    }
    for name, (label, switch) in ABLATIONS.items():
        folder = out / "ablations" / name
        t0 = time.perf_counter()
        if switch.get("init_only"):  # the checkpoint's own initial estimate: nothing to train
            checkpoint, methods = str(plan.checkpoint), ["init"]
        else:
            run_dir = folder / "run"
            run_dir.mkdir(parents=True, exist_ok=True)
            resume = (run_dir / "checkpoint.pt").is_file()
            start = folder / "start.pt"
            if not start.is_file():
                trunk_start(plan.checkpoint, switch, start, base.seed)
            cfg = ablation_config(base, start, steps)
            print(f"reproduce: ablation {label}: the refiner alone, {steps} steps in {run_dir}")
            training.train(cfg, run_dir, resume=resume, progress=progress)
            checkpoint, methods = str(run_dir / "model.pt"), ["sparsepose"]
        evaluate(
            plan.data,
            methods,
            plan.views,
            plan.sequences,
            folder,
            checkpoint=checkpoint,
            categories=plan.categories,
            seed=plan.seed,
            progress=progress,
        )
        info["runs"][name] = {"label": label, "switch": switch, "seconds": time.perf_counter() - t0}
    return info
