"""The learned methods behind the evaluation interface: ``sparsepose``, ``init``,
``sparsepose-sync``, ``search`` and ``sparsepose-search``.

``sparsepose`` is the full model (initial estimate, then T refinement steps); ``init`` is the
same checkpoint's initial estimate alone -- the comparison behind the paper's claim that
refinement helps; ``sparsepose-sync`` is the full model run once per reference view, its
rotations synchronised (:mod:`sparsepose_lite.model.synchronise`, a test-time departure from the
paper). These read object-centred square crops (``crop = True``), as in training.

Every learned method places every camera and says how sure it is of each: ``info["confidence"]``,
one number in [0, 1] per camera (:mod:`sparsepose_lite.model.confidence`).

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

from collections.abc import Callable
from typing import Any

import torch

from .._checks import NonFiniteValues
from ..model.confidence import ground_confidence, reference_angle_confidence
from ..model.inference import load_model, predict_poses
from ..model.searched_poses import search_poses
from .base import NonFinitePoses, PoseMethod, PoseProblem, PoseResult


def _non_finite(name: str, checkpoint: str) -> NonFinitePoses:
    return NonFinitePoses(
        f"{name}: {NonFinitePoses.reason} (NaN or inf) from the checkpoint {checkpoint}: "
        "its weights are broken; give another --checkpoint"
    )


def finite_result(
    method: PoseMethod, run: Callable[[], dict[str, Any]], info: tuple[str, ...] = ()
) -> PoseResult:
    """The poses ``R (C, 3, 3)``, ``t (C, 3)`` that ``run()`` returns (of a learned method
    with its ``checkpoint``), every camera placed, and the entries ``info`` of its output
    (as lists, in the result's ``info``).

    Raises:
        NonFinitePoses: a NaN or inf in ``R`` or ``t``, or in the model on the way to them
            (its inputs are checked before it runs: the weights of the checkpoint are broken;
            a learned method places every camera or none).
    """
    try:
        out = run()
    except NonFiniteValues as err:
        raise _non_finite(method.name, method.checkpoint) from err
    R, t = out["R"], out["t"]
    if not (torch.isfinite(R).all() and torch.isfinite(t).all()):
        raise _non_finite(method.name, method.checkpoint)
    kept = {k: out[k].tolist() for k in info}
    return PoseResult(R, t, torch.ones(R.shape[0], dtype=torch.bool), info=kept)


class _LearnedMethod(PoseMethod):
    crop = True
    initial_only = False
    synchronise = False

    def __init__(self, checkpoint: str, seed: int = 0) -> None:
        self.model = load_model(checkpoint)
        self.checkpoint = checkpoint
        self.image_size = self.model.cfg.image_size
        self.seed = seed

    def predict(self, problem: PoseProblem) -> PoseResult:
        return finite_result(self, lambda: self._poses(problem), info=("confidence",))

    def _poses(self, problem: PoseProblem) -> dict[str, torch.Tensor]:
        out = predict_poses(
            self.model,
            problem.images,
            problem.K,
            return_steps=self.initial_only,
            seed=problem.seed,
            synchronise=self.synchronise,
        )
        if self.initial_only:
            R = out["R_steps"][0]
            return {"R": R, "t": out["t_steps"][0], "confidence": reference_angle_confidence(R)}
        return out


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
        self.checkpoint = checkpoint
        self.image_size = self.model.search.cfg.image_size
        self.seed = seed
        self._search_poses = search_poses

    def predict(self, problem: PoseProblem) -> PoseResult:
        def run() -> dict[str, torch.Tensor]:
            out = self._search_poses(
                self.model, problem.images, problem.K, refine=self.refine, seed=problem.seed
            )
            return {**out, "confidence": ground_confidence(out["agreement"])}

        return finite_result(self, run, info=("agreement", "confidence"))


class GroundSearch(_SearchMethod):
    """The ground yaw search alone: each view's yaw from its ground, by joint inference."""

    refine = False


class SearchedSparsePose(_SearchMethod):
    """SparsePose's refiner started from the ground yaw search's poses."""
