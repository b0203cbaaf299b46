"""``sparsepose-lite generate``: write synthetic-world sequences to disk in CO3D's format.

Example::

    sparsepose-lite generate --out data/generated/world --split train \\
        --sequences-per-category 20 --frames 100 --image-size 64 --seed 0

writes, for each train category, the layout of :mod:`sparsepose_lite.data.co3d` with exact
ground-truth cameras, masks and depths (``--split test`` adds the held-out categories to the
same root). The set list ``set_lists/set_lists_synthetic.json`` puts every frame under the
split's name.

Guarantees:

* Same arguments, same bytes: each sequence's seed is a hash of ``(seed, category, index)``,
  PNG and gzip carry no timestamps, JSON keys are sorted, and rendering runs on one thread
  per worker.
* Interrupting is safe, and quick: a sequence is written into a temporary folder that is
  renamed into place when complete (its ``sequence_part.json`` is the done marker). On Ctrl-C
  (SIGINT) the workers, which ignore it themselves, are stopped at once, without finishing the
  sequences they were rendering; the next run removes their temporary folders.
* A rerun checks what it skips: the part file records the size and SHA-256 of each file of its
  sequence, and a finished sequence with a missing, truncated or altered file is rendered again
  (one line on stderr says which file). The rest are skipped, the unfinished ones done. The
  category annotations are rebuilt from the parts at the end, each written atomically. They
  index every finished sequence of the root: a rerun that asks for fewer sequences per category
  (``reproduce --quick`` on a root that ``--full`` filled) keeps the others listed.
* Fast: sequences are rendered and encoded by a pool of worker processes (``--workers``).
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import multiprocessing as mp
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

from ..command_options import check_image_side
from ..files import check_resume_manifest
from ..folders import writable_folder
from . import sequence_writer
from .co3d import (
    FRAME_ANNOTATIONS,
    SEQUENCE_ANNOTATIONS,
    SET_LISTS_DIR,
    read_json,
    write_jgz,
    write_json,
)
from .sequence_writer import (  # the sequence-level names, importable from here as before
    _TMP_PREFIX,
    PART_FILE,
    check_sequence,
    sequence_name,
    sequence_seed,
    write_sequence,
)

# torch, tqdm and the modules that import torch (_checks, camera_conversions) load inside the
# functions: this module is read by --help (sparsepose_lite.cli), which answers without torch.

__all__ = [
    "generate",
    "write_category_annotations",
    "configure_parser",
    "main",
    "SUBSET_NAME",
    "FORMAT_VERSION",
    "PART_FILE",
    "sequence_seed",
    "sequence_name",
    "check_sequence",
    "world_sequence",
    "write_sequence",
]

SUBSET_NAME = "synthetic"  # set_lists/set_lists_synthetic.json
FORMAT_VERSION = 1
_SAY_AT_MOST = 5  # finished sequences that fail their check named one by one


def world_sequence(manifest: dict, category: str, name: str, image_size: int):
    """The world's sequence behind a sequence that ``generate`` wrote, at another image size.

    Args:
        manifest: the settings ``generate`` stored in the root (``generate_<split>.json``).
        category: the sequence's category.
        name: the sequence's folder name.
        image_size: the side to render at (the cameras' intrinsics scale with it).

    Returns:
        the :class:`sparsepose_lite.world.sequence.Sequence` with the root's orbit, or ``None`` when
        ``name`` is not a name :func:`sequence_name` gives with the manifest's seed (a sequence
        from elsewhere).
    """
    seed = int(manifest["seed"])
    prefix = f"{category}_s{seed}_"
    digits = name[len(prefix) :]
    if not (name.startswith(prefix) and digits.isdigit()):
        return None
    index = int(digits)
    if sequence_name(category, index, seed) != name:  # e.g. unpadded digits
        return None
    return sequence_writer._world().make_sequence(
        category,
        sequence_seed(seed, category, index),
        n_frames=int(manifest["frames"]),
        image_size=image_size,
        background=manifest.get("background", "world"),
    )


# ----------------------------------------------------------------------------- the worker pool


def _mp_context():
    """``fork`` where there is one (Linux): workers start in milliseconds and scripts need no
    ``if __name__ == "__main__"`` guard; safe like torch's DataLoader workers, since each worker
    sets one torch thread before any work. ``spawn`` elsewhere."""
    return mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")


def _prewarm(category: str, image_size: int, background: str) -> None:
    """Fill the world's caches (texture banks, lazy imports) once, before workers are forked,
    so that each does not rebuild them (about 5 CPU seconds each). One thread, as in the
    workers, so the cached values are the ones a worker would compute."""
    import torch

    from sparsepose_lite.camera_conversions import pytorch3d_from_opencv

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with torch.no_grad():
            world = sequence_writer._world()
            seq = world.make_sequence(category, 0, 2, image_size=image_size, background=background)
            seq.render([0])
            K, R, t = (x.double() for x in (seq.orbit.K, seq.orbit.R, seq.orbit.t))
            pytorch3d_from_opencv(K, R, t, (image_size, image_size))
    finally:
        torch.set_num_threads(threads)


@contextlib.contextmanager
def _sigint_held():
    """Hold SIGINT back (pending, not lost) in this thread while worker processes are forked,
    so that none starts with Python's KeyboardInterrupt handler; they inherit the block."""
    held = hasattr(signal, "pthread_sigmask")
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if held else None
    try:
        yield
    finally:
        if held:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _worker_init() -> None:
    """Each worker ignores SIGINT (a Ctrl-C reaches the whole process group: the main process
    alone handles it, by stopping the workers) and computes on one torch thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    import torch

    torch.set_num_threads(1)


def _stop_workers(pool) -> None:
    """End the workers now (SIGTERM), without waiting for the sequences they are rendering;
    their temporary folders are removed at the next start. A second Ctrl-C cannot cut this
    short (in the main thread, where signals are handled)."""
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        pool.terminate()
    finally:
        if main:
            signal.signal(signal.SIGINT, old)


def _write_sequence_task(kwargs: dict) -> tuple[str, str]:
    return kwargs["category"], write_sequence(**kwargs)


def _run_tasks(tasks: list[dict], workers: int, bar) -> None:
    """Write the sequences of ``tasks`` (``write_sequence`` arguments), in ``workers`` processes."""
    if workers <= 1 or len(tasks) <= 1:
        import torch

        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # same arithmetic as in the workers: same bytes
        try:
            for task in tasks:
                write_sequence(**task)
                bar.update(1)
        finally:
            torch.set_num_threads(threads)
        return
    ctx = _mp_context()
    if ctx.get_start_method() == "fork":
        _prewarm(tasks[0]["category"], tasks[0]["image_size"], tasks[0]["background"])
    pool = None
    try:
        with _sigint_held():
            pool = ctx.Pool(min(workers, len(tasks)), initializer=_worker_init)
        for _ in pool.imap_unordered(_write_sequence_task, tasks):
            bar.update(1)
    except BaseException:  # Ctrl-C or a failed sequence: stop now, keep what is finished
        if pool is not None:
            _stop_workers(pool)
        raise
    pool.close()
    pool.join()


# ----------------------------------------------------------------------------- a dataset root


def write_category_annotations(
    out: str | os.PathLike, category: str, names: list[str], split: str
) -> int:
    """Rebuild a category's ``frame_annotations.jgz``, ``sequence_annotations.jgz`` and set list
    from the sequences' parts; return the number of frames."""
    out = Path(out)
    frames, seqs = [], []
    for name in sorted(names):
        part = read_json(out / category / name / PART_FILE)
        seqs.append(part["sequence"])
        frames.extend(part["frames"])
    cat_dir = out / category
    write_jgz(cat_dir / FRAME_ANNOTATIONS, frames)
    write_jgz(cat_dir / SEQUENCE_ANNOTATIONS, seqs)
    entries = [[f["sequence_name"], f["frame_number"], f["image"]["path"]] for f in frames]
    lists = {s: (entries if s == split else []) for s in ("train", "val", "test")}
    write_json(cat_dir / SET_LISTS_DIR / f"set_lists_{SUBSET_NAME}.json", lists)
    return len(frames)


