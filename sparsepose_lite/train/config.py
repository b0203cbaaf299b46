"""The run config of ``sparsepose-lite train`` (:class:`RunConfig`), its presets, and the
curriculum over the baseline (frame windows, mixes of them, and their ``--curriculum`` syntax)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from ..data.windows import check_frame_window

RUN_VERSION = "sparsepose-lite-run/1"


@dataclass(frozen=True)
class RunConfig:
    """Everything a training run depends on (the model config is a preset name plus overrides).

    Attributes:
        model_preset: name of a :func:`sparsepose_lite.model.config.get_preset` preset.
        model_overrides: fields of ``SparsePoseConfig`` to change.
        steps: optimisation steps.
        batch_size: sequences per step (per rank).
        lr, lr_decay_step, lr_decay_factor: Adam and the one-step decay of the paper.
        grad_clip: max gradient norm (0 = off). A guard, not in the paper.
        views: (lo, hi) range of C per sequence (the paper: 3..9).
        image_size: input side: the side of the crops the data makes and the model's
            ``image_size`` (one setting: ``model_overrides`` may not hold it).
        data: ``"on-the-fly"`` (render the world in memory) or a CO3D-format root, of which
            the run trains on the train-split sequences of its set lists.
        data_subset: which set lists of a root say the splits:
            ``<category>/set_lists/set_lists_<data_subset>.json`` (``"synthetic"``, what
            ``sparsepose-lite generate`` writes; real CO3D has e.g. ``"fewview_dev"``).
        train_length: sequences per epoch of the on-the-fly dataset (a root's epoch is all
            its training sequences).
        curriculum: ``((step, frame_window), ...)``: from ``step`` on, the C frames come from
            ``frame_window`` consecutive orbit frames (``None`` = the whole orbit; the text
            forms, ``--curriculum`` and ``config.json``, spell it ``0``). Empty: whole orbit.
            A tuple of windows is a mix, one drawn per sequence (``(6, 40, None)``: a third
            each), so a stage can widen the baselines without dropping the short ones.
        eval_every, eval_sequences, eval_views: held-out evaluation (test categories, uniform
            protocol, fixed seeds).
        checkpoint_every: steps between checkpoints.
        seed: everything random derives from it.
        num_workers: DataLoader workers rendering data in the background.
    ``init_from``: a ``model.pt`` whose weights start the run (fine-tuning, e.g. widening the
    baselines of a model trained on short arcs); the optimizer starts fresh. Its model config
    must equal this run's but for the training fields
    (:data:`sparsepose_lite.model.config.TRAINING_FIELDS`: the loss, freezing).
    ``refine_start``: where the refiner starts in training and in the held-out evaluation:
    ``"init"`` (the initializer's estimate, the paper) or ``"perturbed"`` (the true poses
    perturbed by ``start_rot_deg`` and ``start_trans``,
    :func:`sparsepose_lite.model.start_poses.perturb_poses`; a departure, for a refiner that
    takes its starts from another stage). ``init_`` metrics are then those of the start.
    ``train_only``: names of the model's parts to optimise (``"encoder"``, ``"initializer"``,
    ``"refiner"``); the others are frozen (the loss's own parameters always train). Empty:
    all of it.

    A pretrained encoder (``sparsepose-lite pretrain-encoder``) is a model override:
    ``model_overrides={"encoder_weights": PATH, "freeze_encoder": True}`` (``--encoder PATH``).
    """

    model_preset: str = "cpu"
    model_overrides: dict = field(default_factory=dict)
    steps: int = 2000
    batch_size: int = 8
    lr: float = 1e-4
    lr_decay_step: int = 1500
    lr_decay_factor: float = 10.0
    grad_clip: float = 1.0
    views: tuple[int, int] = (3, 9)
    image_size: int = 64
    data: str = "on-the-fly"
    data_subset: str = "synthetic"
    train_length: int = 4000
    n_frames: int = 100
    curriculum: tuple = ()
    eval_every: int = 250
    eval_sequences: int = 8
    eval_views: tuple[int, ...] = (3, 5, 9)
    checkpoint_every: int = 250
    log_every: int = 25
    seed: int = 0
    num_workers: int = 1
    init_from: str | None = None
    train_only: tuple[str, ...] = ()
    refine_start: str = "init"
    start_rot_deg: float = 15.0
    start_trans: float = 0.05

    def __post_init__(self) -> None:
        if self.refine_start not in ("init", "perturbed"):
            raise ValueError(
                f"refine_start must be 'init' or 'perturbed', got {self.refine_start!r}"
            )
        if self.start_rot_deg < 0 or self.start_trans < 0:
            raise ValueError("start_rot_deg and start_trans must be >= 0")
        if "image_size" in self.model_overrides:
            raise ValueError(
                f"model_overrides: image_size={self.model_overrides['image_size']!r}; the input "
                "side is the run's image_size (--image-size), which sizes both the crops and "
                "the model"
            )
        stages = tuple(
            (int(s), check_frame_window(w, f"curriculum at step {s}")) for s, w in self.curriculum
        )
        object.__setattr__(self, "curriculum", stages)

    def to_dict(self) -> dict[str, Any]:
        """The config as JSON-ready values (the whole orbit of a curriculum spelled ``0``, as
        ``--curriculum`` spells it), with the version."""
        d = asdict(self)
        d["curriculum"] = [[s, _spelled(w)] for s, w in self.curriculum]
        d["version"] = RUN_VERSION
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunConfig:
        d = dict(d)
        version = d.pop("version", RUN_VERSION)
        if version != RUN_VERSION:
            raise ValueError(f"run config version {version!r}; this code reads {RUN_VERSION!r}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown run config fields {unknown}")
        for k in ("views", "eval_views", "train_only"):
            if k in d:
                d[k] = tuple(d[k])
        if "curriculum" in d:
            d["curriculum"] = tuple((int(s), _unspelled(w)) for s, w in d["curriculum"])
        return cls(**d)


def _spelled(window):
    """A frame window in the text forms' spelling: the whole orbit (``None``) is ``0``."""
    if isinstance(window, tuple):
        return [_spelled(w) for w in window]
    return 0 if window is None else window


def _unspelled(window):
    """The inverse of :func:`_spelled`: ``0`` is the whole orbit, ``None``."""
    if isinstance(window, (list, tuple)):
        return tuple(_unspelled(w) for w in window)
    return None if int(window) == 0 else int(window)


# Presets: `quick` is the 10-minute laptop run; `cpu` a longer CPU run; `paper` the paper's table.
# `quick` and `cpu` are the recipe that learns on a CPU (docs/learnability.md, runs H, N and M):
# each view stacked with the reference view, the adaptive loss with its scale started at the
# first residuals, lr 1e-4, and a curriculum that starts on 6-frame windows and widens by
# *adding* wider windows to the mix. Until commit 1555190 `quick` was model overrides {}, lr
# 3e-4 decayed at step 1000, curriculum 0:15,400:40,800:0 (the runs A-L of the log), which
# stays at the identity solution.
LEARNABLE = {"encoder_input": "paired", "robust_scale_init": "auto"}
RUN_PRESETS: dict[str, RunConfig] = {
    "quick": RunConfig(
        model_preset="quick",
        model_overrides=dict(LEARNABLE),
        steps=1200,
        batch_size=8,
        lr=1e-4,
        lr_decay_step=1200,
        curriculum=((0, 6), (800, (6, 15))),
        eval_every=200,
    ),
    "cpu": RunConfig(
        model_preset="cpu",
        model_overrides=dict(LEARNABLE),
        steps=8000,
        batch_size=8,
        lr=1e-4,
        lr_decay_step=7000,
        curriculum=((0, 6), (1500, (6, 15)), (3000, (6, 15, 40)), (5000, (6, 15, 40, None))),
        eval_every=500,
    ),
    "paper": RunConfig(
        model_preset="paper",
        steps=500_000,
        batch_size=1,
        lr=1e-4,
        lr_decay_step=250_000,
        grad_clip=0.0,
        image_size=224,
        eval_every=10_000,
        checkpoint_every=5_000,
        eval_sequences=100,
        eval_views=(3, 4, 5, 6, 7, 8, 9),
    ),
}


def get_run_preset(name: str, **overrides: Any) -> RunConfig:
    """A :class:`RunConfig` preset (``quick``, ``cpu``, ``paper``) with ``overrides`` applied."""
    if name not in RUN_PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(RUN_PRESETS)}")
    return replace(RUN_PRESETS[name], **overrides)


