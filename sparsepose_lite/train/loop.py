"""The training loop (:func:`train`): data, optimiser, curriculum stages, held-out evaluation,
atomic resumable checkpoints, the NaN guard, and DDP."""

from __future__ import annotations

import json
import os
import random
import time
from pathlib import Path
from typing import Any

from ..files import append_csv, atomic_torch_save, atomic_write_text
from .config import RunConfig, frame_window_at, widest_window, window_label
from .monitor import evaluate_model, plot_learning_curve

# ----------------------------------------------------------------------------- helpers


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

    from ..data.dataset import CO3DDataset, OnTheFlyDataset, collate, to_model_batch
    from ..model import SparsePose
    from ..model.config import CHECKPOINT_VERSION, SparsePoseConfig, get_preset
    from ..model.inference import save_model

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
        from ..model.config import TRAINING_FIELDS, config_differences
        from ..model.inference import load_model

        start = load_model(cfg.init_from)
        diff = {
            k: v
            for k, v in config_differences(start.cfg, model_cfg).items()
            if k not in TRAINING_FIELDS
        }
        if diff:
            raise ValueError(
                f"--init-from {cfg.init_from}: its model config differs from this run's in "
                + ", ".join(f"{k}={a!r} (run: {b!r})" for k, (a, b) in diff.items())
                + "; pass the same --set switches (only the training fields "
                f"{', '.join(TRAINING_FIELDS)} may differ)"
            )
        model.load_state_dict(start.state_dict())
    if cfg.train_only:
        parts = {name for name, _ in model.named_children()} - {"loss_fn"}
        unknown = sorted(set(cfg.train_only) - parts)
        if unknown:
            raise ValueError(f"train_only: unknown parts {unknown}; choose from {sorted(parts)}")
        for name, child in model.named_children():
            if name not in cfg.train_only and name != "loss_fn":
                child.requires_grad_(False)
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
