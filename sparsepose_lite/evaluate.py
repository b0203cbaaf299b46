"""``sparsepose-lite evaluate``: every method on the same views of the same test sequences.

Example::

    sparsepose-lite evaluate --data data/generated/test --methods identity,random,opencv,colmap \\
        --views 3-9 --sequences 10 --out results/eval

The protocol (DESIGN.md, "Metrics"):

* Sequences: the first ``--sequences`` N of each category (sorted by name), all categories of
  the root unless ``--categories`` names some. Point ``--data`` at a root of held-out
  categories (``sparsepose-lite generate --split test``) or at CO3D.
* Views: for each C of ``--views``, RelPose's uniform protocol -- C evenly spaced frames with a
  start offset and a view order drawn from a fixed per-sequence seed
  (:class:`sparsepose_lite.data.CO3DDataset` in ``mode="eval"``), so every method and every
  run sees the same C frames in the same shuffled order.
* Images at each method's resolution: object-centred crops for methods that want them (the
  learned model), full frames for the classical methods, at ``method.image_size`` (512 for
  COLMAP and OpenCV). When the stored frames are smaller than that and the root was written by
  ``sparsepose-lite generate``, the frames are re-rendered from the synthetic world at that size
  (the cameras are checked against the annotations); otherwise the stored frames are used.
* Metrics: :func:`sparsepose_lite.metrics.camera_metrics` against the ground truth;
  unregistered cameras count as wrong. A method that raises on one sequence scores it as
  all-unregistered (the error is recorded and printed) so one failure never ends a long run.

Outputs in ``--out``:

* ``records.jsonl`` -- one line per (method, views, sequence), appended as each finishes (one
  ``write`` of a whole line; a torn last line from an interrupted run is dropped on the next
  start). A rerun skips the records it finds: an interrupted run resumes. Each record holds
  the metrics, the frames, and the predicted poses (``R``, ``t`` in the order of
  ``frame_numbers``, OpenCV world-to-camera, 6 decimals; ``cameras_registered``), so figures
  and readers never need to run a method again.
* ``metrics.csv`` -- one row per (method, views, category): the means over its sequences.
* ``summary.json`` -- per method and views, the mean over categories
  (:func:`sparsepose_lite.metrics.aggregate_metrics`).
* ``metrics.md`` -- the same as markdown tables.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import os
import re
import time
import warnings
from pathlib import Path
from typing import Any

from .data.files import atomic_write_text

METRIC_KEYS = ("rra@10", "rra@15", "rra@30", "cc@0.1", "cc@0.2", "t@0.2")
CSV_COLUMNS = (
    "method",
    "views",
    "category",
    "sequences",
    *METRIC_KEYS,
    "registered",
    "seconds_per_sequence",
)
RECORDS = "records.jsonl"
CONFIG = "evaluate.json"
PROTOCOL_VERSION = 1
DEFAULT_CROP_SIZE = 64  # crops for methods that ignore the pixels


# ----------------------------------------------------------------------------- arguments


def parse_views(text: str) -> list[int]:
    """``"3-9"`` -> ``[3, ..., 9]``; ``"3,5,9"`` -> ``[3, 5, 9]``; ``"5"`` -> ``[5]``.

    >>> parse_views("3-5"), parse_views("3,9"), parse_views("4")
    ([3, 4, 5], [3, 9], [4])
    """
    out: list[int] = []
    try:
        for part in str(text).split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise ValueError(
            f"--views: expected a range like 3-9 or a list like 3,5,9, got {text!r}"
        ) from None
    if not out or min(out) < 2:
        raise ValueError(f"--views: every C must be at least 2, got {text!r}")
    return sorted(set(out))


def parse_methods(text: str | list[str]) -> list[str]:
    """``"identity,random"`` (or a list of such) -> ``["identity", "random"]``, order kept."""
    parts = text if isinstance(text, list) else [text]
    names = [n.strip() for p in parts for n in p.split(",") if n.strip()]
    if not names:
        raise ValueError("--methods: name at least one method")
    return list(dict.fromkeys(names))


def _seed_of(*parts: Any) -> int:
    """A stable 31-bit seed from any parts (same in every process)."""
    digest = hashlib.sha256("/".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def _sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ----------------------------------------------------------------------------- files


def _rounded(x, decimals: int = 6) -> list:
    """A tensor ``x`` as nested lists of floats rounded to ``decimals`` (compact records)."""
    import torch

    return torch.round(x.detach().cpu().double(), decimals=decimals).tolist()


def read_records(path: Path) -> list[dict]:
    """The complete records of a ``records.jsonl``; a torn last line is dropped (and the file
    repaired atomically, so that the next append starts on a fresh line)."""
    if not path.is_file():
        return []
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    records, good = [], []
    for line in lines:
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
            good.append(line)
        except json.JSONDecodeError:
            continue
    repaired = "".join(g + "\n" for g in good)
    if repaired != text:
        atomic_write_text(path, repaired)
    return records


def append_record(path: Path, record: dict) -> None:
    """Append one JSON line with a single ``write`` on an ``O_APPEND`` descriptor, then fsync."""
    data = (json.dumps(record, sort_keys=True) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------- images


class _FrameSource:
    """Full frames of a dataset at a requested size: read from disk, or re-rendered from the
    synthetic world when the stored frames are too small and the root is a generated one."""

    def __init__(self, root: Path) -> None:
        from .data.co3d import read_json

        self.root = root
        self.manifest = None
        for split in ("test", "train"):
            p = root / f"generate_{split}.json"
            if p.is_file():
                self.manifest = read_json(p)
                break
        self._warned = False

    def world_sequence(self, category: str, sequence_name: str, size: int):
        """The world's sequence behind a generated one (``None``: not a generated root)."""
        if self.manifest is None:
            return None
        m = re.fullmatch(rf"{re.escape(category)}_s(\d+)_(\d+)", sequence_name)
        if m is None or int(m.group(1)) != int(self.manifest["seed"]):
            return None
        from .data.generate import sequence_seed
        from .world import make_sequence

        seed = sequence_seed(int(self.manifest["seed"]), category, int(m.group(2)))
        return make_sequence(
            category,
            seed,
            n_frames=int(self.manifest["frames"]),
            image_size=size,
            background=self.manifest.get("background", "world"),
        )

    def frames(self, seq, positions, size: int):
        """``images (C, 3, H', W')``, ``K (C, 3, 3)`` of frames ``positions`` of ``seq`` (a
        :class:`~sparsepose_lite.data.co3d.SequenceIndex`), the shorter side ``size`` (``None``:
        as stored)."""
        import torch
        import torch.nn.functional as F

        from .cameras import crop_resize_intrinsics
        from .data.co3d import load_image

        recs = [seq.frames[int(i)] for i in positions]
        stored = min(min(r.image_size_hw) for r in recs)
        size = stored if size is None else int(size)
        if stored < size:
            world_seq = self.world_sequence(seq.category, seq.sequence_name, size)
            if world_seq is not None:
                idx = [r.frame_number - 1 for r in recs]  # generate numbers frames from 1
                with torch.no_grad():
                    out = world_seq.render(idx, image_size=size)
                R_ann, t_ann = seq.R[list(positions)], seq.t[list(positions)]
                if not (
                    torch.allclose(out["R"].double(), R_ann, atol=1e-4)
                    and torch.allclose(out["t"].double(), t_ann, atol=1e-3)
                ):
                    raise ValueError(
                        f"{self.root}/{seq.category}/{seq.sequence_name}: the world's cameras "
                        "differ from the annotations, so frames cannot be re-rendered (was the "
                        "root written by another version of the world?)"
                    )
                return out["rgb"].float().clamp(0, 1), out["K"].double()
            if not self._warned:
                warnings.warn(
                    f"{self.root}: frames are stored at {stored} px, smaller than the {size} px "
                    "a method asked for, and cannot be re-rendered; using them as stored",
                    stacklevel=2,
                )
                self._warned = True
        images, Ks = [], []
        for r, i in zip(recs, positions, strict=True):
            img = (
                torch.from_numpy(load_image(self.root / r.image_path).copy())
                .permute(2, 0, 1)
                .float()
                / 255.0
            )
            H, W = img.shape[-2:]
            s = size / min(H, W) if stored >= size else 1.0
            hw = (max(1, round(H * s)), max(1, round(W * s)))
            if hw != (H, W):
                img = F.interpolate(
                    img[None], size=hw, mode="bilinear", align_corners=False, antialias=True
                )[0]
            box = torch.tensor([0.0, 0.0, float(W), float(H)], dtype=torch.float64)
            Ks.append(crop_resize_intrinsics(seq.K[int(i)], box, hw))
            images.append(img.clamp(0, 1))
        if len({tuple(x.shape) for x in images}) != 1:
            raise ValueError(f"{seq.category}/{seq.sequence_name}: frames of different sizes")
        return torch.stack(images), torch.stack(Ks)


