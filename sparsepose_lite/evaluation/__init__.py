"""Evaluation: ``sparsepose-lite evaluate`` (every method on the same views of the same
sequences of a CO3D-format root) and the held-out scores that training reports.

Example::

    sparsepose-lite evaluate --data data/generated/test --methods identity,random,opencv,colmap \\
        --views 3-9 --sequences 10 --out results/eval

The protocol (``docs/conventions.md``, "Metrics"):

* Data: any CO3D-format root (``--data``). For a held-out score point it at the synthetic
  world's held-out categories (``sparsepose-lite generate --split test``) or at CO3D's test
  categories; the reports say which categories the root holds.
* Sequences: the first ``--sequences`` N of each category (sorted by name), all categories of
  the root unless ``--categories`` names some.
* Views, images and seeds: :mod:`~.problems` -- RelPose's uniform protocol, the same C frames
  in the same shuffled order for every method and run; crops or full frames at each method's
  resolution (full frames re-rendered from the synthetic world where a generated root stores
  them smaller, :mod:`~.frames`).
* Learned methods (``sparsepose``, ``init``, ``sparsepose-sync``, ``search``,
  ``sparsepose-search``) use ``--checkpoint``, by default the shipped checkpoint; the reports
  name the one used (the search methods need a checkpoint with a search stage).
* Metrics: :func:`sparsepose_lite.metrics.camera_metrics` against the ground truth;
  unregistered cameras count as wrong. A method that fails on one sequence -- raises, or gives
  non-finite poses (a learned method's broken weights) -- scores it as all-unregistered, the
  reason recorded, so one failure never ends a long run; the reports count the failed
  sequences (a method that failed on all of them shows ``failed``) and the run warns of them.

Outputs in ``--out``:

* ``evaluate.json`` -- the settings (the data root relative to the folder); a rerun with
  other settings is refused.
* ``records.jsonl`` -- one line per (method, views, sequence), appended as each finishes, with
  the metrics, the frames, and the predicted and true poses (:mod:`~.records`). A rerun skips
  the records it finds: an interrupted run resumes.
* ``metrics.csv`` -- one row per (method, views, category): the means over its sequences.
* ``summary.json`` -- per method and views, the mean over categories
  (:func:`sparsepose_lite.metrics.aggregate_metrics`), what the root holds, the checkpoint.
* ``metrics.md`` -- the same as markdown tables.

The package: :mod:`~.problems` and :mod:`~.frames` (what each method is given),
:mod:`~.records`, :mod:`~.run` (:func:`evaluate`), :mod:`~.reports`, :mod:`~.heldout`
(:func:`heldout_metrics`: the world's fixed held-out sequences, for training and notebooks)
and :mod:`~.cli`. Names other than the command line's are imported lazily, so that the
``sparsepose-lite`` command starts without torch.
"""

from __future__ import annotations

import importlib
from typing import Any

from ..command_options import parse_methods, parse_views
from .cli import configure_parser, main

_LAZY = {
    "CONFIG": "run",
    "CSV_COLUMNS": "reports",
    "DEFAULT_CROP_SIZE": "problems",
    "EvaluationCase": "problems",
    "EvaluationProblems": "problems",
    "FrameSource": "frames",
    "PROTOCOL_VERSION": "run",
    "RECORDS": "records",
    "evaluate": "run",
    "heldout_metrics": "heldout",
    "latest_records": "records",
    "markdown_tables": "reports",
    "model_pose_sets": "heldout",
    "problem_seed": "problems",
    "write_reports": "reports",
}

__all__ = [
    "CONFIG",
    "CSV_COLUMNS",
    "DEFAULT_CROP_SIZE",
    "EvaluationCase",
    "EvaluationProblems",
    "FrameSource",
    "PROTOCOL_VERSION",
    "RECORDS",
    "configure_parser",
    "evaluate",
    "heldout_metrics",
    "latest_records",
    "main",
    "markdown_tables",
    "model_pose_sets",
    "parse_methods",
    "parse_views",
    "problem_seed",
    "write_reports",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