def _split_categories(world, split: str, categories: list[str] | None) -> list[str]:
    """The categories to write: ``categories`` (checked to belong to ``split``) or all of it."""
    split_cats = {"train": list(world.TRAIN_CATEGORIES), "test": list(world.TEST_CATEGORIES)}
    if split not in split_cats:
        raise ValueError(f"--split must be 'train' or 'test', got {split!r}")
    cats = list(categories) if categories else split_cats[split]
    unknown = [c for c in cats if c not in split_cats[split]]
    if unknown:
        raise ValueError(
            f"categories {unknown} are not {split} categories; those are: {split_cats[split]}"
        )
    return cats


def _check_positive(**counts: int) -> None:
    """Raise ``ValueError`` naming the option of any count below 1."""
    for name, v in counts.items():
        if v < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be positive, got {v}")


def _remove_leftovers(out: Path, cats: list[str]) -> None:
    """Remove the temporary folders an interrupted run left behind."""
    for c in cats:
        cdir = out / c
        if cdir.is_dir():
            for p in cdir.iterdir():
                if p.name.startswith(_TMP_PREFIX) and p.is_dir():
                    shutil.rmtree(p)


def _plan(out: Path, cats: list[str], per_category: int, **task) -> tuple[list[dict], int, int]:
    """The ``write_sequence`` tasks still to do, the number of intact finished sequences, and
    how many of the tasks rewrite a finished sequence that fails its check (said on stderr, one
    line a sequence, the first :data:`_SAY_AT_MOST` of them)."""
    tasks, done, rewrite = [], 0, 0
    for c in cats:
        for i in range(per_category):
            folder = out / c / sequence_name(c, i, task["seed"])
            if (folder / PART_FILE).is_file():
                problem = check_sequence(folder)
                if problem is None:
                    done += 1
                    continue
                rewrite += 1
                if rewrite <= _SAY_AT_MOST:
                    print(f"{folder}: {problem}; rendering the sequence again", file=sys.stderr)
            tasks.append(dict(out=str(out), category=c, index=i, **task))
    if rewrite > _SAY_AT_MOST:
        print(f"... {rewrite} finished sequences in all failed their check", file=sys.stderr)
    return tasks, done, rewrite


