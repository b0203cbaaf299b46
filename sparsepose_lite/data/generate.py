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
* Interrupting is safe: a sequence is written into a temporary folder that is renamed into
  place when complete (its ``sequence_part.json`` is the done marker), so a rerun skips
  finished sequences and redoes the rest. The category annotations are rebuilt from those
  parts at the end, each written atomically. They index every finished sequence of the root:
  a rerun that asks for fewer sequences per category (``reproduce --quick`` on a root that
  ``--full`` filled) keeps the others listed.
* Fast: sequences are rendered and encoded by a pool of worker processes (``--workers``).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import time
from pathlib import Path

import numpy as np

from .co3d import (
    FRAME_ANNOTATIONS,
    SEQUENCE_ANNOTATIONS,
    SET_LISTS_DIR,
    dumps_json,
    encode_depth,
    encode_image,
    encode_mask,
    frame_relpaths,
    make_frame_annotation,
    make_sequence_annotation,
    read_json,
    write_jgz,
    write_json,
)

PART_FILE = "sequence_part.json"  # inside a sequence folder; written last = done marker
SUBSET_NAME = "synthetic"  # set_lists/set_lists_synthetic.json
FPS = 30.0  # frame_timestamp = frame index / FPS
FORMAT_VERSION = 1
_TMP_PREFIX = ".tmp-"


def sequence_seed(seed: int, category: str, index: int) -> int:
    """The world seed of sequence ``index`` of ``category``: a stable hash, in ``[0, 2**31)``.

    >>> sequence_seed(0, "mug", 3) == sequence_seed(0, "mug", 3) != sequence_seed(1, "mug", 3)
    True
    """
    digest = hashlib.sha256(f"sparsepose-lite/{seed}/{category}/{index}".encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def sequence_name(category: str, index: int, seed: int) -> str:
    """Sequence folder name; unique across categories and seeds, as CO3D's are."""
    return f"{category}_s{seed}_{index:04d}"


def _world():
    import sparsepose_lite.world as world

    return world


def _to_uint8_hwc(rgb) -> np.ndarray:
    """``(3, H, W)`` float [0, 1] tensor -> uint8 ``(H, W, 3)``."""
    a = rgb.detach().cpu().clamp(0, 1).permute(1, 2, 0).numpy()
    return np.round(a * 255.0).astype(np.uint8)


def write_sequence(
    out: str | os.PathLike,
    category: str,
    index: int,
    seed: int,
    frames: int,
    image_size: int,
    image_format: str = "png",
    background: str = "world",
    chunk: int = 25,
) -> str:
    """Render one sequence and write it atomically; return its name (skip if already done)."""
    import torch

    from sparsepose_lite.cameras import pytorch3d_from_opencv

    out = Path(out)
    name = sequence_name(category, index, seed)
    final = out / category / name
    if (final / PART_FILE).is_file():
        return name
    if final.exists():  # a folder without its done marker is not ours to trust: redo it
        shutil.rmtree(final)
    tmp = out / category / f"{_TMP_PREFIX}{name}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    for sub in ("images", "masks", "depths", "depth_masks"):
        (tmp / sub).mkdir(parents=True)

    seq = _world().make_sequence(
        category,
        sequence_seed(seed, category, index),
        n_frames=frames,
        image_size=image_size,
        background=background,
    )
    K, R, t = seq.orbit.K, seq.orbit.R, seq.orbit.t
    n = K.shape[0]
    Rp, Tp, fp, pp = pytorch3d_from_opencv(
        K.double(), R.double(), t.double(), (image_size, image_size), "ndc_isotropic"
    )
    annots = []
    for start in range(0, n, chunk):
        idx = list(range(start, min(n, start + chunk)))
        with torch.no_grad():
            r = seq.render(idx)
        if tuple(r["rgb"].shape[-2:]) != (image_size, image_size):  # the cameras assume this size
            raise ValueError(
                f"the world rendered {tuple(r['rgb'].shape[-2:])}, not {image_size}x{image_size}"
            )
        for j, i in enumerate(idx):
            num = i + 1  # CO3D's files start at frame000001
            rel = frame_relpaths(category, name, num, image_format)
            rgb = _to_uint8_hwc(r["rgb"][j])
            mask = r["mask"][j, 0].cpu().numpy().astype(np.float32)
            depth = r["depth"][j, 0].cpu().numpy().astype(np.float32)
            valid = np.isfinite(depth) & (depth > 0)
            for key, data in (
                ("image", encode_image(rgb, image_format)),
                ("mask", encode_mask(mask)),
                ("depth", encode_depth(depth, 1.0)),
                ("depth_mask", encode_mask(valid)),
            ):
                (tmp / Path(rel[key]).relative_to(f"{category}/{name}")).write_bytes(data)
            mass = float(np.round(np.clip(mask, 0, 1) * 255.0).sum() / 255.0)
            annots.append(
                make_frame_annotation(
                    name,
                    num,
                    i / FPS,
                    rel["image"],
                    (rgb.shape[0], rgb.shape[1]),
                    Rp[i],
                    Tp[i],
                    fp[i],
                    pp[i],
                    "ndc_isotropic",
                    mask_path=rel["mask"],
                    mask_mass=mass,
                    depth_path=rel["depth"],
                    depth_scale_adjustment=1.0,
                    depth_mask_path=rel["depth_mask"],
                )
            )
    part = {"sequence": make_sequence_annotation(name, category, 1.0), "frames": annots}
    (tmp / PART_FILE).write_bytes(dumps_json(part))
    os.replace(tmp, final)  # atomic: the sequence appears complete or not at all
    return name


def _mp_context():
    """``fork`` where there is one (Linux): workers start in milliseconds and scripts need no
    ``if __name__ == "__main__"`` guard; safe like torch's DataLoader workers, since each worker
    sets one torch thread before any work. ``spawn`` elsewhere."""
    import multiprocessing as mp

    return mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")


def _prewarm(category: str, image_size: int, background: str) -> None:
    """Fill the world's caches (texture banks, lazy imports) once, before workers are forked,
    so that each does not rebuild them (about 5 CPU seconds each). One thread, as in the
    workers, so the cached values are the ones a worker would compute."""
    import torch

    from sparsepose_lite.cameras import pytorch3d_from_opencv

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with torch.no_grad():
            seq = _world().make_sequence(category, 0, n_frames=2, image_size=image_size,
                                         background=background)  # fmt: skip
            seq.render([0])
            pytorch3d_from_opencv(seq.orbit.K.double(), seq.orbit.R.double(),
                                  seq.orbit.t.double(), (image_size, image_size))  # fmt: skip
    finally:
        torch.set_num_threads(threads)


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)


