"""What one ``reproduce`` run does: :class:`Plan`, the quick and full plans (:func:`make_plan`)
and the checkpoint it needs."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..baselines import registry
from ..evaluation.run import recorded_checkpoint
from ..figures import evenly_spread
from ..files import recorded_path
from ..model.config import SHIPPED_CHECKPOINT
from ..nvs.settings import FitSettings

DEFAULT_CHECKPOINT = SHIPPED_CHECKPOINT
DEFAULT_DATA = Path("data/generated/test")
DEFAULT_OUT = Path("results")
#: What ``reproduce`` writes into its output folder (its record, ``reproduce.json``, last).
RECORD = "reproduce.json"
#: Refiner-only steps of each ablation run (``--ablation-steps`` overrides).
ABLATION_STEPS = 600
WRITES = ("eval", "figures", "nvs", "ablations", "REPORT.md", RECORD)
#: How ``reproduce`` writes a test root that does not exist yet (``generate``'s arguments).
GENERATE_SETTINGS = {"frames": 100, "image_size": 128, "seed": 0}


@dataclass
class Plan:
    """What one ``reproduce`` run does (printed before any work, and in the report).

    Attributes:
        mode: ``"quick"`` or ``"full"``.
        data: the test root.
        sequences: sequences per category for the evaluation.
        views: the numbers of views C.
        methods: evaluated methods (learned ones need ``checkpoint``).
        checkpoint: the model weights.
        categories: a subset of the test categories (``None``: all).
        generate: ``generate``'s settings for a root that does not exist yet.
        pose_views, pose_sequences: the camera-centre figure.
        steps_views, steps_sequences: the LSTM-steps figure (``steps_views`` ``None``: 3 of
            ``views``, the first, the middle and the last).
        ablations: train and evaluate the ablations.
        ablation_steps: steps of every ablation run (``None``: :data:`ABLATION_STEPS`).
        nvs_views, nvs_sequences, nvs_steps: the novel-view comparison (``sparsepose-lite nvs``
            with ``gt`` and the methods but ``random``): its C values (empty: not run), the
            sequences in all and the steps of each fit.
        seed: the evaluation seed.
        not_installed: ``{method: why}`` for the methods skipped because their library is
            not installed or the checkpoint has no stage for them (filled in by
            :func:`~sparsepose_lite.reproduce.run.reproduce`).
    """

    mode: str
    data: str
    sequences: int
    views: list[int]
    methods: list[str]
    checkpoint: str
    categories: list[str] | None = None
    generate: dict[str, Any] = field(default_factory=lambda: dict(GENERATE_SETTINGS))
    pose_views: list[int] = field(default_factory=lambda: [3, 9])
    pose_sequences: int = 2
    steps_views: list[int] | None = None
    steps_sequences: int = 1
    ablations: bool = False
    ablation_steps: int | None = None
    nvs_views: list[int] = field(default_factory=list)
    nvs_sequences: int = 3
    nvs_steps: int = FitSettings().steps
    seed: int = 0
    not_installed: dict[str, str] = field(default_factory=dict)

    def describe(self) -> str:
        """The plan as markdown bullet points."""
        cats = ", ".join(self.categories) if self.categories else "all held-out test categories"
        lines = [
            f"- mode: **{self.mode}**",
            f"- test set: `{self.data}` ({cats}); if absent, generated with {self.generate}",
            f"- evaluation: {self.sequences} sequence(s) per category, C = "
            f"{', '.join(map(str, self.views))}, seed {self.seed}",
            f"- methods: {', '.join(self.methods)}",
            *[f"- skipped: {why}" for why in self.not_installed.values()],
            f"- checkpoint: `{self.checkpoint}`",
            f"- camera-centre figure: {self.pose_sequences} sequence(s) at C = "
            f"{', '.join(map(str, self.pose_views))}; LSTM-steps figure: "
            f"{self.steps_sequences} sequence(s) per category at C = "
            f"{', '.join(map(str, self.steps_views))}",
            "- ablations: "
            + (
                "a fresh refiner each, trained alone on the checkpoint's trunk for "
                f"{self.ablation_steps or ABLATION_STEPS} steps, and evaluated"
                if self.ablations
                else "not run (figure lists them as missing unless "
                "OUT/ablations holds them; `--full` runs them)"
            ),
            "- novel views: "
            + (
                f"{self.nvs_sequences} sequence(s) at C = {', '.join(map(str, self.nvs_views))}, "
                f"{self.nvs_steps} steps per fit"
                if self.nvs_views
                else "not run (`--full` runs them)"
            ),
        ]
        return "\n".join(lines)


def default_methods(learned: bool = True) -> list[str]:
    """The floors, OpenCV, COLMAP and the learned methods (``reproduce`` skips the ones this
    install cannot run, and the search methods where the checkpoint has no search stage)."""
    methods = registry.default_methods("reproduce")
    return methods if learned else [m for m in methods if not registry.method_spec(m).learned]


def make_plan(
    mode: str = "quick",
    checkpoint: str | os.PathLike | None = None,
    data: str | os.PathLike | None = None,
    **overrides: Any,
) -> Plan:
    """The quick or full plan (module docstring), with ``overrides`` of :class:`Plan` fields.

    >>> p = make_plan("full", checkpoint="model.pt", methods=["identity"])
    >>> p.sequences, p.views, p.ablations, p.nvs_views
    (13, [3, 4, 5, 6, 7, 8, 9], True, [3, 9])
    """
    if mode not in ("quick", "full"):
        raise ValueError(f"mode must be 'quick' or 'full', got {mode!r}")

    base = dict(
        mode=mode,
        data=str(data if data is not None else DEFAULT_DATA),
        checkpoint=str(checkpoint if checkpoint is not None else DEFAULT_CHECKPOINT),
        methods=overrides.pop("methods", None) or default_methods(),
    )
    if mode == "quick":
        base.update(sequences=1, views=[3, 5, 7, 9])
    else:
        base.update(
            sequences=math.ceil(100 / 8),
            views=list(range(3, 10)),
            ablations=True,
            pose_sequences=4,
            pose_views=[3, 6, 9],
            steps_sequences=2,
            steps_views=[3, 5, 7, 9],
            nvs_views=[3, 9],
        )
    plan = replace(Plan(**base), **{k: v for k, v in overrides.items() if v is not None})
    # the figures' C values are evaluated ones, so that their floors come from the same C
    views = sorted(plan.views)
    pose = [c for c in plan.pose_views if c in views] or sorted({views[0], views[-1]})
    steps = [c for c in plan.steps_views or [] if c in views] or evenly_spread(views, 3)
    return replace(plan, pose_views=pose, steps_views=steps)


def check_checkpoint(path: str | os.PathLike) -> Path:
    """The checkpoint path, or a ``FileNotFoundError`` that says how to get one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"checkpoint not found: {path}. The package ships one at {DEFAULT_CHECKPOINT}; "
            "to make your own, run `sparsepose-lite train --preset quick --out runs/quick` "
            "(about 10 CPU minutes) and pass `--checkpoint runs/quick/model.pt`"
        )
    return path


def recorded_plan(plan: Plan, out: str | os.PathLike) -> Plan:
    """``plan`` as ``out``'s files record it: the test root and the checkpoint relative to
    ``out``, a shipped checkpoint by its name
    (:func:`~sparsepose_lite.evaluation.run.recorded_checkpoint`)."""
    return replace(
        plan,
        data=recorded_path(plan.data, out),
        checkpoint=recorded_checkpoint(plan.checkpoint, out),
    )
