"""The run of ``sparsepose-lite evaluate``: :func:`evaluate` (protocol and outputs:
:mod:`sparsepose_lite.evaluation`).

A run validates its inputs before any work, stores its settings in ``evaluate.json`` (a rerun
with other settings is refused), skips the records it finds (an interrupted run resumes; a
learned method's records only if made with the same checkpoint), runs the rest one (method,
C, sequence) after the other, appending each record as it finishes, and writes the reports.
"""

from __future__ import annotations

import os
import time
import warnings
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..data import co3d
from ..files import append_jsonl, check_resume_manifest, read_jsonl, recorded_path, sha256_file
from ..model.config import SHIPPED_CHECKPOINT
from .problems import EvaluationCase, EvaluationProblems
from .records import RECORDS, failure, record_key, scored_record

# torch, tqdm and the modules that import torch (baselines.base, model.inference, _checks, world,
# reports) load inside the functions: this module is read by --help (sparsepose_lite.cli), which
# answers without torch.

#: The settings file of an ``evaluate`` output folder (what a resumed run must match).
CONFIG = "evaluate.json"
PROTOCOL_VERSION = 1


def resolve_checkpoint(methods: Sequence[str], checkpoint: str | os.PathLike | None) -> dict | None:
    """The checkpoint the learned ``methods`` use: ``checkpoint``, or the shipped one.

    Returns:
        ``None`` when no method needs one; else ``{"path", "sha256", "shipped"}``.

    Raises:
        FileNotFoundError: ``checkpoint`` (or the shipped checkpoint) is missing.
    """
    from ..baselines import method_info

    if not any(method_info(m).needs_checkpoint for m in methods):
        return None
    if checkpoint is None:
        from ..model.inference import shipped_checkpoint

        path, shipped = shipped_checkpoint(), True
    else:
        path, shipped = Path(checkpoint), False
        if not path.is_file():
            raise FileNotFoundError(f"checkpoint not found: {checkpoint}")
    return {"path": str(path), "sha256": sha256_file(path), "shipped": shipped}


#: How output folders name the checkpoints this package ships (``package:NAME``).
PACKAGE_PREFIX = "package:"


def recorded_checkpoint(path: str | os.PathLike, folder: str | os.PathLike) -> str:
    """How the files in ``folder`` name the checkpoint ``path``: a checkpoint the package ships
    as ``package:NAME`` (wherever the package is installed), another by
    :func:`~sparsepose_lite.files.recorded_path` (relative to ``folder``)."""
    path = Path(path)
    if path.resolve().parent == SHIPPED_CHECKPOINT.parent:
        return PACKAGE_PREFIX + path.name
    return recorded_path(path, folder)


def recorded_checkpoint_file(text: str, folder: str | os.PathLike) -> Path:
    """The file a checkpoint recorded in ``folder`` by :func:`recorded_checkpoint` names (an
    absolute path, as older versions wrote, as it is)."""
    if text.startswith(PACKAGE_PREFIX):
        return SHIPPED_CHECKPOINT.parent / text[len(PACKAGE_PREFIX) :]
    return Path(folder) / text


def _check_views_fit(path: str, views: Sequence[int]) -> None:
    """``ValueError`` if a C of ``views`` is more than the checkpoint's model takes."""
    from ..model.inference import read_checkpoint_config

    most = read_checkpoint_config(path).model.max_views
    if max(views) > most:
        raise ValueError(
            f"--views: C={max(views)} is more than the model of {path} takes "
            f"(max_views {most}); ask for at most {most} views"
        )


def root_categories(root: Path, categories: Sequence[str] | None) -> list[str]:
    """``categories`` (default: all of the root's), each checked to be in the root."""
    available = co3d.list_categories(root)
    cats = list(categories) if categories else available
    missing = [c for c in cats if c not in available]
    if missing:
        raise FileNotFoundError(f"{root}: no categories {missing} (found: {available})")
    if not cats:
        raise FileNotFoundError(f"{root}: no category folder with a {co3d.FRAME_ANNOTATIONS}")
    return cats


def readable_categories(root: Path, categories: Sequence[str]) -> list[str]:
    """Those of ``categories`` whose annotations parse and whose images all exist; each other
    one is named in one warning (its problem) and left out.

    Raises:
        ValueError: none of them is readable (the first one's problem named).
    """
    kept, problems = [], []
    for c in categories:
        try:
            co3d.load_category(root, c, check_files=True)
        except (ValueError, OSError) as err:
            problems.append(f"{c}: {err}")
            warnings.warn(f"category {c} skipped: {err}", stacklevel=2)
        else:
            kept.append(c)
    if not kept:
        raise ValueError(f"{root}: no readable category; {problems[0]}")
    return kept


