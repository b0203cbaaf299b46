"""``records.jsonl``: one line per (method, C, sequence), appended as each finishes.

A record holds what was scored and how: the method, C, the category and sequence, the frames
(``frame_numbers``, in the order the method saw them), the input size, the metrics
(:data:`sparsepose_lite.metrics.METRIC_KEYS`, ``registered``), the method's seconds and ``info``
(a learned method's holds ``confidence``, one number in [0, 1] per camera in the order of
``frame_numbers``: :mod:`sparsepose_lite.model.confidence`), and the poses -- the prediction
``R``, ``t`` and the ground truth ``R_gt``, ``t_gt``, each in the order of ``frame_numbers``,
OpenCV world-to-camera (``docs/conventions.md``, "Cameras"), rounded to 6 decimals, with
``cameras_registered``. A learned method's record also names its checkpoint (``checkpoint``: the
file's SHA-256). A sequence the method failed on holds why (``failed``: ``"non-finite poses"``,
or the error of a method that raised, also in ``error``) and is scored as all cameras
unregistered. So figures and readers never need to run a method again, nor read the data root.

The file is read with :func:`sparsepose_lite.files.read_jsonl` (a torn last line from an
interrupted run is dropped, and the file repaired) and grows by
:func:`sparsepose_lite.files.append_jsonl`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..files import read_jsonl

# torch and metrics (which imports torch) load inside the functions: this module is read by --help
# (sparsepose_lite.cli), which answers without torch.

#: The records' file name in an ``evaluate`` output folder.
RECORDS = "records.jsonl"

#: The decimals of the poses stored in a record.
POSE_DECIMALS = 6


def rounded(x, decimals: int = POSE_DECIMALS) -> list:
    """A tensor ``x`` as nested lists of floats rounded to ``decimals`` (compact records).

    >>> import torch
    >>> rounded(torch.tensor([1 / 3, 2.0]))
    [0.333333, 2.0]
    """
    import torch

    return torch.round(x.detach().cpu().double(), decimals=decimals).tolist()


def record_key(record: dict[str, Any]) -> tuple[str, int, str, str]:
    """``(method, C, category, sequence)``: what a record scored (a rerun replaces it)."""
    return record["method"], int(record["views"]), record["category"], record["sequence"]


def failure(record: dict[str, Any]) -> str | None:
    """Why the method failed on the record's sequence (``None``: it did not); a record of an
    older version names only its ``error``.

    >>> failure({"failed": "non-finite poses"}), failure({"error": "ValueError: x"}), failure({})
    ('non-finite poses', 'ValueError: x', None)
    """
    return record.get("failed") or record.get("error")


def scored_record(head: dict[str, Any], R, t, registered, sample: dict[str, Any]) -> dict:
    """``head`` (what was scored) with the metrics and poses of the prediction ``R (C, 3, 3)``,
    ``t (C, 3)``, ``registered (C,)`` against the ground truth of ``sample`` (``R``, ``t``)."""
    from ..metrics import camera_metrics

    return {
        **head,
        **camera_metrics(R, t, sample["R"], sample["t"], registered),
        "registered": float(registered.double().mean()),
        "R": rounded(R),
        "t": rounded(t),
        "cameras_registered": [bool(b) for b in registered.tolist()],
        "R_gt": rounded(sample["R"]),
        "t_gt": rounded(sample["t"]),
    }


def latest_records(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The records ``metrics.csv`` was made from: the last one per (method, C, sequence), as
    ``evaluate`` keeps them (a rerun with another checkpoint replaces the learned ones)."""
    latest: dict[tuple, dict] = {}
    for r in read_jsonl(Path(path)):
        latest[record_key(r)] = r
    return list(latest.values())
