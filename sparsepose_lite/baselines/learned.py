"""The learned methods behind the evaluation interface: ``sparsepose``, ``init``, and
``sparsepose-sync``.

``sparsepose`` is the full model (initial estimate, then T refinement steps); ``init`` is the
same checkpoint's initial estimate alone -- the comparison behind the paper's claim that
refinement helps; ``sparsepose-sync`` is the full model run once per reference view, its
rotations synchronised (:mod:`sparsepose_lite.model.synchronise`, a test-time departure from the
paper). All read object-centred square crops (``crop = True``), as in training.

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
    synchronise = False

    def __init__(self, checkpoint: str, seed: int = 0) -> None:
        self.model = load_model(checkpoint)
        self.image_size = self.model.cfg.image_size
        self.seed = seed

    def predict(self, problem: PoseProblem) -> PoseResult:
        out = predict_poses(
            self.model,
            problem.images,
            problem.K,
            return_steps=self.initial_only,
            seed=problem.seed,
            synchronise=self.synchronise,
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


@register_method("sparsepose-sync", needs_checkpoint=True)
class SynchronisedSparsePose(_LearnedMethod):
    """SparsePose with every view as the reference once, the rotations synchronised."""

    synchronise = True
