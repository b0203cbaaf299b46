"""Training the ground yaw search's view head: ``sparsepose-lite train --stage view-head``.

The head (:class:`sparsepose_lite.search.view_head.ViewGeometryHead`) learns each full frame's
up direction, its object's foot and its object mask from the synthetic world's free labels
(:func:`sparsepose_lite.data.views.view_batch`: new sequences of the *train* categories every
step). It starts a search stage on top of an existing SparsePose checkpoint (``init_from``,
e.g. the shipped one, whose weights are kept unchanged), so the resulting ``model.pt`` holds
the whole model and its search stage.

Files in the run folder: ``config.json``, ``checkpoint.pt`` (the head, the optimiser, the step;
atomic; ``resume`` continues from it), ``model.pt`` (what :func:`~sparsepose_lite.model.
load_model` reads), ``train_log.csv`` (the loss parts) and ``metrics.csv`` (held-out medians:
the up direction's angle error, the foot's pixel error at 64 px, the relative depth error, the
mask IoU, on frames of the held-out categories).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from .._checks import load_torch_file
from ..data.views import view_batch
from ..files import append_csv, atomic_torch_save, atomic_write_text
from ..model.inference import load_model, save_model
from ..model.pipeline import PosePipeline, split_config
from ..search import view_head as search_head  # its loss called through the module: patchable
from ..search.stage import GroundYawSearch, SearchConfig
from ..search.view_head import view_targets
from ..world import TEST_CATEGORIES, TRAIN_CATEGORIES

__all__ = ["ViewHeadConfig", "train_view_head", "view_head_metrics"]


@dataclass(frozen=True)
class ViewHeadConfig:
    """Settings of a view-head run (the head's own shape is the search config's)."""

    steps: int = 20_000
    batch_sequences: int = 16
    views: int = 4
    lr: float = 1e-3
    lr_decay_at: float = 0.8
    """The learning rate drops 10x after this fraction of ``steps``."""
    seed: int = 0
    eval_every: int = 500
    eval_sequences: int = 64
    checkpoint_every: int = 250
    render_scales: tuple[int, ...] = (1,)
    """Each training sequence is rendered at the head's size times one of these and downsampled
    to it (:func:`~sparsepose_lite.data.views.view_batch`), e.g. ``(1, 2, 4)``."""
    photo: float = 0.0
    """The fraction of the training sequences that are also blurred and saved as JPEG
    (:func:`~sparsepose_lite.data.views.photo_frames`)."""
    search: dict = field(default_factory=dict)
    """Fields of :class:`~sparsepose_lite.search.stage.SearchConfig` for the new stage."""

    def __post_init__(self) -> None:
        scales = self.render_scales
        scales = [scales] if _is_int(scales) else scales
        if not isinstance(scales, (list, tuple)) or not scales or not all(map(_is_int, scales)):
            scales = [0]
        if min(scales) < 1:
            raise ValueError(
                f"render_scales: expected integers >= 1 such as [1,2,4], got {self.render_scales!r}"
            )
        photo = self.photo
        if isinstance(photo, bool) or not isinstance(photo, (int, float)) or not 0 <= photo <= 1:
            raise ValueError(f"photo: expected a fraction in [0, 1], got {photo!r}")
        object.__setattr__(self, "render_scales", tuple(scales))

    def to_dict(self) -> dict[str, Any]:
        """The settings as JSON reads them back (lists for tuples)."""
        return json.loads(json.dumps(asdict(self)))


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def view_head_metrics(
    head,
    sequences: int = 64,
    seed: int = 5_000,
    render_scales: tuple[int, ...] = (1,),
    photo: float = 0.0,
) -> dict[str, float]:
    """Held-out medians of ``head`` on 2 frames each of ``sequences`` new sequences of the
    held-out categories: ``up_deg``, ``foot_px64``, ``depth_rel``, ``mask_iou``.

    ``render_scales`` and ``photo``: how the frames are made (:func:`~sparsepose_lite.data.
    views.view_batch`; the default, rendered at the head's size, is what training reports)."""

    b = view_batch(
        TEST_CATEGORIES, head.image_size, sequences, 2, seed=seed, step=0,
        render_scales=render_scales, photo=photo,
    )  # fmt: skip
    y = view_targets(b["K"], b["R"], b["t"], b["ground_z"])
    was = head.training
    head.eval()
    with torch.no_grad():
        out = head(b["images"], b["K"][:, 0, 0])
    head.train(was)
    cos = (out["up"] * y["up"]).sum(-1).clamp(-1, 1)
    pred, true = out["mask_logits"] > 0, b["masks"] > 0.5
    iou = (pred & true).flatten(1).sum(1) / (pred | true).flatten(1).sum(1).clamp_min(1)
    return {
        "up_deg": float(torch.rad2deg(torch.acos(cos)).median()),
        "foot_px64": float(
            ((out["foot_px"] - y["foot_px"]).norm(dim=-1) * 64 / head.image_size).median()
        ),
        "depth_rel": float((torch.exp((out["log_depth"] - y["log_depth"]).abs()) - 1).median()),
        "mask_iou": float(iou.median()),
    }


def _with_search(init_from: str | Path, search: dict):
    """The ``init_from`` pipeline with a search stage (its own head kept if it has one)."""
    search = SearchConfig.from_dict(split_config({}, dict(search))[1])
    start = load_model(init_from)
    if start.search is not None:
        return start
    return PosePipeline(start.paper, GroundYawSearch(search))


def train_view_head(
    cfg: ViewHeadConfig,
    init_from: str | Path,
    out_dir: str | Path,
    resume: bool = False,
    max_minutes: float | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train the view head (module docstring); return ``step``, ``train_seconds``, ``last_eval``."""

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = _with_search(init_from, cfg.search)
    head = model.search.head
    model.requires_grad_(False)
    head.requires_grad_(True)
    opt = torch.optim.Adam(head.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.StepLR(opt, max(1, int(cfg.lr_decay_at * cfg.steps)), 0.1)
    step, seconds = _start(cfg, out, resume, head, opt)
    sched.last_epoch = step
    torch.manual_seed(cfg.seed + step)
    last: dict[str, float] = {}
    deadline = None if max_minutes is None else time.perf_counter() + 60 * max_minutes
    head.train()
    bar = tqdm(total=cfg.steps, initial=step, desc="view head", disable=not progress)
    try:
        while step < cfg.steps and (deadline is None or time.perf_counter() < deadline):
            t0 = time.perf_counter()
            b = view_batch(
                TRAIN_CATEGORIES, head.image_size, cfg.batch_sequences, cfg.views, cfg.seed, step,
                render_scales=cfg.render_scales, photo=cfg.photo,
            )  # fmt: skip
            loss, parts = search_head.view_head_loss(
                head(b["images"], b["K"][:, 0, 0]),
                view_targets(b["K"], b["R"], b["t"], b["ground_z"]),
                b["masks"],
            )
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            step, seconds = step + 1, seconds + time.perf_counter() - t0
            bar.update(1)
            if step % 25 == 0:
                row = {"step": step, "loss": round(float(loss.detach()), 4), **parts}
                append_csv(out / "train_log.csv", row)
            if step % cfg.eval_every == 0 or step == cfg.steps:
                last = view_head_metrics(head, cfg.eval_sequences)
                append_csv(
                    out / "metrics.csv", {"step": step, "train_seconds": round(seconds, 1), **last}
                )
                bar.write(f"step {step}: " + ", ".join(f"{k} {v:.3g}" for k, v in last.items()))
            if step % cfg.checkpoint_every == 0:
                _save(cfg, out, model, opt, step, seconds)
    except KeyboardInterrupt:
        _save(cfg, out, model, opt, step, seconds)
        raise
    finally:
        bar.close()
    _save(cfg, out, model, opt, step, seconds)
    return {"step": step, "train_seconds": seconds, "last_eval": last}


def _start(cfg: ViewHeadConfig, out: Path, resume: bool, head, opt) -> tuple[int, float]:
    """``(step, seconds)`` to start from: a resumed checkpoint's, or 0 for a new run."""
    ckpt = out / "checkpoint.pt"
    if resume:
        if not ckpt.is_file():
            raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
        state = load_torch_file(ckpt, what="view-head checkpoint")
        if ViewHeadConfig(**json.loads(state["config"])).to_dict() != cfg.to_dict():
            raise ValueError(
                f"--resume: {ckpt} was trained with another config; use the same options"
            )
        head.load_state_dict(state["head"])
        opt.load_state_dict(state["optimizer"])
        return int(state["step"]), float(state["train_seconds"])
    if ckpt.exists():
        raise ValueError(
            f"{out} already holds a run; pass --resume to continue it or choose another --out"
        )
    atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2) + "\n")
    return 0, 0.0


def _save(cfg: ViewHeadConfig, out: Path, model, opt, step: int, seconds: float) -> None:
    """``checkpoint.pt`` (to resume) and ``model.pt`` (the whole model), atomically."""
    state = {
        "config": json.dumps(cfg.to_dict()),
        "head": model.search.head.state_dict(),
        "optimizer": opt.state_dict(),
        "step": step,
        "train_seconds": seconds,
    }
    atomic_torch_save(state, out / "checkpoint.pt")
    save_model(model, out / "model.pt", step=step, train_seconds=seconds)
