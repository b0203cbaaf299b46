"""The SparsePose model: encoders, ``T_init``/``N_init``, the refiner, losses, inference.

>>> from sparsepose_lite.model import SparsePose, get_preset
>>> model = SparsePose(get_preset("cpu"))

See :mod:`sparsepose_lite.model.sparsepose` for the batch format and
:mod:`sparsepose_lite.model.inference` for loading a checkpoint and predicting poses.

Choices the paper leaves open, and departures from it (each a config switch where it changes
behaviour; see :mod:`sparsepose_lite.model.config`):

* Camera 0 is fixed to ``R = I, t = 0`` (the canonical frame), never predicted or updated.
* ``init_translation="look_at"`` (default): N_init's translation is an offset from the pose
  that looks at the canonical centre (0, 0, 1), so an untrained model's sample ball is visible;
  ``"direct"`` is the paper's plain regression.
* The refiner's flattened ``P * 32`` vector is projected to ``refine_dim`` before ``T_refine``
  (the paper's literal 32,000-wide attention would need ~4e9 weights).
* Each sampled point carries a validity flag (in front of the camera and inside the image).
* Sample points are drawn from detached poses; the projection is differentiable in R, t.
* E_init is a small GroupNorm CNN on CPU (DINO ViT-B/8 via timm with a user's weights file).
* ``loss_on_all_steps`` and ``detach_between_steps`` exist as aids, off by default.
* ``yaw_bins`` (off by default): a classification head over the signed relative yaw whose angle
  replaces the regressed one at inference (:mod:`sparsepose_lite.model.yaw_head`).
"""

from .config import CHECKPOINT_VERSION, PRESETS, SparsePoseConfig, get_preset
from .inference import (
    load_model,
    model_checkpoint,
    predict_poses,
    save_model,
    shipped_checkpoint,
)
from .losses import AdaptiveRobustLoss, SparsePoseLoss, general_robust_loss
from .sparsepose import SparsePose

__all__ = [
    "CHECKPOINT_VERSION",
    "PRESETS",
    "SparsePoseConfig",
    "get_preset",
    "SparsePose",
    "SparsePoseLoss",
    "AdaptiveRobustLoss",
    "general_robust_loss",
    "load_model",
    "save_model",
    "model_checkpoint",
    "predict_poses",
    "shipped_checkpoint",
]
