"""The run folder's checkpoints (:class:`Checkpointer`): ``checkpoint.pt`` (everything a resumed
run needs: model, optimiser, scheduler, step, the RNG states and the sample-point generator) and
``model.pt`` (the model alone), both written atomically; starting a run folder or resuming it."""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .._checks import load_torch_file
from ..files import atomic_torch_save, atomic_write_text
from ..model.config import CHECKPOINT_VERSION, config_differences
from ..model.inference import checkpoint_config, save_model
from .config import RunConfig

CHECKPOINT = "checkpoint.pt"
MODEL = "model.pt"
CONFIG = "config.json"


def rng_state() -> dict[str, Any]:
    """The global RNG states (torch, Python, NumPy, CUDA when present) as tensors and ints, so
    that the checkpoint loads with ``weights_only=True``."""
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


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what :func:`rng_state` returned."""
    torch.set_rng_state(state["torch"])
    random.setstate((3, tuple(int(x) for x in state["python"]), state["python_pos"]))
    np.random.set_state(
        ("MT19937", state["numpy"].numpy().astype(np.uint32), state["numpy_pos"], 0, 0.0)
    )
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


class Checkpointer:
    """Saves and restores one run's training state in its folder ``out``.

    Only the main process (``is_main``) writes; :meth:`resume` runs on every process.

    Args:
        cfg: the run config (stored in both files, compared on resume).
        out: the run folder.
        model: the bare model (not a DDP wrapper), with its config ``model.cfg``.
        opt, sched: the optimiser and its learning-rate scheduler.
        point_gen: the ``torch.Generator`` of the refiner's sample points.
        is_main: whether this process writes files.
    """

    def __init__(self, cfg: RunConfig, out: Path, model, opt, sched, point_gen, is_main: bool):
        self.cfg, self.out, self.is_main = cfg, Path(out), is_main
        self.model, self.opt, self.sched, self.point_gen = model, opt, sched, point_gen

    @property
    def path(self) -> Path:
        """``out/checkpoint.pt``."""
        return self.out / CHECKPOINT

    def start(self) -> None:
        """A new run: refuse a folder that already holds one, else write ``config.json``."""
        if not self.is_main:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            raise ValueError(
                f"{self.out} already holds a run; pass --resume to continue it or choose "
                "another --out"
            )
        atomic_write_text(self.out / CONFIG, json.dumps(self.cfg.to_dict(), indent=2))

    def resume(self, device) -> tuple[int, float]:
        """Load ``checkpoint.pt`` into the model, optimiser, scheduler, RNGs and point generator.

        Returns:
            ``(step, train_seconds)`` of the checkpoint.

        Raises:
            FileNotFoundError: no checkpoint in the folder.
            ValueError: the checkpoint was trained with another run config, or holds another
                model (its stored model config read as
                :func:`~sparsepose_lite.model.inference.checkpoint_config` reads a model
                checkpoint's, older fields included).
        """
        if not self.path.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {self.path}")
        state = load_torch_file(self.path, device, what="training checkpoint")
        saved = RunConfig.from_dict(json.loads(state["run_config"]))
        if saved != self.cfg:
            raise ValueError(
                f"--resume: {self.path} was trained with another config; "
                "use the same preset and options, or a new --out"
            )
        self._check_model_config(state)
        self.model.load_state_dict(state["model"])
        self.opt.load_state_dict(state["optimizer"])
        self.sched.load_state_dict(state["scheduler"])
        set_rng_state(state["rng"])
        gen_state = state["point_generator"]
        self.point_gen.set_state(gen_state.cpu() if device.type == "cpu" else gen_state)
        return int(state["step"]), float(state["train_seconds"])

    def _check_model_config(self, state: dict[str, Any]) -> None:
        """Refuse a checkpoint whose stored model config is not this run's model's."""
        stored = checkpoint_config(state, self.path)
        if stored.search is not None:
            raise ValueError(
                f"--resume: {self.path} holds a search stage in its model config, which "
                "training no longer builds; train the search's view head with --stage view-head"
            )
        diff = config_differences(stored.model, self.model.cfg)
        if diff:
            raise ValueError(
                f"--resume: {self.path} holds another model than this run's: "
                + ", ".join(f"{k}={a!r} (run: {b!r})" for k, (a, b) in diff.items())
            )

    def save(self, step: int, seconds: float) -> None:
        """Write ``checkpoint.pt`` and ``model.pt`` (atomically; main process only)."""
        if not self.is_main:
            return

        run_config = json.dumps(self.cfg.to_dict())
        state = {
            "version": CHECKPOINT_VERSION,
            "run_config": run_config,
            "config": self.model.cfg.to_dict(),
            "model": self.model.state_dict(),
            "optimizer": self.opt.state_dict(),
            "scheduler": self.sched.state_dict(),
            "step": step,
            "train_seconds": seconds,
            "rng": rng_state(),
            "point_generator": self.point_gen.get_state(),
        }
        atomic_torch_save(state, self.path)
        save_model(
            self.model, self.out / MODEL, step=step, train_seconds=seconds, run_config=run_config
        )
