"""The training loop (:func:`train`): one optimisation step at a time over the epochs of the
curriculum's stages, with the train log, held-out evaluation, checkpoints, the NaN guard, a
deadline, and DDP. The set-up is :mod:`.setup`, the checkpoints :mod:`.checkpoint`, the data
:mod:`.data`."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist
from tqdm import tqdm

from ..data.dataset import to_model_batch
from ..files import append_csv
from ..model.start_poses import perturb_poses
from .config import RunConfig, frame_window_at, widest_window, window_label
from .data import epoch_loader, training_dataset
from .monitor import evaluate_model, plot_learning_curve
from .setup import Run, prepare_run


class NonFiniteLossError(RuntimeError):
    """Training produced a NaN or infinite loss; the last good checkpoint is kept."""


def train(
    cfg: RunConfig,
    out_dir: str | Path,
    device: str = "cpu",
    resume: bool = False,
    max_minutes: float | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train a SparsePose model as ``cfg`` says; files go to ``out_dir`` (see the package doc).

    Args:
        cfg: the run config.
        out_dir: run folder.
        device: ``"cpu"`` or ``"cuda"`` (under torchrun, ``cuda:LOCAL_RANK``).
        resume: continue from ``out_dir/checkpoint.pt`` (its config must equal ``cfg``).
        max_minutes: stop (with a checkpoint) after this much wall time; resume later.
        progress: show a tqdm bar.

    Returns:
        ``{"step", "train_seconds", "last_eval"}``.

    An interruption (``KeyboardInterrupt``) saves a checkpoint of the last finished step, then
    propagates.
    """
    run = prepare_run(cfg, out_dir, device, resume)
    bar = tqdm(
        total=cfg.steps,
        initial=run.step,
        disable=not (progress and run.procs.is_main),
        desc="train",
        dynamic_ncols=True,
    )
    deadline = None if max_minutes is None else time.perf_counter() + 60 * max_minutes
    try:
        last_eval = _train_until_done(run, bar, deadline)
    except KeyboardInterrupt:
        run.checkpointer.save(run.step, run.train_seconds)
        raise
    finally:
        bar.close()
        if run.procs.distributed and dist.is_initialized():
            dist.destroy_process_group()
    return {"step": run.step, "train_seconds": run.train_seconds, "last_eval": last_eval}


def _train_until_done(run: Run, bar, deadline: float | None) -> dict[str, float]:
    """Steps until ``cfg.steps`` or the deadline (then a checkpoint); the dataset is rebuilt
    when the curriculum's window changes. Returns the last held-out evaluation."""
    cfg, rank, ds = run.cfg, run.procs.rank, run.data
    steps_per_epoch = len(ds) // cfg.batch_size  # >= 1: prepare_run refuses smaller data
    window = frame_window_at(cfg, run.step)
    run.model.train()
    last_eval: dict[str, float] = {}

    def out_of_time() -> bool:
        return deadline is not None and time.perf_counter() > deadline

    while run.step < cfg.steps:
        for sample in epoch_loader(cfg, ds, run.step, steps_per_epoch, rank):
            loss, logs = _train_step(run, sample)
            bar.update(1)
            scores = _after_step(run, loss, logs, window, bar)
            if scores is not None:
                last_eval = scores
            if run.step >= cfg.steps or frame_window_at(cfg, run.step) != window or out_of_time():
                break
        if frame_window_at(cfg, run.step) != window:
            window = frame_window_at(cfg, run.step)
            ds = training_dataset(cfg, window, rank)
        if out_of_time():
            run.checkpointer.save(run.step, run.train_seconds)
            break
    return last_eval


def _train_step(run: Run, sample: dict[str, Any]):
    """One optimisation step on a collated ``sample``; returns ``(loss, logs)``.

    Raises:
        NonFiniteLossError: the loss is NaN or infinite (nothing is updated; the batch's
            sequences are named).
    """

    t0 = time.perf_counter()
    batch = to_model_batch(sample, run.device)
    start = None
    if run.cfg.refine_start == "perturbed":
        start = perturb_poses(
            batch["R"], batch["t"], batch["mask"], run.cfg.start_rot_deg, run.cfg.start_trans,
            run.point_gen,
        )  # fmt: skip
    outp = run.net(batch["images"], batch["K"], batch["mask"], generator=run.point_gen, start=start)
    loss, logs = run.model.loss_fn(outp, batch)
    if not torch.isfinite(loss):
        names = ", ".join(
            f"{c}/{s}" for c, s in zip(sample["category"], sample["sequence_name"], strict=False)
        )
        raise NonFiniteLossError(
            f"non-finite loss ({float(loss)}) at step {run.step + 1} on the batch [{names}]; "
            f"the last good checkpoint ({run.checkpointer.path}) is kept"
        )
    run.opt.zero_grad(set_to_none=True)
    loss.backward()
    if run.cfg.grad_clip > 0:
        torch.nn.utils.clip_grad_norm_(run.params, run.cfg.grad_clip)
    run.opt.step()
    run.sched.step()
    run.step += 1
    run.train_seconds += time.perf_counter() - t0
    return loss, logs


def _after_step(run: Run, loss, logs: dict[str, Any], window, bar) -> dict[str, float] | None:
    """The train log's row, the held-out evaluation and the checkpoint that are due after a
    step; returns the evaluation's scores when one ran."""
    cfg, step = run.cfg, run.step
    scores = None
    if run.procs.is_main and (step % cfg.log_every == 0 or step == 1):
        row = {
            "step": step,
            "train_seconds": round(run.train_seconds, 2),
            "loss": float(loss.detach()),
            "lr": run.sched.get_last_lr()[0],
            "frame_window": window_label(window),
        }
        row.update({k: float(v) for k, v in logs.items()})
        append_csv(run.out / "train_log.csv", row)
        bar.set_postfix(loss=f"{float(loss.detach()):.3f}")
    if run.procs.is_main and (step % cfg.eval_every == 0 or step == cfg.steps):
        scores = _evaluate(run, window, bar)
    if step % cfg.checkpoint_every == 0 or step == cfg.steps:
        run.checkpointer.save(step, run.train_seconds)
    return scores


def _evaluate(run: Run, window, bar) -> dict[str, float]:
    """Held-out scores on the whole orbit and on the stage's widest window (``win_`` keys,
    NaN when the stage is the whole orbit alone): a ``metrics.csv`` row, the learning curve and
    one line of text."""
    t_eval = time.perf_counter()
    scores = evaluate_model(run.model, run.cfg, run.device)
    scored = widest_window(window)
    win = evaluate_model(run.model, run.cfg, run.device, frame_window=scored) if scored else {}
    scores.update({f"win_{k}": win.get(k, float("nan")) for k in ("rra@15", "init_rra@15")})
    row = {
        "step": run.step,
        "train_seconds": round(run.train_seconds, 2),
        **{k: round(v, 4) for k, v in scores.items()},
    }
    append_csv(run.out / "metrics.csv", row)
    plot_learning_curve(run.out / "metrics.csv", run.out / "learning_curve.png")
    msg = (
        f"step {run.step}: held-out RRA@15 {100 * scores['rra@15']:.1f}% "
        f"(init {100 * scores['init_rra@15']:.1f}%), CC@0.2 {100 * scores['cc@0.2']:.1f}%"
    )
    if scored:
        msg += f"; on the {scored}-frame window RRA@15 {100 * scores['win_rra@15']:.1f}%"
    bar.write(msg + f" [eval {time.perf_counter() - t_eval:.0f}s]")
    return scores
