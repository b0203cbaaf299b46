"""Configuration of the SparsePose model, and the presets ``cpu``, ``quick`` and ``paper``.

One flat dataclass, :class:`SparsePoseConfig`, holds every architectural choice and every
ablation switch, so that a checkpoint can store it as a plain dict (``asdict``) and rebuild the
exact model. The optimisation schedule (the rest of the paper's hyperparameter table) is a run
setting: :class:`sparsepose_lite.train.RunConfig` and its presets.

The paper's six ablations (Sec. 4, "Ablation study") and the switches that make each one are
one table, :data:`ABLATIONS` (the figures, ``reproduce`` and the tests read it):

>>> for name, (label, switches) in ABLATIONS.items():
...     print(f"{name:14} {label:30} {switches}")
full           full model                     {}
init_only      (1) only initial pose          {'init_only': True}
no_resampling  (2) no resampling              {'resample_points': False}
mlp            (3) MLP instead of LSTM        {'refine_recurrence': 'mlp'}
no_posenc      (4) no positional encoding     {'refine_positional_encoding': 'raw'}
rgb            (5) RGB instead of features    {'refine_features': 'rgb'}
no_robust      (6) no robust kernel           {'robust_loss': False}

Example:
    >>> cfg = get_preset("cpu")
    >>> cfg.refine_steps, cfg.n_points
    (10, 128)
    >>> SparsePoseConfig.from_dict(cfg.to_dict()) == cfg
    True
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from ..command_options import check_image_side

SHIPPED_CHECKPOINT = Path(__file__).resolve().parent.parent / "checkpoints" / "sparsepose-quick.pt"
"""The checkpoint this package ships (trained by this code; see ``checkpoints/MODEL_CARD.md``)."""

CHECKPOINT_VERSION = "sparsepose-lite-model/1"
"""Written into every model checkpoint; :func:`~sparsepose_lite.model.inference.load_model`
refuses a checkpoint with another version."""

_CHOICES = {
    "encoder": ("cnn", "dino"),
    "refine_features": ("encoder", "rgb"),
    "refine_recurrence": ("lstm", "mlp"),
    "refine_positional_encoding": ("fourier", "raw"),
    "init_translation": ("look_at", "direct"),
    "encoder_input": ("single", "paired"),
    "rotation_loss": ("frobenius", "quaternion"),
    "translation_residual": ("squared", "l2"),
}


@dataclass(frozen=True)
class SparsePoseConfig:
    """Every architectural choice of :class:`~sparsepose_lite.model.SparsePose`.

    The defaults are the ``cpu`` preset: 64x64 input, a small CNN, P = 128 points, T = 10 steps;
    a training step for B * C = 40 images takes well under a second on 2 CPU cores.
    """

    # --- input -------------------------------------------------------------------------------
    image_size: int = 64
    """Square side the images are resized to (pixels); ``predict_poses`` adjusts K."""
    max_views: int = 16
    """Size of the learnable per-index embedding of ``T_init``: the largest C accepted."""

    # --- E_init: the image encoder ------------------------------------------------------------
    encoder: str = "cnn"
    """``"cnn"`` (small CNN, the CPU default) or ``"dino"`` (timm ViT from a weights file)."""
    cnn_channels: tuple[int, ...] = (32, 64, 128, 256)
    """Channels of the CNN's stride-2 stages; the feature map is taken after stage 2 (1/4)."""
    feature_dim: int = 64
    """D: channels of the local feature map the refiner samples (CNN only)."""
    global_dim: int = 256
    """Width of the per-image global vector that ``T_init`` reads (CNN only)."""
    dino_arch: str = "vit_base_patch8_224"
    """timm architecture name of the DINO ViT (the paper: ViT-B/8)."""
    encoder_weights: str | None = None
    """Weights file of E_init: the user's DINO ViT weights (required for ``encoder="dino"``;
    never downloaded), or a ``CNNEncoder`` state dict pretrained by this package (optional for
    ``encoder="cnn"``; combine with ``freeze_encoder=True``, as the paper freezes DINO)."""
    freeze_encoder: bool = False
    """Freeze E_init (the paper freezes DINO; the CNN may be pretrained and then frozen)."""

    # --- T_init and N_init --------------------------------------------------------------------
    init_dim: int = 256
    init_layers: int = 3
    init_heads: int = 8
    init_ff_dim: int = 512
    init_mlp_hidden: int = 256
    init_mlp_layers: int = 3
    """Hidden layers of N_init (the table says 3; the main text says 2)."""
    encoder_input: str = "single"
    """Departure (a switch, CNN only): ``"paired"`` stacks every view with the reference view 0
    as a 6-channel input (early fusion), so the CNN can compare the two images pixel by pixel;
    the variant that learned relative poses in CPU minutes (``docs/learnability.md``,
    sections 2-3). ``"single"``: each image alone (the paper)."""
    init_translation: str = "look_at"
    """Departure (a switch): ``"look_at"`` reads N_init's translation output as an offset from
    ``t = e_z - R e_z``, the camera with rotation R that looks at the canonical centre (0, 0, 1)
    from distance 1 (where the canonical frame puts the principal-ray intersection), so even an
    untrained model's poses aim at one point and the refiner's sample points are visible;
    ``"direct"`` is the paper's plain ``t = N_init(g)`` (at initialisation all cameras then
    sit near camera 0 and the sample ball lies mostly behind the cameras)."""

    # --- refiner --------------------------------------------------------------------------------
    init_only: bool = False
    """Ablation (1): no refinement; the initial estimate is the output."""
    refine_steps: int = 10
    """T: number of LSTM refinement steps (the paper: 10)."""
    n_points: int = 128
    """P: 3D points sampled in the ball per step (the paper: 1,000)."""
    point_dim: int = 32
    """Output width of E_refine per point (the paper: 32)."""
    resample_points: bool = True
    """Ablation (2) when False: the points drawn at step 1 are reused at every step."""
    refine_features: str = "encoder"
    """What the refiner samples: ``"encoder"``, E_init's feature map (the paper); ``"rgb"``,
    image colours (ablation 5)."""
    refine_positional_encoding: str = "fourier"
    """Ablation (4): ``"raw"`` feeds point, rotation and translation without Fourier features
    (NeRF's "no positional encoding", the one :data:`ABLATIONS` runs)."""
    n_freqs_point: int = 6
    n_freqs_pose: int = 4
    refine_dim: int = 256
    """Width of the ``T_refine`` tokens. The flattened P * 32 vector is projected to this width
    by one linear layer (the paper's literal width, 32,000, would need ~4e9 attention weights)."""
    refine_layers: int = 2
    refine_heads: int = 2
    refine_ff_dim: int = 512
    refine_recurrence: str = "lstm"
    """Ablation (3) with ``"mlp"``: a 2-layer MLP with no state replaces the LSTM cell."""
    lstm_dim: int = 256
    pose_mlp_hidden: int = 256
    pose_mlp_layers: int = 3
    update_init_scale: float = 1e-3
    """Scale of N_pose's last layer at initialisation: updates start near the identity."""

    # --- losses ---------------------------------------------------------------------------------
    robust_loss: bool = True
    """Ablation (6) when False: the residuals are averaged without Barron's adaptive kernel."""
    rotation_loss: str = "quaternion"
    """``"quaternion"``: distance of normalised quaternions (the paper's choice "to stabilise
    training"); ``"frobenius"``: ``||R R_gt^T - I||_F``."""
    translation_residual: str = "squared"
    """``"squared"``: ``||t - t_gt||^2`` as the paper writes; ``"l2"``: ``||t - t_gt||``."""
    rotation_weight: float = 1.0
    translation_weight: float = 1.0
    loss_on_all_steps: bool = False
    """Departure (off by default): supervise every refinement step, not only the last one."""
    robust_alpha_range: tuple[float, float] = (0.001, 1.999)
    """Range of the learnable shape alpha (Barron's adaptive loss uses alpha in [0, 2])."""
    robust_scale_init: float | str = 1.0
    """Initial scale c of the adaptive kernels, or ``"auto"`` (a departure): the median of the
    first training batch's residuals. c = 1 is about ten times the residuals of this task."""
    robust_scale_min: float = 1e-3

    def __post_init__(self) -> None:
        for name, choices in _CHOICES.items():
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        positive = (
            "image_size",
            "max_views",
            "feature_dim",
            "global_dim",
            "init_dim",
            "init_heads",
            "refine_steps",
            "n_points",
            "point_dim",
            "refine_dim",
            "refine_heads",
            "lstm_dim",
            "pose_mlp_hidden",
            "init_mlp_hidden",
        )
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        check_image_side(int(self.image_size), f"image_size {self.image_size}")
        if self.init_dim % self.init_heads or self.refine_dim % self.refine_heads:
            raise ValueError("init_dim / refine_dim must be divisible by init_heads / refine_heads")
        if self.encoder_input == "paired" and self.encoder != "cnn":
            raise ValueError("encoder_input='paired' needs the CNN encoder (6-channel input)")
        if self.robust_scale_init != "auto" and not (
            isinstance(self.robust_scale_init, (int, float))
            and self.robust_scale_init > self.robust_scale_min
        ):
            raise ValueError(
                f"robust_scale_init must be 'auto' or a number > robust_scale_min "
                f"({self.robust_scale_min}), got {self.robust_scale_init!r}"
            )
        lo, hi = self.robust_alpha_range
        if not 0.0 <= lo < hi <= 4.0:
            raise ValueError(f"robust_alpha_range must satisfy 0 <= lo < hi <= 4, got {(lo, hi)}")

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (loadable with ``torch.load(..., weights_only=True)``)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SparsePoseConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError`` naming them."""
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(
                f"unknown SparsePoseConfig fields {unknown} (config from another "
                "version of sparsepose-lite?)"
            )
        values = {}
        for key, value in data.items():
            default = known[key].default
            if isinstance(default, tuple) and isinstance(value, list):
                value = tuple(value)
            values[key] = value
        return cls(**values)

    def replace(self, **changes: Any) -> SparsePoseConfig:
        """A copy with ``changes`` applied (validated again)."""
        return replace(self, **changes)


PRESETS: dict[str, SparsePoseConfig] = {
    # Small and fast: 64x64 images, CNN from scratch, P = 128; the package's CPU default.
    "cpu": SparsePoseConfig(),
    # What the ``quick`` training recipe uses: the cpu model with fewer points, steps and layers,
    # so that 10 CPU minutes are thousands of updates. With a pretrained CNN, set
    # encoder_weights=... and freeze_encoder=True (a frozen *random* encoder would be useless).
    "quick": SparsePoseConfig(n_points=64, refine_steps=4, init_layers=2, refine_layers=1),
    # The paper's hyperparameter table. Inferred where the paper is silent: 224x224 input
    # (DINO's resolution), the refiner's token width (refine_dim), and the LSTM width.
    "paper": SparsePoseConfig(
        image_size=224,
        encoder="dino",
        freeze_encoder=True,
        init_dim=768,
        init_layers=4,
        init_heads=8,
        init_ff_dim=2048,
        init_mlp_hidden=512,
        init_mlp_layers=3,
        refine_steps=10,
        n_points=1000,
        point_dim=32,
        refine_dim=512,
        refine_layers=4,
        refine_heads=2,
        refine_ff_dim=2048,
        lstm_dim=512,
        pose_mlp_hidden=512,
        pose_mlp_layers=3,
    ),
}


#: The paper's ablations (Sec. 4), in its order: ``{name: (label, config changes)}``. ``name``
#: is the ablation's run folder (``reproduce``, ``figures``), ``label`` its name in figures and
#: tables, and the changes, applied to a config with :meth:`SparsePoseConfig.replace`, make it.
#: ``"full"`` is the unablated model the others are compared with.
ABLATIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "full": ("full model", {}),
    "init_only": ("(1) only initial pose", {"init_only": True}),
    "no_resampling": ("(2) no resampling", {"resample_points": False}),
    "mlp": ("(3) MLP instead of LSTM", {"refine_recurrence": "mlp"}),
    "no_posenc": ("(4) no positional encoding", {"refine_positional_encoding": "raw"}),
    "rgb": ("(5) RGB instead of features", {"refine_features": "rgb"}),
    "no_robust": ("(6) no robust kernel", {"robust_loss": False}),
}


def get_preset(name: str) -> SparsePoseConfig:
    """The model config of preset ``name``.

    Raises:
        ValueError: for an unknown preset name.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    return PRESETS[name]


# Fields that change how a model is trained but not its weights' layout: a run may start from
# (``init_from``) a checkpoint that differs from it in these alone.
TRAINING_FIELDS = (
    "loss_on_all_steps",
    "rotation_loss",
    "translation_residual",
    "rotation_weight",
    "translation_weight",
    "robust_scale_init",
    "freeze_encoder",
    "encoder_weights",
)


def config_differences(a: SparsePoseConfig, b: SparsePoseConfig) -> dict[str, tuple[Any, Any]]:
    """Fields whose values differ: ``{name: (a_value, b_value)}``."""
    return {
        f.name: (getattr(a, f.name), getattr(b, f.name))
        for f in dataclasses.fields(a)
        if getattr(a, f.name) != getattr(b, f.name)
    }