def _write_sequence_task(kwargs: dict) -> tuple[str, str]:
    return kwargs["category"], write_sequence(**kwargs)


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
        call), ``seconds``.
    """
    from tqdm import tqdm

    world = _world()
    split_cats = {"train": list(world.TRAIN_CATEGORIES), "test": list(world.TEST_CATEGORIES)}
    if split not in split_cats:
        raise ValueError(f"--split must be 'train' or 'test', got {split!r}")
    cats = list(categories) if categories else split_cats[split]
    unknown = [c for c in cats if c not in split_cats[split]]
    if unknown:
        raise ValueError(
            f"categories {unknown} are not {split} categories; those are: {split_cats[split]}"
        )
    for name, v in (
        ("--sequences-per-category", sequences_per_category),
        ("--frames", frames),
        ("--image-size", image_size),
    ):
        if v < 1:
            raise ValueError(f"{name} must be positive, got {v}")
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
    manifest = out / f"generate_{split}.json"
    if manifest.is_file():
        old = read_json(manifest)
        if old != settings:
            diff = {k: (old.get(k), v) for k, v in settings.items() if old.get(k) != v}
            raise ValueError(
                f"{out} was generated with other settings {diff} (old, new); "
                "use the same settings to resume, or a new --out"
            )
    else:
        write_json(manifest, settings)

    for c in cats:  # leftovers of an interrupted run
        cdir = out / c
        if cdir.is_dir():
            for p in cdir.iterdir():
                if p.name.startswith(_TMP_PREFIX) and p.is_dir():
                    shutil.rmtree(p)

    tasks, done = [], 0
    for c in cats:
        for i in range(sequences_per_category):
            if (out / c / sequence_name(c, i, seed) / PART_FILE).is_file():
                done += 1
            else:
                tasks.append(
                    dict(
                        out=str(out),
                        category=c,
                        index=i,
                        seed=seed,
                        frames=frames,
                        image_size=image_size,
                        image_format=image_format,
                        background=background,
                    )
                )
    t0 = time.perf_counter()
    total = len(cats) * sequences_per_category
    bar = tqdm(
        total=total, initial=done, unit="seq", desc=f"generate {split}", disable=not progress
    )
    try:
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
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed

            ctx = _mp_context()
            if ctx.get_start_method() == "fork":
                _prewarm(tasks[0]["category"], image_size, background)

            with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init) as pool:
                futures = [pool.submit(_write_sequence_task, task) for task in tasks]
                try:
                    for fut in as_completed(futures):
                        fut.result()
                        bar.update(1)
                except BaseException:
                    for fut in futures:
                        fut.cancel()
                    raise
    finally:
        bar.close()

    n_frames, total = 0, 0
    for c in cats:
        names = [sequence_name(c, i, seed) for i in range(sequences_per_category)]
        # finished sequences of an earlier, larger run stay indexed: asking for fewer never
        # hides sequences the root already holds
        while (out / c / sequence_name(c, len(names), seed) / PART_FILE).is_file():
            names.append(sequence_name(c, len(names), seed))
        n_frames += write_category_annotations(out, c, names, split)
        total += len(names)
    return {
        "sequences": total,
        "frames": n_frames,
        "written": len(tasks),
        "seconds": time.perf_counter() - t0,
    }


def configure_parser(parser: argparse.ArgumentParser) -> None:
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
    parser.add_argument("--sequences-per-category", type=int, default=10, metavar="N")
    parser.add_argument(
        "--frames", type=int, default=100, metavar="F", help="frames per sequence (default 100)"
    )
    parser.add_argument(
        "--image-size", type=int, default=128, metavar="S", help="square image side in pixels"
    )
    parser.add_argument("--seed", type=int, default=0, metavar="K")
    parser.add_argument(
        "--categories", nargs="+", default=None, help="a subset of the split's categories"
    )
    parser.add_argument(
        "--image-format", choices=("png", "jpg"), default="png", help="png is exact (default)"
    )
    parser.add_argument(
        "--background", default="world", help="surroundings passed to the world (default: world)"
    )
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    from .._checks import writable_folder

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
    print(
        f"{args.out}: {summary['sequences']} sequences, {summary['frames']} frames "
        f"({summary['written']} sequences written now, {s:.1f} s, {rate:.0f} images/s)"
    )
    return 0
