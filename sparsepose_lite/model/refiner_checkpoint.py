"""Refiner-only checkpoints: a refiner trained on top of another checkpoint's weights, stored
without the weights it shares with it (a third of the size of a whole model).

A refiner file holds the refiner's weights (float16), the config of the model it was trained
in, and any extra entries (the training step and recipe). :func:`load_with_refiner` puts it
into a base model (by default the shipped checkpoint): the base must have the same config but
for the training fields (:data:`~sparsepose_lite.model.config.TRAINING_FIELDS`, which the
result takes from the refiner file) and its search stage, which it keeps.

>>> import tempfile, os
>>> import torch
>>> from sparsepose_lite.model import SparsePose, SparsePoseConfig, save_model
>>> cfg = SparsePoseConfig(image_size=32, cnn_channels=(8, 8, 8, 8), init_dim=16, init_ff_dim=16,
...                        refine_dim=16, refine_ff_dim=16, lstm_dim=16, n_points=8)
>>> d = tempfile.mkdtemp()
>>> save_model(SparsePose(cfg), os.path.join(d, "base.pt"))
>>> tuned = SparsePose(cfg.replace(loss_on_all_steps=True))
>>> save_refiner(tuned, os.path.join(d, "refiner.pt"), step=10)
>>> m = load_with_refiner(os.path.join(d, "refiner.pt"), base=os.path.join(d, "base.pt"))
>>> m.cfg.loss_on_all_steps, torch.allclose(
...     m.refiner.state_dict()["n_pose.0.weight"],
...     tuned.refiner.state_dict()["n_pose.0.weight"].half().float())
(True, True)
"""

from __future__ import annotations

import os

from .. import __version__
from .._checks import load_torch_file
from ..files import atomic_torch_save
from .config import TRAINING_FIELDS, SparsePoseConfig, config_differences
from .inference import load_model, shipped_checkpoint
from .pipeline import PosePipeline, split_config
from .sparsepose import SparsePose

__all__ = ["REFINER_VERSION", "save_refiner", "load_with_refiner"]

#: The format of a refiner-only checkpoint.
REFINER_VERSION = "sparsepose-lite-refiner/1"


def save_refiner(model: SparsePose | PosePipeline, path: str | os.PathLike, **extra) -> None:
    """Write ``model``'s refiner weights (float16), its config and ``extra`` to ``path``,
    atomically."""
    state = {
        k: v.half() if v.is_floating_point() else v for k, v in model.refiner.state_dict().items()
    }
    ckpt = {
        "version": REFINER_VERSION,
        "package_version": __version__,
        "config": model.cfg.to_dict(),
        "refiner": state,
        **extra,
    }
    atomic_torch_save(ckpt, path)


def load_with_refiner(
    path: str | os.PathLike, base: str | os.PathLike | None = None
) -> PosePipeline:
    """``base``'s model (default: the shipped checkpoint) with the refiner stored at ``path``,
    in eval mode; its training fields are the refiner file's.

    Raises:
        ValueError: not a refiner checkpoint, or one trained under another model config (the
            message names the fields).
    """
    ckpt = load_torch_file(path, "cpu", what="sparsepose-lite refiner checkpoint")
    if not isinstance(ckpt, dict) or ckpt.get("version") != REFINER_VERSION:
        raise ValueError(f"{path}: not a sparsepose-lite refiner checkpoint ({REFINER_VERSION})")
    model = load_model(base if base is not None else shipped_checkpoint())
    cfg = SparsePoseConfig.from_dict(split_config(ckpt["config"])[0])
    diff = config_differences(cfg, model.cfg)
    other = sorted(k for k in diff if k not in TRAINING_FIELDS)
    if other:
        raise ValueError(
            f"{path}: its refiner was trained in another model than {base or 'the shipped one'}: "
            + ", ".join(f"{k}={diff[k][0]!r} (base {diff[k][1]!r})" for k in other)
        )
    model.refiner.load_state_dict({k: v.float() for k, v in ckpt["refiner"].items()})
    model.paper.cfg = model.cfg.replace(**{k: getattr(cfg, k) for k in TRAINING_FIELDS})
    return model.eval()