def _index_categories(out: Path, cats: list[str], per_category: int, seed: int, split: str):
    """Rebuild each category's annotations; return ``(sequences, frames)`` indexed."""
    n_sequences, n_frames = 0, 0
    for c in cats:
        names = [sequence_name(c, i, seed) for i in range(per_category)]
        # finished sequences of an earlier, larger run stay indexed: asking for fewer never
        # hides sequences the root already holds
        while (out / c / sequence_name(c, len(names), seed) / PART_FILE).is_file():
            names.append(sequence_name(c, len(names), seed))
        n_frames += write_category_annotations(out, c, names, split)
        n_sequences += len(names)
    return n_sequences, n_frames


def generate(
    out: str | os.PathLike,
    split: str = "train",
    sequences_per_category: int = 10,
    frames: int = 100,
    image_size: int = 128,
    seed: int = 0,
    categories: list[str] | None = None,
    image_format: str = "png",
    background: str = "world",
    workers: int = 2,
    progress: bool = True,
) -> dict:
    """Write (or complete) a CO3D-format synthetic dataset; see the module docstring.

    Returns:
        a summary dict: ``sequences``, ``frames``, ``written`` (sequences rendered by this
        call), ``rewritten`` (of those, finished ones whose files failed their check),
        ``seconds``.
    """
    from tqdm import tqdm

    world = sequence_writer._world()
    cats = _split_categories(world, split, categories)
    _check_positive(sequences_per_category=sequences_per_category, frames=frames)
    check_image_side(image_size, f"--image-size {image_size}")
    if workers < 0:
        raise ValueError(
            f"--workers must be 0 or more (0 and 1: no worker processes), got {workers}"
        )
    backgrounds = tuple(getattr(world, "BACKGROUNDS", (background,)))
    if background not in backgrounds:
        raise ValueError(f"--background must be one of {backgrounds}, got {background!r}")
    if image_format not in ("png", "jpg"):
        raise ValueError(f"--image-format must be 'png' or 'jpg', got {image_format!r}")

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {
        "format_version": FORMAT_VERSION,
        "split": split,
        "frames": frames,
        "image_size": image_size,
        "seed": seed,
        "image_format": image_format,
        "background": background,
    }
    check_resume_manifest(out / f"generate_{split}.json", settings, "a generated dataset")

    _remove_leftovers(out, cats)
    task = dict(
        seed=seed, frames=frames, image_size=image_size, image_format=image_format,
        background=background,
    )  # fmt: skip
    tasks, done, rewritten = _plan(out, cats, sequences_per_category, **task)
    t0 = time.perf_counter()
    total = len(cats) * sequences_per_category
    bar = tqdm(
        total=total, initial=done, unit="seq", desc=f"generate {split}", disable=not progress
    )
    try:
        _run_tasks(tasks, workers, bar)
    finally:
        bar.close()
    n_sequences, n_frames = _index_categories(out, cats, sequences_per_category, seed, split)
    return {
        "sequences": n_sequences,
        "frames": n_frames,
        "written": len(tasks),
        "rewritten": rewritten,
        "seconds": time.perf_counter() - t0,
    }


