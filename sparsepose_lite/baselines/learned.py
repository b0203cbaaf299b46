"""The learned methods behind the evaluation interface: ``sparsepose``, ``init``,
``sparsepose-sync``, ``search`` and ``sparsepose-search``.

``sparsepose`` is the full model (initial estimate, then T refinement steps); ``init`` is the
same checkpoint's initial estimate alone -- the comparison behind the paper's claim that
refinement helps; ``sparsepose-sync`` is the full model run once per reference view, its
rotations synchronised (:mod:`sparsepose_lite.model.synchronise`, a test-time departure from the
paper). These read object-centred square crops (``crop = True``), as in training.

``search`` is the ground yaw search (:mod:`sparsepose_lite.search`, a departure from the paper:
the initial poses from each view's ground instead of the regression), and ``sparsepose-search``
SparsePose's refiner started from its poses (:mod:`sparsepose_lite.model.searched_poses`). They
read full frames (``crop = False``) at the search's side and need a checkpoint with a search
stage.

>>> from sparsepose_lite.baselines import method_info
>>> method_info("sparsepose").needs_checkpoint
True
"""

from __future__ import annotations

import torch

from ..model.inference import load_model, predict_poses
from ..model.searched_poses import search_poses
from .base import PoseMethod, PoseProblem, PoseResult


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


class SparsePoseMethod(_LearnedMethod):
    """The full SparsePose model: initial estimate plus iterative refinement."""


class InitialEstimate(_LearnedMethod):
    """The initial (coarse) estimate of a SparsePose checkpoint, without refinement."""

    initial_only = True


class SynchronisedSparsePose(_LearnedMethod):
    """SparsePose with every view as the reference once, the rotations synchronised."""

    synchronise = True


class _SearchMethod(PoseMethod):
    crop = False
    refine = True

    def __init__(self, checkpoint: str, seed: int = 0) -> None:
        self.model = load_model(checkpoint)
        if self.model.search is None:
            raise ValueError(
                f"{checkpoint}: this checkpoint has no search stage (train one: "
                "sparsepose-lite train --stage view-head --init-from CHECKPOINT --out RUN)"
            )
        self.image_size = self.model.search.cfg.image_size
        self.seed = seed
        self._search_poses = search_poses

    def predict(self, problem: PoseProblem) -> PoseResult:
        out = self._search_poses(
            self.model, problem.images, problem.K, refine=self.refine, seed=problem.seed
        )
        return PoseResult(out["R"], out["t"], torch.ones(problem.num_views, dtype=torch.bool))


class GroundSearch(_SearchMethod):
    """The ground yaw search alone: each view's yaw from its ground, by joint inference."""

    refine = False


class SearchedSparsePose(_SearchMethod):
    """SparsePose's refiner started from the ground yaw search's poses."""