def describe_categories(categories: Sequence[str]) -> str:
    """What a root's categories are, for the reports: their names and, for the synthetic
    world's, whether they are its held-out ones.

    >>> describe_categories(["apple", "donut"])  # CO3D's
    '2 categories: apple, donut'
    >>> describe_categories(["mug"])
    "1 category: mug; the synthetic world's training categories, not held out"
    """
    from ..world import TEST_CATEGORIES, TRAIN_CATEGORIES

    n = len(categories)
    text = f"{n} categor{'y' if n == 1 else 'ies'}: {', '.join(categories)}"
    if all(c in TEST_CATEGORIES for c in categories):
        return text + "; the synthetic world's held-out categories"
    if all(c in TRAIN_CATEGORIES for c in categories):
        return text + "; the synthetic world's training categories, not held out"
    if all(c in TEST_CATEGORIES or c in TRAIN_CATEGORIES for c in categories):
        return text + "; training and held-out categories of the synthetic world"
    return text


def plan_tasks(
    problems: EvaluationProblems,
    methods: Sequence[str],
    views: Sequence[int],
    sequences: int,
    done: dict[tuple, dict],
    checkpoint_sha: str | None,
    per_category: bool = True,
) -> tuple[list[tuple], list[tuple[EvaluationCase, str]]]:
    """The records a run consists of, and those still to make (what a resumed run skips).

    Args:
        problems, views: the cases (:meth:`~.problems.EvaluationProblems.cases`) of each C.
        methods: the names the records are made by, in order.
        sequences: sequences per category (``per_category``), or in all.
        done: the records found, by :func:`~.records.record_key`.
        checkpoint_sha: the checkpoint of this run's learned methods.

    Returns:
        ``(selected, tasks)``: the record keys (:func:`~.records.record_key`) in order, and the
        ``(case, method)`` pairs whose record is missing from ``done`` or was made with another
        checkpoint than ``checkpoint_sha`` (a record without one, of a method that needs none,
        is never stale).
    """
    selected, tasks = [], []
    for C in views:
        cases = problems.cases(C, sequences, per_category=per_category)
        for case in cases:
            for name in methods:
                key = (name, C, case.category, case.sequence_name)
                selected.append(key)
                if key not in done or done[key].get("checkpoint", checkpoint_sha) != checkpoint_sha:
                    tasks.append((case, name))
        counts = Counter(case.category for case in cases)
        short = [c for c in problems.categories if counts[c] < sequences]
        if per_category and short:
            warnings.warn(
                f"C = {C}: fewer than {sequences} usable sequences in {short}", stacklevel=3
            )
        elif not per_category and len(cases) < sequences:
            warnings.warn(f"C = {C}: fewer than {sequences} usable sequences", stacklevel=3)
    return selected, tasks


def run_tasks(
    tasks: Sequence[tuple[EvaluationCase, str]],
    run: Callable[[EvaluationCase, str, Callable[[str], None]], dict[str, Any]],
    records: Path,
    done: dict[tuple, dict],
    total: int,
    desc: str,
    unit: str,
    progress: bool = True,
) -> None:
    """Make the record of each ``(case, name)`` of ``tasks`` by ``run(case, name, log)``,
    appending it to ``records`` as it finishes and adding it to ``done``, under a tqdm bar of
    ``total`` records (those not in ``tasks`` count as finished)."""
    from tqdm import tqdm

    with tqdm(
        total=total, initial=total - len(tasks), unit=unit, desc=desc, disable=not progress,
        dynamic_ncols=True,
    ) as bar:  # fmt: skip
        for case, name in tasks:
            bar.set_postfix_str(f"{name} {case.name}")
            record = run(case, name, bar.write)
            append_jsonl(records, record)
            done[record_key(record)] = record
            bar.update(1)


def run_task(
    problems: EvaluationProblems,
    case: EvaluationCase,
    name: str,
    method: Any,
    checkpoint_sha: str | None,
    log=print,
) -> dict[str, Any]:
    """Run ``method`` (registered as ``name``) on ``case``; return its record
    (:mod:`~.records`). A method that fails scores the case as all-unregistered, the reason
    recorded (``failed``), so that one failure never ends a long run: one that raises has its
    error logged and recorded (``error``), one whose poses are not finite
    (:class:`~sparsepose_lite.baselines.NonFinitePoses`) is counted by :func:`warn_failures`."""
    import torch

    from ..baselines import NonFinitePoses, method_info

    problem = problems.problem(case, method)
    sample = problems.sample(case)
    head = {
        "method": name,
        "views": case.views,
        "category": case.category,
        "sequence": case.sequence_name,
        "frame_numbers": sample["frame_numbers"].tolist(),
        "image_size": list(problem.images.shape[-2:]),
    }
    C = case.views
    started = time.perf_counter()
    try:
        result = method(problem)
        R, t, reg, info, seconds = (
            result.R,
            result.t,
            result.registered,
            result.info,
            result.seconds,
        )
    except Exception as err:  # noqa: BLE001 -- one failure must not end a long run
        if isinstance(err, NonFinitePoses):
            head["failed"] = NonFinitePoses.reason
        else:
            log(f"evaluate: {name} failed on {problem.name}: {type(err).__name__}: {err}")
            head["failed"] = head["error"] = f"{type(err).__name__}: {err}"
        R, t = torch.eye(3).expand(C, 3, 3), torch.zeros(C, 3)
        reg, info = torch.zeros(C, dtype=torch.bool), {}
        seconds = time.perf_counter() - started
    record = scored_record(head, R, t, reg, sample)
    record.update(seconds=float(seconds), info=info)
    if method_info(name).needs_checkpoint:
        record["checkpoint"] = checkpoint_sha
    return record