# ----------------------------------------------------------------------------- the command


_DEFAULTS_EPILOG = "(what the defaults make)"  # the epilog, written when help is shown


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Writes what the defaults amount to only when help is shown: it needs the world's
    category lists, whose import (torch) is too slow for every start of the CLI."""

    def add_text(self, text):
        super().add_text(_what_the_defaults_make() if text is _DEFAULTS_EPILOG else text)


def _what_the_defaults_make() -> str:
    world = sequence_writer._world()
    d = {k: p.default for k, p in inspect.signature(generate).parameters.items()}
    n, f, s = d["sequences_per_category"], d["frames"], d["image_size"]
    lines = [f"With the defaults ({n} sequences x {f} frames at {s} x {s} per category):"]
    for split, cats in (("train", world.TRAIN_CATEGORIES), ("test", world.TEST_CATEGORIES)):
        lines.append(
            f"  --split {split}: {len(cats)} categories x {n} x {f} = "
            f"{len(cats) * n * f:,} frames of {s} x {s}"
        )
    lines.append(
        "A small set to start with: --sequences-per-category 1 --frames 10 --image-size 64"
    )
    return "\n".join(lines)


def configure_parser(parser: argparse.ArgumentParser) -> None:
    d = {k: p.default for k, p in inspect.signature(generate).parameters.items()}
    parser.formatter_class = _HelpFormatter
    parser.epilog = _DEFAULTS_EPILOG
    parser.add_argument(
        "--out",
        required=True,
        help="dataset root to write (or complete); e.g. data/generated/world",
    )
    parser.add_argument(
        "--split",
        required=True,
        choices=("train", "test"),
        help="train or held-out test categories",
    )
    for flag, meta, what in (
        ("--sequences-per-category", "N", "sequences per category"),
        ("--frames", "F", "frames per sequence"),
        ("--image-size", "S", "square image side in pixels"),
        ("--seed", "K", "base seed of every sequence's world"),
        ("--workers", "W", "render and encode processes"),
    ):
        default = d[flag[2:].replace("-", "_")]
        parser.add_argument(flag, type=int, default=default, metavar=meta,
                            help=f"{what} (default: %(default)s)")  # fmt: skip
    parser.add_argument(
        "--categories",
        nargs="+",
        default=d["categories"],
        help="a subset of the split's categories (default: all of them)",
    )
    parser.add_argument(
        "--image-format",
        choices=("png", "jpg"),
        default=d["image_format"],
        help="png is exact, jpg smaller (default: %(default)s)",
    )
    parser.add_argument(
        "--background",
        default=d["background"],
        help="surroundings passed to the world (default: %(default)s)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    writable_folder(args.out)
    summary = generate(
        out=args.out,
        split=args.split,
        sequences_per_category=args.sequences_per_category,
        frames=args.frames,
        image_size=args.image_size,
        seed=args.seed,
        categories=args.categories,
        image_format=args.image_format,
        background=args.background,
        workers=args.workers,
        progress=not args.quiet,
    )
    s = summary["seconds"]
    rate = summary["written"] * args.frames / s if s > 0 and summary["written"] else 0.0
    again = f", {summary['rewritten']} of them rewritten" if summary["rewritten"] else ""
    print(
        f"{args.out}: {summary['sequences']} sequences, {summary['frames']} frames "
        f"({summary['written']} sequences written now{again}, {s:.1f} s, {rate:.0f} images/s)"
    )
    return 0
