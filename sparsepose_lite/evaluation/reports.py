"""``evaluate``'s reports, made from the records: ``metrics.csv``, ``summary.json`` and
``metrics.md`` (see :mod:`sparsepose_lite.evaluation`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..files import atomic_write_text, write_csv, write_json
from ..metrics import METRIC_KEYS, aggregate_metrics
from .records import failure

#: The columns of ``metrics.csv``: one row per (method, C, category), means over its sequences.
CSV_COLUMNS = (
    "method",
    "views",
    "category",
    "sequences",
    "failed",
    *METRIC_KEYS,
    "registered",
    "seconds_per_sequence",
)


def summarise(
    records: Sequence[dict], methods: Sequence[str], views: Sequence[int]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Per method and C, the means over categories of the records' per-category means.

    Returns:
        ``(results, rows)``: ``results[method][str(C)]`` holds ``mean``, ``categories``,
        ``sequences``, ``failed`` (sequences the method failed on, :func:`~.records.failure`:
        scored as all cameras unregistered) and ``errors`` (of those, the ones it raised on);
        ``rows`` are the rows of ``metrics.csv`` (:data:`CSV_COLUMNS`), ``failed`` counted per
        category.
    """
    keys = (*METRIC_KEYS, "registered", "seconds")
    results: dict[str, Any] = {}
    rows = []
    for name in methods:
        results[name] = {}
        for C in views:
            recs = [r for r in records if r["method"] == name and r["views"] == C]
            if not recs:
                continue
            agg = aggregate_metrics(recs, keys=keys)
            results[name][str(C)] = {
                "mean": agg["mean"],
                "categories": agg["categories"],
                "sequences": agg["sequences"],
                "failed": sum(failure(r) is not None for r in recs),
                "errors": sum("error" in r for r in recs),
            }
            for cat, m in agg["per_category"].items():
                rows.append(
                    {
                        "method": name,
                        "views": C,
                        "category": cat,
                        "sequences": m["sequences"],
                        "failed": sum(failure(r) is not None for r in recs if r["category"] == cat),
                        **{k: m[k] for k in METRIC_KEYS},
                        "registered": m["registered"],
                        "seconds_per_sequence": m["seconds"],
                    }
                )
    return results, rows


def write_reports(records: Sequence[dict], out: Path, summary: dict[str, Any]) -> dict:
    """Write ``metrics.csv``, ``summary.json`` and ``metrics.md`` into ``out``.

    Args:
        records: the per-sequence records of the evaluation.
        out: the output folder.
        summary: what the evaluation was: ``config``, ``methods``, ``views``, ``holds`` (what
            the root holds) and ``checkpoint`` (``None``, or ``path`` and ``sha256``).

    Returns:
        ``summary`` with ``results`` (:func:`summarise`), as written to ``summary.json``.
    """
    results, rows = summarise(records, summary["methods"], summary["views"])
    summary = {**summary, "results": results}
    write_csv(out / "metrics.csv", rows, CSV_COLUMNS)
    write_json(out / "summary.json", summary, indent=1)
    atomic_write_text(out / "metrics.md", markdown_tables(summary))
    return summary


def data_line(summary: dict[str, Any]) -> str:
    """The line that says what was evaluated: the root, what it holds, the seed, the checkpoint.

    >>> data_line({"config": {"data": "/d", "seed": 0}, "holds": "2 categories: a, b"})
    'Data: `/d` (2 categories: a, b), seed 0.'
    """
    cfg = summary["config"]
    holds = f" ({summary['holds']})" if summary.get("holds") else ""
    line = f"Data: `{cfg['data']}`{holds}, seed {cfg['seed']}."
    ckpt = summary.get("checkpoint")
    if ckpt:
        which = "the shipped checkpoint" if ckpt.get("shipped") else "checkpoint"
        line += f" Learned methods: {which} `{ckpt['path']}` (sha256 {ckpt['sha256'][:16]})."
    return line


def _failed(entry: dict[str, Any]) -> int:
    """The sequences of a ``results[method][C]`` entry the method failed on (a summary of an
    older version counts only its ``errors``)."""
    return int(entry.get("failed", entry.get("errors", 0)))


def _cell(entry: dict[str, Any], key: str) -> str:
    """A metric of a ``results[method][C]`` entry in percent, marked where the method failed
    on some of its sequences, and ``failed`` where it failed on all of them.

    >>> _cell({"mean": {"rra@15": 0.5}, "sequences": 4, "failed": 1}, "rra@15")
    '50.0 (1 failed)'
    >>> _cell({"mean": {"rra@15": 0.0}, "sequences": 4, "failed": 4}, "rra@15")
    'failed'
    """
    failed = _failed(entry)
    if failed and failed == entry["sequences"]:
        return "failed"
    text = f"{100 * entry['mean'][key]:.1f}"
    return f"{text} ({failed} failed)" if failed else text


def markdown_tables(summary: dict[str, Any]) -> str:
    """RRA@15 by method and C, then every metric, as markdown (fractions shown as percent).

    The third line is :func:`data_line`; the tables follow. A method's sequences that failed
    (:func:`summarise`'s ``failed``) are counted beside its numbers, and a (method, C) that
    failed on every sequence shows ``failed``, not its all-unregistered score.
    """
    views = summary["views"]
    res = summary["results"]
    lines = [
        "# Evaluation",
        "",
        data_line(summary)
        + " Means over categories of per-category means; unregistered cameras count as wrong.",
        "",
        "## RRA@15 (%)",
        "",
        "| method | " + " | ".join(f"C={c}" for c in views) + " |",
        "|---|" + "---:|" * len(views),
    ]
    for name, by_c in res.items():
        cells = [_cell(by_c[str(c)], "rra@15") if str(c) in by_c else "" for c in views]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if any(_failed(e) for by_c in res.values() for e in by_c.values()):
        lines += ["", "A failed sequence counts as all cameras unregistered (why: records.jsonl)."]
    cols = [*METRIC_KEYS, "registered"]
    lines += [
        "",
        "## All metrics (%) and seconds per sequence",
        "",
        "| method | C | sequences | failed | " + " | ".join(cols) + " | s/seq |",
        "|---|---:|---:|---:|" + "---:|" * (len(cols) + 1),
    ]
    for name, by_c in res.items():
        for c in views:
            if str(c) not in by_c:
                continue
            e = by_c[str(c)]
            m = e["mean"]
            every = _failed(e) == e["sequences"]
            lines.append(
                f"| {name} | {c} | {e['sequences']} | {_failed(e)} | "
                + " | ".join("failed" if every else f"{100 * m[k]:.1f}" for k in cols)
                + f" | {m['seconds']:.3g} |"
            )
    return "\n".join(lines) + "\n"