def warn_failures(
    records: Sequence[dict], methods: Sequence[str], marked: str = "metrics.md and summary.json"
) -> None:
    """One warning per method that failed on some of ``records`` (:func:`~.records.failure`):
    how many sequences, and why (``marked``: the files that mark the failures)."""

    for name in methods:
        recs = [r for r in records if r["method"] == name]
        reasons = Counter(failure(r) for r in recs if failure(r))
        if reasons:
            (reason, n), *others = reasons.most_common()
            why = f"{n} {reason}" + (f"; {len(others)} other reasons" if others else "")
            warnings.warn(
                f"{name} failed on {sum(reasons.values())} of {len(recs)} sequences ({why}): "
                f"scored as all cameras unregistered, marked failed in {marked}",
                stacklevel=3,
            )


def _checked_arguments(methods, views, sequences, checkpoint, frame_window) -> dict | None:
    """:func:`evaluate`'s checks before any work (``ValueError`` naming the argument); the
    resolved checkpoint (:func:`resolve_checkpoint`) or ``None``."""
    from ..baselines import method_info

    if sequences < 1:
        raise ValueError(f"--sequences must be at least 1, got {sequences}")
    for m in methods:
        method_info(m)  # unknown names fail before any work
    ckpt = resolve_checkpoint(methods, checkpoint)
    if ckpt:
        _check_views_fit(ckpt["path"], views)
    if frame_window is not None and frame_window < max(views):
        raise ValueError(
            f"--frame-window {frame_window} is smaller than C = {max(views)}: "
            f"give a window of at least {max(views)} frames"
        )
    return ckpt


def evaluate(
    data: str | os.PathLike,
    methods: list[str],
    views: list[int],
    sequences: int,
    out: str | os.PathLike,
    checkpoint: str | os.PathLike | None = None,
    categories: list[str] | None = None,
    seed: int = 0,
    method_options: dict[str, dict] | None = None,
    progress: bool = True,
    frame_window: int | None = None,
) -> dict:
    """Run the protocol of :mod:`sparsepose_lite.evaluation`; return the summary (also written
    to ``out``).

    Args:
        data: a CO3D-format root.
        methods: registry names (:func:`sparsepose_lite.baselines.get_method`).
        views: the numbers of views C.
        sequences: N, sequences per category.
        out: output folder (created; an existing one is resumed).
        checkpoint: weights for the methods that need them (default: the shipped checkpoint,
            :func:`sparsepose_lite.model.shipped_checkpoint`).
        categories: a subset of the root's categories.
        seed: the evaluation seed (view choice and order, methods' randomness).
        method_options: extra keyword arguments per method name.
        progress: show a tqdm bar.
        frame_window: each case's views from this many consecutive frames (short arcs;
            :class:`~.problems.EvaluationProblems`); ``None``: the whole sequence.

    Returns:
        ``summary.json``'s content: ``config``, ``methods``, ``views``, ``holds`` (what the
        root's evaluated categories are), ``checkpoint`` and ``results``.
    """
    from ..baselines import get_method
    from .reports import write_reports

    root, out = Path(data), Path(out)
    ckpt = _checked_arguments(methods, views, sequences, checkpoint, frame_window)
    ckpt_sha = ckpt["sha256"] if ckpt else None
    cats = readable_categories(root, root_categories(root, categories))

    out.mkdir(parents=True, exist_ok=True)
    config = {
        "protocol_version": PROTOCOL_VERSION,
        "data": recorded_path(root, out),
        "seed": int(seed),
    }
    if frame_window is not None:  # absent for the whole sequence, as before windows existed
        config["frame_window"] = int(frame_window)
    check_resume_manifest(out / CONFIG, config, "an evaluation", indent=1, paths=["data"])
    done = {record_key(r): r for r in read_jsonl(out / RECORDS)}
    options = method_options or {}
    weights = ckpt["path"] if ckpt else None
    models = {m: get_method(m, checkpoint=weights, **options.get(m, {})) for m in methods}
    problems = EvaluationProblems(root, cats, seed, frame_window)
    selected, tasks = plan_tasks(problems, methods, views, sequences, done, ckpt_sha)

    def run(case: EvaluationCase, name: str, log) -> dict[str, Any]:
        return run_task(problems, case, name, models[name], ckpt_sha, log=log)

    run_tasks(tasks, run, out / RECORDS, done, len(selected), "evaluate", "seq", progress)
    summary = {
        "config": config,
        "methods": list(methods),
        "views": list(views),
        "holds": describe_categories(cats),
        "checkpoint": ckpt and {**ckpt, "path": recorded_checkpoint(ckpt["path"], out)},
    }
    records = [done[k] for k in selected if k in done]
    warn_failures(records, methods)
    return write_reports(records, out, summary)
