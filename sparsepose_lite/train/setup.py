"""Setting a training run up (:func:`prepare_run`): the processes and the device, the model (its
config, ``init_from``, ``train_only``), the optimiser and its schedule, the checkpointer, and
the step the run starts from (0, or the checkpoint's with ``resume``)."""

from __future__ import annotations

import importlib
import os
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist

from ..model import SparsePose
from ..model.config import TRAINING_FIELDS, SparsePoseConfig, config_differences, get_preset
from ..model.inference import load_model
from ..model.pipeline import split_config
from .checkpoint import Checkpointer
from .config import RunConfig, frame_window_at
from .data import describe, training_dataset


@dataclass(frozen=True)
class Processes:
    """Where this process stands in a ``torchrun`` job (one process: rank 0 of 1)."""

    world_size: int = 1
    rank: int = 0
    local_rank: int = 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Rank 0, the process that writes files and evaluates."""
        return self.rank == 0

    @classmethod
    def from_environment(cls) -> Processes:
        """From torchrun's ``WORLD_SIZE``, ``RANK`` and ``LOCAL_RANK``."""
        env = os.environ
        return cls(
            int(env.get("WORLD_SIZE", "1")),
            int(env.get("RANK", "0")),
            int(env.get("LOCAL_RANK", "0")),
        )


def init_device(device: str, procs: Processes):
    """The ``torch.device`` of this process; joins the process group when distributed
    (``nccl`` on CUDA, ``gloo`` on a CPU; under torchrun ``cuda`` is ``cuda:LOCAL_RANK``)."""
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available (use --device cpu)")
    if procs.distributed:
        if not dist.is_initialized():
            dist.init_process_group("nccl" if device == "cuda" else "gloo")
        if device == "cuda":
            device = f"cuda:{procs.local_rank}"
            torch.cuda.set_device(procs.local_rank)
    return torch.device(device)


def model_config(cfg: RunConfig):
    """The run's :class:`~sparsepose_lite.model.config.SparsePoseConfig`: the model preset, the
    run's input side, then the overrides (read as a checkpoint's stored config is,
    :func:`~sparsepose_lite.model.pipeline.split_config`, so that an older run's config.json
    still reads; then ``from_dict``, which validates them and turns JSON lists back into
    tuples)."""

    preset = get_preset(cfg.model_preset).to_dict()
    fields, search = split_config({**preset, "image_size": cfg.image_size, **cfg.model_overrides})
    if search is not None:
        raise ValueError(
            f"model_overrides: search={search!r}: the search stage is no longer part of the "
            "model config; train its view head with --stage view-head"
        )
    model_cfg = SparsePoseConfig.from_dict(fields)
    if model_cfg.encoder == "dino":
        try:
            importlib.import_module("timm")
        except ImportError:
            raise ValueError(
                "encoder 'dino' needs timm, which is not installed: "
                "pip install 'sparsepose-lite[dino]'"
            ) from None
    return model_cfg


def _load_init_weights(model, cfg: RunConfig) -> None:
    """``cfg.init_from``'s weights into ``model``; its config may differ only in the training
    fields."""
    start = load_model(cfg.init_from)
    diff = {
        k: v
        for k, v in config_differences(start.cfg, model.cfg).items()
        if k not in TRAINING_FIELDS
    }
    if diff:
        raise ValueError(
            f"--init-from {cfg.init_from}: its model config differs from this run's in "
            + ", ".join(f"{k}={a!r} (run: {b!r})" for k, (a, b) in diff.items())
            + "; pass the same --set switches (only the training fields "
            f"{', '.join(TRAINING_FIELDS)} may differ)"
        )
    model.load_state_dict(start.paper.state_dict())


def _freeze_all_but(model, parts: tuple[str, ...]) -> None:
    """Freeze every part of ``model`` but ``parts`` (the loss's own parameters always train)."""
    known = {name for name, _ in model.named_children()} - {"loss_fn"}
    unknown = sorted(set(parts) - known)
    if unknown:
        raise ValueError(f"train_only: unknown parts {unknown}; choose from {sorted(known)}")
    for name, child in model.named_children():
        if name not in parts and name != "loss_fn":
            child.requires_grad_(False)


def build_model(cfg: RunConfig, resume: bool):
    """The run's model, initialised from ``cfg.seed`` (or ``cfg.init_from`` on a new run), with
    the parts outside ``cfg.train_only`` frozen. The seeds are set here, so that every draw of
    the run follows from ``cfg.seed``."""

    model_cfg = model_config(cfg)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    random.seed(cfg.seed)
    model = SparsePose(model_cfg)
    if cfg.init_from and not resume:
        _load_init_weights(model, cfg)
    if cfg.train_only:
        _freeze_all_but(model, cfg.train_only)
    return model


@dataclass
class Run:
    """Everything the loop works on. ``step`` and ``train_seconds`` advance as it trains.

    ``model`` is the bare model (its loss, its checkpoints); ``net`` is what the forward pass
    calls (the DistributedDataParallel wrapper when distributed, else ``model``). ``data`` is
    the training dataset of the curriculum stage the run starts in.
    """

    cfg: RunConfig
    out: Path
    procs: Processes
    device: Any
    model: Any
    net: Any
    params: list
    opt: Any
    sched: Any
    point_gen: Any
    checkpointer: Checkpointer
    data: Any
    step: int = 0
    train_seconds: float = 0.0


def _check_views(cfg: RunConfig, max_views: int) -> None:
    """``ValueError`` if the run would show the model more views than it takes."""
    most = max(cfg.views[1], *cfg.eval_views)
    if most > max_views:
        raise ValueError(
            f"--views {cfg.views[0]}-{cfg.views[1]} (held-out C {list(cfg.eval_views)}): this "
            f"model takes at most {max_views} views; ask for fewer, or --set max_views={most}"
        )


def prepare_run(cfg: RunConfig, out_dir: str | Path, device: str, resume: bool) -> Run:
    """Set up a run as :func:`~sparsepose_lite.train.train` documents its arguments: a new run
    folder (refused if it already holds a run) or the resumed state of ``out_dir``. Training
    data that cannot fill a batch is refused before the folder is written; the main process
    prints what the run trains on."""
    procs = Processes.from_environment()
    dev = init_device(device, procs)
    out = Path(out_dir)
    model = build_model(cfg, resume).to(dev)
    _check_views(cfg, model.cfg.max_views)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=cfg.lr)
    sched = torch.optim.lr_scheduler.StepLR(
        opt, step_size=cfg.lr_decay_step, gamma=1.0 / cfg.lr_decay_factor
    )
    # the refiner's sample points come from a generator of the run's own, saved in checkpoints
    point_gen = torch.Generator(device=dev).manual_seed(cfg.seed * 1000 + 17 + procs.rank)
    ckpt = Checkpointer(cfg, out, model, opt, sched, point_gen, procs.is_main)
    step, seconds = ckpt.resume(dev) if resume else (0, 0.0)
    data = training_dataset(cfg, frame_window_at(cfg, step), procs.rank)
    about = describe(cfg, data)
    if not resume:
        ckpt.start()
    if procs.is_main:
        print(about)
    net = model
    if procs.distributed:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[procs.local_rank] if dev.type == "cuda" else None
        )
    return Run(
        cfg, out, procs, dev, model, net, params, opt, sched, point_gen, ckpt, data, step, seconds
    )