def frame_window_at(cfg: RunConfig, step: int) -> int | tuple[int | None, ...] | None:
    """The curriculum's frame window at ``step``: an int, a tuple (a mix of windows, ``None``
    in it = the whole orbit) or ``None`` (frames from the whole orbit). A mix of one window
    repeated is that window."""
    window: int | tuple[int | None, ...] | None = None
    for start, w in cfg.curriculum:
        if step >= start:
            window = w
    if isinstance(window, tuple) and len(set(window)) == 1:
        return window[0]
    return window


def widest_window(window: int | tuple[int | None, ...] | None) -> int | None:
    """The widest finite window of a curriculum stage, the one training scores besides the
    whole orbit (``None``: the stage is the whole orbit alone).

    >>> widest_window((6, 40)), widest_window((6, 40, None)), widest_window(15), widest_window(None)
    (40, 40, 15, None)
    """
    windows = window if isinstance(window, tuple) else (window,)
    finite = [w for w in windows if w is not None]
    return max(finite) if finite else None


def window_label(window: int | tuple[int | None, ...] | None) -> str:
    """``"6+40+0"`` for a mix, ``"15"``, ``"0"`` for the whole orbit (the train log's column,
    in ``--curriculum``'s spelling).

    >>> window_label((6, 40, None)), window_label(15), window_label(None)
    ('6+40+0', '15', '0')
    """
    spelled = _spelled(window)
    return "+".join(map(str, spelled)) if isinstance(spelled, list) else str(spelled)


def parse_curriculum(text: str) -> tuple:
    """``"0:15,1000:0"`` -> ``((0, 15), (1000, None))``: a window of ``0`` is the whole orbit,
    ``None``; ``"none"`` -> ``()``. ``W1+W2+...`` is a mix of windows, one drawn per sequence.

    >>> parse_curriculum("0:15, 500:40,1000:0")
    ((0, 15), (500, 40), (1000, None))
    >>> parse_curriculum("0:6,500:6+40,1000:6+40+0")
    ((0, 6), (500, (6, 40)), (1000, (6, 40, None)))
    """
    if text.strip().lower() in ("none", ""):
        return ()
    usage = (
        f"--curriculum {text!r}: expected increasing STEP:WINDOW pairs (WINDOW >= 0, or a mix "
        "W1+W2), e.g. 0:15,1000:15+40+0"
    )
    items = []
    try:
        for part in text.split(","):
            step, window = part.split(":")
            ws = tuple(int(v) for v in window.split("+"))
            items.append((int(step), ws if len(ws) > 1 else ws[0]))
    except ValueError:
        raise ValueError(usage) from None
    steps = [s for s, _ in items]
    flat = [v for _, w in items for v in (w if isinstance(w, tuple) else (w,))]
    if min(steps) < 0 or min(flat) < 0 or steps != sorted(steps):
        raise ValueError(usage)
    return tuple((s, _unspelled(w)) for s, w in items)
