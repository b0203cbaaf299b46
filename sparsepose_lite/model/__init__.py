"""The SparsePose model: encoders, ``T_init``/``N_init``, the refiner, losses, inference.

>>> from sparsepose_lite.model import SparsePose, get_preset
>>> model = SparsePose(get_preset("cpu"))

The pipeline, a start stage (the paper's initial estimate, or the ground yaw search) and the
refiner, is :mod:`sparsepose_lite.model.pipeline`. See :mod:`sparsepose_lite.model.sparsepose`
for the batch format and
:mod:`sparsepose_lite.model.inference` for loading a checkpoint and predicting poses. Names are
imported lazily, so that ``sparsepose_lite.model.config`` (the presets and
:data:`~sparsepose_lite.model.config.ABLATIONS`) loads without torch and the CLI stays fast.

Choices the paper leaves open, and departures from it (each a config switch where it changes
behaviour; see :mod:`sparsepose_lite.model.config`):

* Camera 0 is fixed to ``R = I, t = 0`` (the canonical frame), never predicted or updated.
* ``init_translation="look_at"`` (default): N_init's translation is an offset from the pose
  that looks at the canonical centre (0, 0, 1), so an untrained model's sample ball is visible;
  ``"direct"`` is the paper's plain regression.
* ``encoder_input="paired"``: each view stacked with the reference view as the CNN's input.
* The refiner's flattened ``P * 32`` vector is projected to ``refine_dim`` before ``T_refine``
  (the paper's literal 32,000-wide attention would need ~4e9 weights).
* Each sampled point carries a validity flag (in front of the camera and inside the image).
* Sample points are drawn from detached poses; the projection is differentiable in R, t.
* E_init is a small GroupNorm CNN on CPU (DINO ViT-B/8 via timm with a user's weights file).
* ``loss_on_all_steps`` (off by default) supervises every refinement step.
"""

from __future__ import annotations

from .._lazy import lazy_exports

_LAZY = {
    "CHECKPOINT_VERSION": "config",
    "PRESETS": "config",
    "SparsePoseConfig": "config",
    "get_preset": "config",
    "SparsePose": "sparsepose",
    "PosePipeline": "pipeline",
    "PipelineConfig": "pipeline",
    "STARTS": "pipeline",
    "SparsePoseLoss": "losses",
    "AdaptiveRobustLoss": "losses",
    "general_robust_loss": "losses",
    "load_model": "inference",
    "has_search_stage": "inference",
    "save_model": "inference",
    "model_checkpoint": "inference",
    "predict_poses": "inference",
    "shipped_checkpoint": "inference",
    "save_refiner": "refiner_checkpoint",
    "load_with_refiner": "refiner_checkpoint",
}

__all__ = list(_LAZY)
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