# ----------------------------------------------------------------------------- evaluation


def evaluate(
    data: str | os.PathLike,
    methods: list[str],
    views: list[int],
    sequences: int,
    out: str | os.PathLike,
    checkpoint: str | None = None,
    categories: list[str] | None = None,
    seed: int = 0,
    method_options: dict[str, dict] | None = None,
    progress: bool = True,
) -> dict:
    """Run the protocol of the module docstring; return the summary (also written to ``out``).

    Args:
        data: a CO3D-format root.
        methods: registry names (:func:`sparsepose_lite.baselines.get_method`).
        views: the numbers of views C.
        sequences: N, sequences per category.
        out: output folder (created; an existing one is resumed).
        checkpoint: weights for the methods that need them.
        categories: a subset of the root's categories.
        seed: the evaluation seed (view choice and order, methods' randomness).
        method_options: extra keyword arguments per method name.
        progress: show a tqdm bar.
    """
    import torch
    from tqdm import tqdm

    from .baselines import PoseProblem, get_method, method_info
    from .data import co3d
    from .data.dataset import CO3DDataset
    from .metrics import camera_metrics

    root, out = Path(data), Path(out)
    if sequences < 1:
        raise ValueError(f"--sequences must be at least 1, got {sequences}")
    infos = [method_info(m) for m in methods]  # unknown names fail before any work
    needs_ckpt = [i.name for i in infos if i.needs_checkpoint]
    ckpt_sha = None
    if needs_ckpt:
        if checkpoint is None:
            raise ValueError(f"methods {needs_ckpt} need --checkpoint PATH")
        if not Path(checkpoint).is_file():
            raise FileNotFoundError(f"checkpoint not found: {checkpoint}")
        ckpt_sha = _sha256(checkpoint)
    available = co3d.list_categories(root)
    cats = list(categories) if categories else available
    missing = [c for c in cats if c not in available]
    if missing:
        raise FileNotFoundError(f"{root}: no categories {missing} (found: {available})")
    if not cats:
        raise FileNotFoundError(f"{root}: no category folder with a {co3d.FRAME_ANNOTATIONS}")

    out.mkdir(parents=True, exist_ok=True)
    config = {"protocol_version": PROTOCOL_VERSION, "data": str(root.resolve()), "seed": int(seed)}
    cfg_path = out / CONFIG
    if cfg_path.is_file():
        old = json.loads(cfg_path.read_text())
        if old != config:
            diff = {k: (old.get(k), v) for k, v in config.items() if old.get(k) != v}
            raise ValueError(
                f"{out} holds an evaluation with other settings {diff} (old, new); "
                "use the same settings to resume, or a new --out"
            )
    else:
        atomic_write_text(cfg_path, json.dumps(config, indent=1, sort_keys=True) + "\n")

    rec_path = out / RECORDS
    done: dict[tuple, dict] = {}
    for r in read_records(rec_path):
        done[(r["method"], r["views"], r["category"], r["sequence"])] = r

    models = {
        name: get_method(name, checkpoint=checkpoint, **(method_options or {}).get(name, {}))
        for name in methods
    }
    crop_sizes = {
        m.image_size or DEFAULT_CROP_SIZE for m in models.values() if m.crop or not m.needs_images
    }
    source = _FrameSource(root)

    sizes = sorted(crop_sizes | {DEFAULT_CROP_SIZE})
    datasets: dict[int, dict[int, CO3DDataset]] = {}  # C -> crop size -> dataset (indices only)
    tasks, selected = [], []
    for C in views:
        datasets[C] = {
            S: CO3DDataset(
                root, cats, num_views=C, image_size=S, mode="eval", seed=seed, check_files=False
            )
            for S in sizes
        }
        per_cat: dict[str, int] = {}
        for index, s in enumerate(datasets[C][DEFAULT_CROP_SIZE].sequences):
            if per_cat.get(s.category, 0) >= sequences or len(s) < C:
                continue
            per_cat[s.category] = per_cat.get(s.category, 0) + 1
            for name in methods:
                key = (name, C, s.category, s.sequence_name)
                selected.append(key)
                fresh = key in done and (
                    not method_info(name).needs_checkpoint
                    or done[key].get("checkpoint") == ckpt_sha
                )
                if not fresh:
                    tasks.append((C, index, name))
        short = [c for c in cats if per_cat.get(c, 0) < sequences]
        if short:
            warnings.warn(
                f"C = {C}: fewer than {sequences} usable sequences in {short}", stacklevel=2
            )

    bar = tqdm(
        total=len(selected),
        initial=len(selected) - len(tasks),
        unit="seq",
        desc="evaluate",
        disable=not progress,
        dynamic_ncols=True,
    )
    cache: dict[tuple, Any] = {}  # the images of the current (C, sequence), shared by the methods
    try:
        for C, index, name in tasks:
            method = models[name]
            if ("sample", C, index) not in cache:
                cache = {("sample", C, index): datasets[C][DEFAULT_CROP_SIZE][index]}
            sample = cache[("sample", C, index)]
            seq = datasets[C][DEFAULT_CROP_SIZE].sequences[index]
            if method.crop or not method.needs_images:
                S = method.image_size or DEFAULT_CROP_SIZE
                if ("crop", S) not in cache:
                    cache[("crop", S)] = sample if S == DEFAULT_CROP_SIZE else datasets[C][S][index]
                images, K = cache[("crop", S)]["images"], cache[("crop", S)]["K"]
            else:
                if ("full", method.image_size) not in cache:
                    cache[("full", method.image_size)] = source.frames(
                        seq, sample["frame_indices"].tolist(), method.image_size
                    )
                images, K = cache[("full", method.image_size)]
            problem = PoseProblem(
                images,
                K,
                seed=_seed_of(seed, seq.category, seq.sequence_name, C),
                name=f"{seq.category}/{seq.sequence_name} C={C}",
            )
            record = {
                "method": name,
                "views": C,
                "category": seq.category,
                "sequence": seq.sequence_name,
                "frame_numbers": sample["frame_numbers"].tolist(),
                "image_size": list(images.shape[-2:]),
            }
            started = time.perf_counter()
            try:
                result = method(problem)
                R, t, reg, info = result.R, result.t, result.registered, result.info
                seconds = result.seconds
            except Exception as err:  # noqa: BLE001 -- one failure must not end a long run
                bar.write(f"evaluate: {name} failed on {problem.name}: {type(err).__name__}: {err}")
                R, t = torch.eye(3).expand(C, 3, 3), torch.zeros(C, 3)
                reg, info = torch.zeros(C, dtype=torch.bool), {}
                seconds = time.perf_counter() - started
                record["error"] = f"{type(err).__name__}: {err}"
            record.update(camera_metrics(R, t, sample["R"], sample["t"], reg))
            record.update(registered=float(reg.double().mean()), seconds=float(seconds), info=info)
            record.update(
                R=_rounded(R),
                t=_rounded(t),
                cameras_registered=[bool(b) for b in reg.tolist()],
            )
            if method_info(name).needs_checkpoint:
                record["checkpoint"] = ckpt_sha
            append_record(rec_path, record)
            done[(name, C, seq.category, seq.sequence_name)] = record
            bar.update(1)
    finally:
        bar.close()

    records = [done[k] for k in selected if k in done]
    return write_reports(records, out, methods, views, config)


