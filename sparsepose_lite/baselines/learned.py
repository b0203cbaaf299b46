"""The learned methods behind the evaluation interface: ``sparsepose`` and ``init``.

``sparsepose`` is the full model (initial estimate, then T refinement steps); ``init`` is the
same checkpoint's initial estimate alone -- the comparison behind the paper's claim that
refinement helps. Both read object-centred square crops (``crop = True``), as in training.

>>> from sparsepose_lite.baselines import method_info
>>> method_info("sparsepose").needs_checkpoint
True
"""

from __future__ import annotations

import torch

from ..model.inference import load_model, predict_poses
from .base import PoseMethod, PoseProblem, PoseResult, register_method


class _LearnedMethod(PoseMethod):
    crop = True
    initial_only = False

    def __init__(self, checkpoint: str, seed: int = 0) -> None:
        self.model = load_model(checkpoint)
        self.image_size = self.model.cfg.image_size
        self.seed = seed

    def predict(self, problem: PoseProblem) -> PoseResult:
        out = predict_poses(
            self.model, problem.images, problem.K, return_steps=self.initial_only, seed=problem.seed
        )
        if self.initial_only:
            R, t = out["R_steps"][0], out["t_steps"][0]
        else:
            R, t = out["R"], out["t"]
        return PoseResult(R, t, torch.ones(problem.images.shape[0], dtype=torch.bool))


@register_method("sparsepose", needs_checkpoint=True)
class SparsePoseMethod(_LearnedMethod):
    """The full SparsePose model: initial estimate plus iterative refinement."""


@register_method("init", needs_checkpoint=True)
class InitialEstimate(_LearnedMethod):
    """The initial (coarse) estimate of a SparsePose checkpoint, without refinement."""

    initial_only = True
