"""Training: ``sparsepose-lite train``, on a CPU by default, on GPUs through ``torchrun`` + DDP.

One run writes, under ``--out RUN``::

    config.json        the run config (model config, optimisation, data, curriculum)
    checkpoint.pt      the latest state: model, optimizer, scheduler, step, RNG states
                       (written atomically; ``--resume`` continues from it)
    model.pt           the latest model alone (what ``load_model`` and ``evaluate`` read)
    metrics.csv        held-out evaluation every ``eval_every`` steps (RRA@15, CC@0.2, ...)
    learning_curve.png held-out RRA@15 against training time
    train_log.csv      training loss every ``log_every`` steps

The loop is the paper's: Adam, lr 1e-4 decayed once by 10x, C drawn uniformly in [3, 9] per
batch, the loss on the initial estimate and on the last refinement step. Aids to learning that
are *departures* from the paper are switches of :class:`RunConfig`, each off in the ``paper``
preset: a curriculum over the baseline (``curriculum``: frames drawn from a window of the orbit
that widens with the steps) and auxiliary losses (see :mod:`sparsepose_lite.model`).

Multi-GPU / multi-node: ``torchrun --nproc_per_node N -m sparsepose_lite.cli train ...``. Each
rank draws its own sequences (the seed is offset by the rank), gradients are averaged by
DistributedDataParallel, only rank 0 writes files. On a CPU the ``gloo`` backend is used, which
is how the tests check it.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import random
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

RUN_VERSION = "sparsepose-lite-run/1"


@dataclass(frozen=True)
class RunConfig:
    """Everything a training run depends on (the model config is a preset name plus overrides).

    Attributes:
        model_preset: name of a :func:`sparsepose_lite.model.config.get_preset` preset.
        model_overrides: fields of ``SparsePoseConfig`` to change.
        steps: optimisation steps.
        batch_size: sequences per step (per rank).
        lr, lr_decay_step, lr_decay_factor: Adam and the one-step decay of the paper.
        grad_clip: max gradient norm (0 = off). A guard, not in the paper.
        views: (lo, hi) range of C per sequence (the paper: 3..9).
        image_size: input side.
        data: ``"on-the-fly"`` (render the world in memory) or a CO3D-format root.
        train_length: sequences per epoch of the on-the-fly dataset.
        curriculum: ``((step, frame_window), ...)``: from ``step`` on, the C frames come from
            ``frame_window`` consecutive orbit frames (``0`` = the whole orbit). Empty: whole orbit.
            A tuple of windows is a mix, one drawn per sequence (``(6, 40, 0)``: a third each),
            so a stage can widen the baselines without dropping the short ones.
        eval_every, eval_sequences, eval_views: held-out evaluation (test categories, uniform
            protocol, fixed seeds).
        checkpoint_every: steps between checkpoints.
        seed: everything random derives from it.
        num_workers: DataLoader workers rendering data in the background.
    ``init_from``: a ``model.pt`` whose weights start the run (fine-tuning, e.g. widening the
    baselines of a model trained on short arcs); the optimizer starts fresh. Its model config
    must equal this run's.

    A pretrained encoder (``sparsepose-lite pretrain-encoder``) is a model override:
    ``model_overrides={"encoder_weights": PATH, "freeze_encoder": True}`` (``--encoder PATH``).
    """

    model_preset: str = "cpu"
    model_overrides: dict = field(default_factory=dict)
    steps: int = 2000
    batch_size: int = 8
    lr: float = 1e-4
    lr_decay_step: int = 1500
    lr_decay_factor: float = 10.0
    grad_clip: float = 1.0
    views: tuple[int, int] = (3, 9)
    image_size: int = 64
    data: str = "on-the-fly"
    train_length: int = 4000
    n_frames: int = 100
    curriculum: tuple = ()
    eval_every: int = 250
    eval_sequences: int = 8
    eval_views: tuple[int, ...] = (3, 5, 9)
    checkpoint_every: int = 250
    log_every: int = 25
    seed: int = 0
    num_workers: int = 1
    init_from: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["version"] = RUN_VERSION
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunConfig:
        d = dict(d)
        version = d.pop("version", RUN_VERSION)
        if version != RUN_VERSION:
            raise ValueError(f"run config version {version!r}; this code reads {RUN_VERSION!r}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown run config fields {unknown}")
        for k in ("views", "eval_views"):
            if k in d:
                d[k] = tuple(d[k])
        if "curriculum" in d:
            d["curriculum"] = tuple(
                (int(s), tuple(int(v) for v in w) if isinstance(w, (list, tuple)) else int(w))
                for s, w in d["curriculum"]
            )
        return cls(**d)


# Presets: `quick` is the 10-minute laptop run; `cpu` a longer CPU run; `paper` the paper's table.
RUN_PRESETS: dict[str, RunConfig] = {
    "quick": RunConfig(
        model_preset="quick",
        steps=1200,
        batch_size=8,
        lr=3e-4,
        lr_decay_step=1000,
        curriculum=((0, 15), (400, 40), (800, 0)),
        eval_every=200,
    ),
    "cpu": RunConfig(
        model_preset="cpu",
        steps=6000,
        batch_size=8,
        lr=3e-4,
        lr_decay_step=5000,
        curriculum=((0, 15), (1500, 40), (3000, 0)),
        eval_every=500,
    ),
    "paper": RunConfig(
        model_preset="paper",
        steps=500_000,
        batch_size=1,
        lr=1e-4,
        lr_decay_step=250_000,
        grad_clip=0.0,
        image_size=224,
        eval_every=10_000,
        checkpoint_every=5_000,
        eval_sequences=100,
        eval_views=(3, 4, 5, 6, 7, 8, 9),
    ),
}


def get_run_preset(name: str, **overrides: Any) -> RunConfig:
    """A :class:`RunConfig` preset (``quick``, ``cpu``, ``paper``) with ``overrides`` applied."""
    if name not in RUN_PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(RUN_PRESETS)}")
    return replace(RUN_PRESETS[name], **overrides)


def frame_window_at(cfg: RunConfig, step: int) -> int | tuple[int, ...] | None:
    """The curriculum's frame window at ``step``: an int, a tuple (a mix of windows, ``0`` in
    it = the whole orbit) or ``None`` (frames from the whole orbit)."""
    window: int | tuple[int, ...] = 0
    for start, w in cfg.curriculum:
        if step >= start:
            window = tuple(int(v) for v in w) if isinstance(w, (list, tuple)) else int(w)
    if isinstance(window, tuple):
        if len(set(window)) == 1:
            window = window[0]
        else:
            return window
    return window or None


def widest_window(window: int | tuple[int, ...] | None) -> int | None:
    """The widest finite window of a curriculum stage (``None``: the stage reaches the whole
    orbit, which the held-out evaluation scores already).

    >>> widest_window((6, 40)), widest_window((6, 0)), widest_window(15), widest_window(None)
    (40, None, 15, None)
    """
    if window is None:
        return None
    ws = window if isinstance(window, tuple) else (window,)
    return None if 0 in ws else max(ws)


def window_label(window: int | tuple[int, ...] | None) -> str:
    """``"6+40+0"`` for a mix, ``"15"``, ``"0"`` for the whole orbit (the train log's column).

    >>> window_label((6, 40, 0)), window_label(15), window_label(None)
    ('6+40+0', '15', '0')
    """
    if window is None:
        return "0"
    return "+".join(str(w) for w in window) if isinstance(window, tuple) else str(window)


# ----------------------------------------------------------------------------- helpers


def atomic_torch_save(obj: Any, path: Path) -> None:
    """``torch.save`` to a temporary file in the same folder, then ``os.replace``."""
    import torch

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def atomic_write_text(path: Path, text: str) -> None:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def append_csv(path: Path, row: dict[str, Any]) -> None:
    """Append ``row`` to a CSV (header written with the first row)."""
    new = not Path(path).exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def to_model_batch(sample: dict[str, Any], device) -> dict[str, Any]:
    """A collated dataset batch -> the model's batch dict (canonical poses, ``mask``)."""
    return {
        "images": sample["images"].to(device, non_blocking=True),
        "K": sample["K"].to(device),
        "R": sample["R_canonical"].to(device),
        "t": sample["t_canonical"].to(device),
        "mask": sample["view_mask"].to(device),
    }


def _rng_state() -> dict[str, Any]:
    import numpy as np
    import torch

    state = {
        "torch": torch.get_rng_state(),
        "python": list(random.getstate()[1]),
        "python_pos": random.getstate()[2],
        "numpy": torch.from_numpy(np.random.get_state()[1].astype(np.int64)),
        "numpy_pos": int(np.random.get_state()[2]),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_rng_state(state: dict[str, Any]) -> None:
    import numpy as np
    import torch

    torch.set_rng_state(state["torch"])
    random.setstate((3, tuple(int(x) for x in state["python"]), state["python_pos"]))
    np.random.set_state(
        ("MT19937", state["numpy"].numpy().astype(np.uint32), state["numpy_pos"], 0, 0.0)
    )
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


# ----------------------------------------------------------------------------- evaluation


def evaluate_model(
    model,
    cfg: RunConfig,
    device,
    views=None,
    sequences=None,
    split="test",
    frame_window: int | None = None,
) -> dict[str, float]:
    """Held-out metrics of ``model`` on the world's test categories (uniform protocol).

    For each C in ``views`` and each category, ``sequences`` sequences; metrics per sequence by
    :func:`sparsepose_lite.metrics.camera_metrics`, then averaged per category, then over
    categories. Returns ``{"rra@15/C=3": ..., "rra@15": mean over C, ...}`` for the refined
    output and the initial estimate (``init_`` prefix). ``frame_window`` restricts the views to
    that many consecutive orbit frames (how a curriculum's current stage is scored).
    """
    import torch

    from .data.dataset import OnTheFlyDataset, collate
    from .metrics import METRIC_KEYS, aggregate_metrics, camera_metrics

    views = tuple(views or cfg.eval_views)
    sequences = int(sequences or cfg.eval_sequences)
    model_was_training = model.training
    model.eval()
    results: dict[str, float] = {}
    per_c: dict[str, list[float]] = {}
    for C in views:
        from .world import TEST_CATEGORIES, TRAIN_CATEGORIES

        n = sequences * len(TEST_CATEGORIES if split == "test" else TRAIN_CATEGORIES)
        ds = OnTheFlyDataset(
            split=split,
            num_views=C,
            image_size=cfg.image_size,
            length=n,
            n_frames=cfg.n_frames,
            mode="eval",
            seed=10_000 + C,
            frame_window=frame_window,
            # RelPose's uniform protocol spans the whole orbit; inside a window
            # the views are a fixed-seed random subset
            protocol="random" if frame_window else "uniform",
        )
        records = {"final": [], "init": []}
        gen = torch.Generator(device="cpu").manual_seed(1234 + C)
        for start in range(0, n, 8):
            batch = collate([ds[i] for i in range(start, min(n, start + 8))])
            mb = to_model_batch(batch, device)
            with torch.no_grad():
                out = model(mb["images"], mb["K"], mb["mask"], generator=gen)
            for b in range(len(batch["category"])):
                for name, (R, t) in (
                    ("final", (out["R"], out["t"])),
                    ("init", (out["R_init"], out["t_init"])),
                ):
                    m = camera_metrics(
                        R[b].double().cpu(),
                        t[b].double().cpu(),
                        mb["R"][b].double().cpu(),
                        mb["t"][b].double().cpu(),
                    )
                    records[name].append({"category": batch["category"][b], **m})
        for name, recs in records.items():
            agg = aggregate_metrics(recs)["mean"]
            prefix = "" if name == "final" else "init_"
            for k in METRIC_KEYS:
                results[f"{prefix}{k}/C={C}"] = agg[k]
                per_c.setdefault(f"{prefix}{k}", []).append(agg[k])
    for k, v in per_c.items():
        results[k] = sum(v) / len(v)
    model.train(model_was_training)
    return results


def plot_learning_curve(metrics_csv: Path, out_png: Path) -> None:
    """Held-out RRA@15 (refined and initial) against training minutes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(metrics_csv)))
    if not rows:
        return
    minutes = [float(r["train_seconds"]) / 60 for r in rows]
    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=100)
    for key, label in (
        ("rra@15", "RRA@15 refined"),
        ("init_rra@15", "RRA@15 initial estimate"),
        ("cc@0.2", "CC@0.2"),
        ("win_rra@15", "RRA@15 on the curriculum's window"),
    ):
        if key in rows[0]:
            ax.plot(
                minutes,
                [100 * float(r[key]) for r in rows],
                marker="o",
                ms=3,
                label=label,
                ls=":" if key.startswith("win_") else "-",
            )
    ax.set_xlabel("training time (minutes)")
    ax.set_ylabel("held-out accuracy (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("held-out test categories, mean over C", fontsize=9)
    fig.tight_layout()
    tmp = Path(out_png).with_name(f".{Path(out_png).name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, out_png)


# ----------------------------------------------------------------------------- the loop


class NonFiniteLossError(RuntimeError):
    """Training produced a NaN or infinite loss; the last good checkpoint is kept."""


def _dist_info() -> tuple[int, int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    return world, rank, local


def train(
    cfg: RunConfig,
    out_dir: str | Path,
    device: str = "cpu",
    resume: bool = False,
    max_minutes: float | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train a SparsePose model as ``cfg`` says; files go to ``out_dir`` (see module doc).

    Args:
        cfg: the run config.
        out_dir: run folder.
        device: ``"cpu"`` or ``"cuda"`` (under torchrun, ``cuda:LOCAL_RANK``).
        resume: continue from ``out_dir/checkpoint.pt`` (its config must equal ``cfg``).
        max_minutes: stop (with a checkpoint) after this much wall time; resume later.
        progress: show a tqdm bar.

    Returns:
        ``{"step", "train_seconds", "last_eval"}``.
    """
    import numpy as np
    import torch
    import torch.distributed as dist
    from tqdm import tqdm

    from .data.dataset import CO3DDataset, OnTheFlyDataset, collate
    from .model import SparsePose
    from .model.config import CHECKPOINT_VERSION, SparsePoseConfig, get_preset
    from .model.inference import save_model

    world_size, rank, local_rank = _dist_info()
    distributed = world_size > 1
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available (use --device cpu)")
    if distributed:
        backend = "nccl" if device == "cuda" else "gloo"
        if not dist.is_initialized():
            dist.init_process_group(backend)
        if device == "cuda":
            device = f"cuda:{local_rank}"
            torch.cuda.set_device(local_rank)
    dev = torch.device(device)
    out = Path(out_dir)
    is_main = rank == 0
    if is_main:
        out.mkdir(parents=True, exist_ok=True)

    ckpt_path = out / "checkpoint.pt"
    start_step, train_seconds = 0, 0.0
    # through from_dict, which validates and turns JSON lists back into tuples
    model_cfg = SparsePoseConfig.from_dict(
        {
            **get_preset(cfg.model_preset).to_dict(),
            "image_size": cfg.image_size,
            **cfg.model_overrides,
        }
    )
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    random.seed(cfg.seed)
    model = SparsePose(model_cfg)
    if cfg.init_from and not resume:
        from .model.inference import load_model

        model.load_state_dict(load_model(cfg.init_from, expected_config=model_cfg).state_dict())
    model = model.to(dev)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=cfg.lr)
    sched = torch.optim.lr_scheduler.StepLR(
        opt, step_size=cfg.lr_decay_step, gamma=1.0 / cfg.lr_decay_factor
    )
    if resume:
        if not ckpt_path.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {ckpt_path}")
        state = torch.load(ckpt_path, map_location=dev, weights_only=True)
        saved = RunConfig.from_dict(json.loads(state["run_config"]))
        if saved != cfg:
            raise ValueError(
                f"--resume: {ckpt_path} was trained with another config; "
                "use the same preset and options, or a new --out"
            )
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        start_step, train_seconds = int(state["step"]), float(state["train_seconds"])
        _set_rng_state(state["rng"])
    elif is_main:
        if ckpt_path.exists():
            raise ValueError(
                f"{out} already holds a run; pass --resume to continue it or choose another --out"
            )
        atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2))

    # the refiner's sample points come from a generator of the run's own, saved in checkpoints
    point_gen = torch.Generator(device=dev).manual_seed(cfg.seed * 1000 + 17 + rank)
    if resume:
        point_gen.set_state(
            state["point_generator"].cpu() if dev.type == "cpu" else state["point_generator"]
        )
    net = model
    if distributed:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[local_rank] if dev.type == "cuda" else None
        )

    def make_dataset(window):
        if cfg.data == "on-the-fly":
            return OnTheFlyDataset(
                split="train",
                num_views=cfg.views,
                image_size=cfg.image_size,
                length=cfg.train_length,
                n_frames=cfg.n_frames,
                mode="train",
                seed=cfg.seed * 1000 + rank,
                frame_window=window,
            )
        return CO3DDataset(
            cfg.data,
            num_views=cfg.views,
            image_size=cfg.image_size,
            mode="train",
            seed=cfg.seed * 1000 + rank,
            frame_window=window,
        )

    def save(step: int, seconds: float) -> None:
        if not is_main:
            return
        state = {
            "version": CHECKPOINT_VERSION,
            "run_config": json.dumps(cfg.to_dict()),
            "config": model_cfg.to_dict(),
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "scheduler": sched.state_dict(),
            "step": step,
            "train_seconds": seconds,
            "rng": _rng_state(),
            "point_generator": point_gen.get_state(),
        }
        atomic_torch_save(state, ckpt_path)
        save_model(
            model,
            out / "model.pt",
            step=step,
            train_seconds=seconds,
            run_config=json.dumps(cfg.to_dict()),
        )

    step = start_step
    last_eval: dict[str, float] = {}
    bar = tqdm(
        total=cfg.steps,
        initial=step,
        disable=not (progress and is_main),
        desc="train",
        dynamic_ncols=True,
    )
    wall0 = time.perf_counter()
    deadline = None if max_minutes is None else wall0 + 60 * max_minutes
    steps_per_epoch = max(1, cfg.train_length // cfg.batch_size)
    window = frame_window_at(cfg, step)
    ds = make_dataset(window)
    model.train()
    try:
        while step < cfg.steps:
            # the data order is a function of the step alone, so a resumed run sees the same
            # batches as an uninterrupted one
            epoch, offset = divmod(step, steps_per_epoch)
            ds.set_epoch(epoch)
            perm = torch.randperm(
                len(ds),
                generator=torch.Generator().manual_seed(cfg.seed * 7919 + epoch * 31 + rank),
            )[: steps_per_epoch * cfg.batch_size]
            loader = torch.utils.data.DataLoader(
                ds,
                batch_size=cfg.batch_size,
                sampler=perm[offset * cfg.batch_size :].tolist(),
                collate_fn=collate,
                num_workers=cfg.num_workers,
                drop_last=True,
                worker_init_fn=_worker_init,
            )
            for sample in loader:
                t0 = time.perf_counter()
                batch = to_model_batch(sample, dev)
                outp = net(batch["images"], batch["K"], batch["mask"], generator=point_gen)
                loss, logs = model.loss_fn(outp, batch)
                if not torch.isfinite(loss):
                    names = ", ".join(
                        f"{c}/{s}"
                        for c, s in zip(sample["category"], sample["sequence_name"], strict=False)
                    )
                    raise NonFiniteLossError(
                        f"non-finite loss ({float(loss)}) at step {step + 1} "
                        f"on the batch [{names}]; "
                        f"the last good checkpoint ({ckpt_path}) is kept"
                    )
                opt.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
                opt.step()
                sched.step()
                step += 1
                train_seconds += time.perf_counter() - t0
                bar.update(1)
                if is_main and (step % cfg.log_every == 0 or step == 1):
                    row = {
                        "step": step,
                        "train_seconds": round(train_seconds, 2),
                        "loss": float(loss.detach()),
                        "lr": sched.get_last_lr()[0],
                        "frame_window": window_label(window),
                    }
                    row.update({k: float(v) for k, v in logs.items()})
                    append_csv(out / "train_log.csv", row)
                    bar.set_postfix(loss=f"{float(loss.detach()):.3f}")
                if is_main and (step % cfg.eval_every == 0 or step == cfg.steps):
                    t_eval = time.perf_counter()
                    last_eval = evaluate_model(model, cfg, dev)
                    # also score the curriculum's current baselines (NaN: whole orbit already)
                    # (the widest window of a mix)
                    scored = widest_window(window)
                    win = evaluate_model(model, cfg, dev, frame_window=scored) if scored else {}
                    last_eval.update(
                        {f"win_{k}": win.get(k, float("nan")) for k in ("rra@15", "init_rra@15")}
                    )
                    row = {
                        "step": step,
                        "train_seconds": round(train_seconds, 2),
                        **{k: round(v, 4) for k, v in last_eval.items()},
                    }
                    append_csv(out / "metrics.csv", row)
                    plot_learning_curve(out / "metrics.csv", out / "learning_curve.png")
                    msg = (
                        f"step {step}: held-out RRA@15 {100 * last_eval['rra@15']:.1f}% "
                        f"(init {100 * last_eval['init_rra@15']:.1f}%), "
                        f"CC@0.2 {100 * last_eval['cc@0.2']:.1f}%"
                    )
                    if scored:
                        msg += (
                            f"; on the {scored}-frame window RRA@15 "
                            f"{100 * last_eval['win_rra@15']:.1f}%"
                        )
                    bar.write(msg + f" [eval {time.perf_counter() - t_eval:.0f}s]")
                if step % cfg.checkpoint_every == 0 or step == cfg.steps:
                    save(step, train_seconds)
                new_window = frame_window_at(cfg, step)
                out_of_time = deadline is not None and time.perf_counter() > deadline
                if step >= cfg.steps or new_window != window or out_of_time:
                    break
            if frame_window_at(cfg, step) != window:
                window = frame_window_at(cfg, step)
                ds = make_dataset(window)
            if deadline is not None and time.perf_counter() > deadline:
                save(step, train_seconds)
                break
    except KeyboardInterrupt:
        save(step, train_seconds)
        raise
    finally:
        bar.close()
        if distributed and dist.is_initialized():
            dist.destroy_process_group()
    return {"step": step, "train_seconds": train_seconds, "last_eval": last_eval}


def _worker_init(worker_id: int) -> None:
    import torch

    torch.set_num_threads(1)


# ----------------------------------------------------------------------------- CLI


def configure_parser(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--data", help="a CO3D-format root (this world's `generate` output or real CO3D)"
    )
    src.add_argument(
        "--on-the-fly",
        action="store_true",
        help="render training data from the synthetic world in memory (default)",
    )
    p.add_argument(
        "--preset",
        default="quick",
        choices=sorted(RUN_PRESETS),
        help="quick: ~10 CPU minutes; cpu: a longer CPU run; paper: the paper's table",
    )
    p.add_argument("--out", required=True, help="run folder (checkpoints, metrics, plots)")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--steps", type=int, help="override the preset's number of steps")
    p.add_argument("--batch-size", type=int, help="sequences per step (per process)")
    p.add_argument("--lr", type=float)
    p.add_argument("--seed", type=int)
    p.add_argument(
        "--curriculum",
        metavar="STEP:WINDOW,...",
        help="frame windows by step, e.g. '0:15,1000:40,2000:0' (0 = whole orbit); "
        "W1+W2 mixes windows, one drawn per sequence, e.g. '0:6,1000:6+40+0'; "
        "'none' trains on the whole orbit from the start (the paper)",
    )
    p.add_argument("--views", metavar="LO-HI", help="range of C per sequence, e.g. 3-9")
    p.add_argument(
        "--encoder",
        metavar="PATH",
        help="start from this pretrained encoder file (sparsepose-lite pretrain-encoder), frozen",
    )
    p.add_argument(
        "--init-from",
        metavar="MODEL",
        help="start from the weights of this model.pt (same model config; fine-tuning)",
    )
    p.add_argument(
        "--max-minutes",
        type=float,
        help="stop after this many minutes with a checkpoint (continue with --resume)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a model config field, e.g. --set n_points=64 (repeatable)",
    )
    p.add_argument("--no-progress", action="store_true")


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_curriculum(text: str) -> tuple:
    """``"0:15,1000:0"`` -> ``((0, 15), (1000, 0))``; ``"none"`` -> ``()``. ``W1+W2+...`` is a
    mix of windows, one drawn per sequence.

    >>> parse_curriculum("0:15, 500:40,1000:0")
    ((0, 15), (500, 40), (1000, 0))
    >>> parse_curriculum("0:6,500:6+40,1000:6+40+0")
    ((0, 6), (500, (6, 40)), (1000, (6, 40, 0)))
    """
    if text.strip().lower() in ("none", ""):
        return ()
    usage = (
        f"--curriculum {text!r}: expected increasing STEP:WINDOW pairs (WINDOW >= 0, or a mix "
        "W1+W2), e.g. 0:15,1000:15+40+0"
    )
    items = []
    try:
        for part in text.split(","):
            step, window = part.split(":")
            ws = tuple(int(v) for v in window.split("+"))
            items.append((int(step), ws if len(ws) > 1 else ws[0]))
    except ValueError:
        raise ValueError(usage) from None
    steps = [s for s, _ in items]
    flat = [v for _, w in items for v in (w if isinstance(w, tuple) else (w,))]
    if min(steps) < 0 or min(flat) < 0 or steps != sorted(steps):
        raise ValueError(usage)
    return tuple(items)


def config_from_args(args: argparse.Namespace) -> RunConfig:
    over: dict[str, Any] = {}
    if args.data:
        if not Path(args.data).is_dir():
            raise FileNotFoundError(f"--data {args.data}: no such folder")
        over["data"] = str(args.data)
    for name, key in (
        ("steps", "steps"),
        ("batch_size", "batch_size"),
        ("lr", "lr"),
        ("seed", "seed"),
    ):
        if getattr(args, name) is not None:
            over[key] = getattr(args, name)
    if getattr(args, "curriculum", None):
        over["curriculum"] = parse_curriculum(args.curriculum)
    if getattr(args, "views", None):
        try:
            lo, hi = (int(v) for v in args.views.split("-"))
        except ValueError:
            raise ValueError(f"--views {args.views!r}: expected LO-HI, e.g. 3-9") from None
        if not 2 <= lo <= hi:
            raise ValueError(f"--views {args.views!r}: need 2 <= LO <= HI")
        over["views"] = (lo, hi)
    if getattr(args, "init_from", None):
        if not Path(args.init_from).is_file():
            raise FileNotFoundError(f"--init-from {args.init_from}: no such file")
        over["init_from"] = str(args.init_from)
    mo: dict[str, Any] = {}
    if getattr(args, "encoder", None):
        if not Path(args.encoder).is_file():
            raise FileNotFoundError(f"--encoder {args.encoder}: no such file")
        mo.update(encoder_weights=str(args.encoder), freeze_encoder=True)
    if args.set:
        for item in args.set:
            if "=" not in item:
                raise ValueError(f"--set {item!r}: expected FIELD=VALUE")
            k, v = item.split("=", 1)
            mo[k.strip()] = _parse_value(v)
    if mo:
        over["model_overrides"] = mo
    preset = get_run_preset(args.preset)
    cfg = get_run_preset(args.preset, **over)
    if cfg.steps != preset.steps:  # keep the decay (and the curriculum) at the same fraction
        frac = cfg.steps / preset.steps
        changes: dict[str, Any] = {"lr_decay_step": max(1, round(preset.lr_decay_step * frac))}
        if "curriculum" not in over:
            changes["curriculum"] = tuple((round(s * frac), w) for s, w in preset.curriculum)
        cfg = replace(cfg, **changes)
    return cfg


def main(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    if args.resume and (Path(args.out) / "config.json").exists():
        cfg = RunConfig.from_dict(json.loads((Path(args.out) / "config.json").read_text()))
    result = train(
        cfg,
        args.out,
        device=args.device,
        resume=args.resume,
        max_minutes=args.max_minutes,
        progress=not args.no_progress,
    )
    ev = result["last_eval"]
    msg = f"trained {result['step']} steps in {result['train_seconds'] / 60:.1f} min"
    if ev:
        msg += f"; held-out RRA@15 {100 * ev['rra@15']:.1f}%, CC@0.2 {100 * ev['cc@0.2']:.1f}%"
    print(msg + f"; run folder {args.out}")
    return 0