# ----------------------------------------------------------------------------- reports


def write_reports(
    records: list[dict], out: Path, methods: list[str], views: list[int], config: dict
) -> dict:
    """Write ``metrics.csv``, ``summary.json`` and ``metrics.md`` from per-sequence records."""
    from .metrics import aggregate_metrics

    keys = (*METRIC_KEYS, "registered", "seconds")
    summary: dict[str, Any] = {"config": config, "methods": methods, "views": views, "results": {}}
    rows = []
    for name in methods:
        summary["results"][name] = {}
        for C in views:
            recs = [r for r in records if r["method"] == name and r["views"] == C]
            if not recs:
                continue
            agg = aggregate_metrics(recs, keys=keys)
            summary["results"][name][str(C)] = {
                "mean": agg["mean"],
                "categories": agg["categories"],
                "sequences": agg["sequences"],
                "errors": sum("error" in r for r in recs),
            }
            for cat, m in agg["per_category"].items():
                rows.append(
                    {
                        "method": name,
                        "views": C,
                        "category": cat,
                        "sequences": m["sequences"],
                        **{k: m[k] for k in METRIC_KEYS},
                        "registered": m["registered"],
                        "seconds_per_sequence": m["seconds"],
                    }
                )
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(out / "metrics.csv", buf.getvalue())
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, sort_keys=True) + "\n")
    atomic_write_text(out / "metrics.md", markdown_tables(summary))
    return summary


