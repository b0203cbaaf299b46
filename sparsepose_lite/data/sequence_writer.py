"""One synthetic sequence on disk: its seed and name, its files, and the check of a finished one.

:func:`write_sequence` renders a sequence of the synthetic world and writes it in CO3D's layout
(:mod:`sparsepose_lite.data.co3d`) into a temporary folder, renamed into place when complete.
Its ``sequence_part.json`` (written last: the done marker) holds the sequence's annotations and
a record of the size and SHA-256 of each file, which :func:`check_sequence` verifies. The
cameras are stored as CO3D stores them, converted by
:func:`sparsepose_lite.camera_conversions.pytorch3d_from_opencv`.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np

from .co3d import (
    dumps_json,
    encode_depth,
    encode_image,
    encode_mask,
    frame_relpaths,
    make_frame_annotation,
    make_sequence_annotation,
    read_json,
)

# torch and the modules that import it (world, camera_conversions) load inside the functions: this
# module is read by --help (sparsepose_lite.cli), which answers without torch.

__all__ = ["PART_FILE", "sequence_seed", "sequence_name", "check_sequence", "write_sequence"]

PART_FILE = "sequence_part.json"  # inside a sequence folder; written last = done marker
FPS = 30.0  # frame_timestamp = frame index / FPS
_TMP_PREFIX = ".tmp-"  # temporary folders of sequences being written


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


# ----------------------------------------------------------------------------- one sequence


def _file_record(data: bytes) -> dict:
    """What a part file records of one file: its size and SHA-256."""
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def check_sequence(folder: str | os.PathLike) -> str | None:
    """``None`` if ``folder`` is a finished sequence whose files are all as its part file
    records them; otherwise what is wrong, in a few words (for a one-line message).

    Reads every recorded file once (a 10-frame sequence at 64 x 64 takes about a millisecond).
    """
    folder = Path(folder)
    if not (folder / PART_FILE).is_file():
        return f"it has no {PART_FILE} (unfinished)"
    try:
        record = read_json(folder / PART_FILE)["files"]
        items = sorted(record.items())
    except (ValueError, KeyError, TypeError, AttributeError):
        return f"its {PART_FILE} is unreadable or records no file sizes and hashes"
    for rel, want in items:
        path = folder / rel
        if not path.is_file():
            return f"{rel} is missing"
        data = path.read_bytes()
        if len(data) != want.get("bytes"):
            return f"{rel} has {len(data)} bytes, not the {want.get('bytes')} recorded"
        if hashlib.sha256(data).hexdigest() != want.get("sha256"):
            return f"{rel} differs from what was written (SHA-256)"
    return None


def _frame_files(r: dict, j: int, rel: dict, image_format: str) -> tuple[dict[str, bytes], float]:
    """The encoded image, mask, depth and depth mask of frame ``j`` of a render ``r``, by path,
    and the mask's mass (as the 8-bit mask stores it)."""
    rgb = _to_uint8_hwc(r["rgb"][j])
    mask = r["mask"][j, 0].cpu().numpy().astype(np.float32)
    depth = r["depth"][j, 0].cpu().numpy().astype(np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    files = {
        rel["image"]: encode_image(rgb, image_format),
        rel["mask"]: encode_mask(mask),
        rel["depth"]: encode_depth(depth, 1.0),
        rel["depth_mask"]: encode_mask(valid),
    }
    return files, float(np.round(np.clip(mask, 0, 1) * 255.0).sum() / 255.0)


def _frame_annotation(name: str, i: int, rel: dict, size: tuple, mass: float, camera) -> dict:
    """Frame ``i``'s annotation; ``camera = (R, T, focal_length, principal_point)``, PyTorch3D's."""
    return make_frame_annotation(
        name,
        i + 1,  # CO3D's files start at frame000001
        i / FPS,
        rel["image"],
        size,
        *camera,
        "ndc_isotropic",
        mask_path=rel["mask"],
        mask_mass=mass,
        depth_path=rel["depth"],
        depth_scale_adjustment=1.0,
        depth_mask_path=rel["depth_mask"],
    )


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
    """Render one sequence and write it atomically; return its name.

    A finished sequence whose files all match its record (:func:`check_sequence`) is skipped;
    any other folder of that name is replaced.
    """
    import torch

    from sparsepose_lite.camera_conversions import pytorch3d_from_opencv

    out = Path(out)
    name = sequence_name(category, index, seed)
    final = out / category / name
    if check_sequence(final) is None:
        return name
    tmp = out / category / f"{_TMP_PREFIX}{name}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    for sub in ("images", "masks", "depths", "depth_masks"):
        (tmp / sub).mkdir(parents=True)
    seq = _world().make_sequence(category, sequence_seed(seed, category, index), n_frames=frames,
                                 image_size=image_size, background=background)  # fmt: skip
    K, R, t = seq.orbit.K, seq.orbit.R, seq.orbit.t
    cameras = pytorch3d_from_opencv(
        K.double(), R.double(), t.double(), (image_size, image_size), "ndc_isotropic"
    )
    annots, record = [], {}
    for start in range(0, K.shape[0], chunk):
        idx = list(range(start, min(K.shape[0], start + chunk)))
        with torch.no_grad():
            r = seq.render(idx)
        if tuple(r["rgb"].shape[-2:]) != (image_size, image_size):  # the cameras assume this size
            raise ValueError(
                f"the world rendered {tuple(r['rgb'].shape[-2:])}, not {image_size}x{image_size}"
            )
        for j, i in enumerate(idx):
            rel = frame_relpaths(category, name, i + 1, image_format)
            files, mass = _frame_files(r, j, rel, image_format)
            for path, data in files.items():
                inside = Path(path).relative_to(f"{category}/{name}").as_posix()
                (tmp / inside).write_bytes(data)
                record[inside] = _file_record(data)
            camera = tuple(c[i] for c in cameras)
            annots.append(_frame_annotation(name, i, rel, (image_size,) * 2, mass, camera))
    part = {
        "sequence": make_sequence_annotation(name, category, 1.0),
        "frames": annots,
        "files": record,
    }
    (tmp / PART_FILE).write_bytes(dumps_json(part))
    if final.exists():  # a folder without a valid done marker is not ours to trust: redo it
        shutil.rmtree(final)
    os.replace(tmp, final)  # atomic: the sequence appears complete or not at all
    return name