def markdown_tables(summary: dict) -> str:
    """RRA@15 by method and C, then every metric, as markdown (fractions shown as percent)."""
    views = summary["views"]
    res = summary["results"]
    lines = [
        "# Evaluation",
        "",
        f"Data: `{summary['config']['data']}`, seed {summary['config']['seed']}. "
        "Means over categories of per-category means; unregistered cameras count as wrong.",
        "",
        "## RRA@15 (%)",
        "",
        "| method | " + " | ".join(f"C={c}" for c in views) + " |",
        "|---|" + "---:|" * len(views),
    ]
    for name, by_c in res.items():
        cells = [
            f"{100 * by_c[str(c)]['mean']['rra@15']:.1f}" if str(c) in by_c else "" for c in views
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    cols = [*METRIC_KEYS, "registered"]
    lines += [
        "",
        "## All metrics (%) and seconds per sequence",
        "",
        "| method | C | sequences | " + " | ".join(cols) + " | s/seq |",
        "|---|---:|---:|" + "---:|" * (len(cols) + 1),
    ]
    for name, by_c in res.items():
        for c in views:
            if str(c) not in by_c:
                continue
            e = by_c[str(c)]
            m = e["mean"]
            lines.append(
                f"| {name} | {c} | {e['sequences']} | "
                + " | ".join(f"{100 * m[k]:.1f}" for k in cols)
                + f" | {m['seconds']:.3g} |"
            )
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- command line


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, help="a CO3D-format root of test sequences")
    parser.add_argument(
        "--methods",
        nargs="+",
        default=["identity", "random", "opencv", "colmap"],
        help="comma- or space-separated: identity random opencv colmap sparsepose init "
        "sparsepose-sync",
    )
    parser.add_argument(
        "--checkpoint", default=None, help="model weights (needed by the learned methods)"
    )
    parser.add_argument(
        "--views", default="3-9", help="numbers of views C: a range 3-9 or a list 3,5,9"
    )
    parser.add_argument(
        "--sequences", type=int, default=10, metavar="N", help="sequences per category"
    )
    parser.add_argument("--out", required=True, help="output folder; an existing one is resumed")
    parser.add_argument(
        "--categories", nargs="+", default=None, help="a subset of the root's categories"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="evaluation seed (views, order, methods)"
    )
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads (default: torch's)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    summary = evaluate(
        args.data,
        parse_methods(args.methods),
        parse_views(args.views),
        args.sequences,
        args.out,
        checkpoint=args.checkpoint,
        categories=args.categories,
        seed=args.seed,
        progress=not args.quiet,
    )
    print(markdown_tables(summary).split("## All metrics")[0].rstrip())
    print(f"wrote {Path(args.out) / 'metrics.csv'}, summary.json, metrics.md")
    return 0
