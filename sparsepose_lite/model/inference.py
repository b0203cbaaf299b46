"""Inference: save and load model checkpoints, predict poses for C images with known K.

A model checkpoint is a dict ``{"version", "config", "state_dict", "package_version"}``
(plain Python and tensors, so it loads with ``torch.load(..., weights_only=True)``); a trainer
may add keys of its own (optimizer, step, ...), which :func:`load_model` ignores.

Example:
    >>> import tempfile, os
    >>> from sparsepose_lite.model import SparsePose, SparsePoseConfig
    >>> model = SparsePose(SparsePoseConfig(refine_steps=1, n_points=16))
    >>> path = os.path.join(tempfile.mkdtemp(), "model.pt")
    >>> save_model(model, path)
    >>> model = load_model(path)
    >>> K = torch.tensor([[50.0, 0, 40], [0, 50.0, 30], [0, 0, 1]]).expand(3, 3, 3)
    >>> out = predict_poses(model, torch.rand(3, 3, 60, 80), K)
    >>> tuple(out["R"].shape), tuple(out["t"].shape)
    ((3, 3, 3), (3, 3))
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image, UnidentifiedImageError

from .. import __version__
from .._checks import load_torch_file
from ..data.crops import resize_frames
from ..data.encodings import rgb_float
from ..files import atomic_torch_save
from ..search.stage import SearchConfig
from .confidence import ground_confidence, reference_angle_confidence
from .config import CHECKPOINT_VERSION, SHIPPED_CHECKPOINT, SparsePoseConfig, config_differences
from .pipeline import PipelineConfig, PosePipeline, split_config
from .searched_poses import search_poses
from .sparsepose import SparsePose
from .synchronise import synchronised_poses


def shipped_checkpoint() -> Path:
    """The path of the shipped checkpoint; ``FileNotFoundError`` naming it if it is missing."""
    if not SHIPPED_CHECKPOINT.is_file():
        raise FileNotFoundError(
            f"the shipped checkpoint is missing: {SHIPPED_CHECKPOINT} (reinstall the package, "
            "or train one: sparsepose-lite train --preset quick --out runs/quick)"
        )
    return SHIPPED_CHECKPOINT


def _as_pipeline(model: SparsePose | PosePipeline) -> PosePipeline:
    return model if isinstance(model, PosePipeline) else PosePipeline(model)


def model_checkpoint(model: SparsePose | PosePipeline, **extra: Any) -> dict[str, Any]:
    """The checkpoint dict of ``model`` (plus any ``extra`` entries): both parts' configs and
    their weights (:mod:`sparsepose_lite.model.pipeline`)."""
    pipe = _as_pipeline(model)
    search = pipe.config.search
    return {
        "version": CHECKPOINT_VERSION,
        "package_version": __version__,
        "config": pipe.cfg.to_dict(),
        "search": None if search is None else search.to_dict(),
        "state_dict": pipe.flat_state_dict(),
        **extra,
    }


def save_model(
    model: SparsePose | PosePipeline, path: str | os.PathLike, half: bool = False, **extra: Any
) -> None:
    """Write :func:`model_checkpoint` to ``path`` atomically (temp file + ``os.replace``).

    ``half=True`` stores the floating-point weights as float16 (half the file size, for a
    checkpoint committed to the repository); :func:`load_model` casts them back to float32.
    """
    ckpt = model_checkpoint(model, **extra)
    if half:
        ckpt["state_dict"] = {
            k: v.half() if v.is_floating_point() else v for k, v in ckpt["state_dict"].items()
        }
    atomic_torch_save(ckpt, path)


def checkpoint_config(ckpt: dict[str, Any], path: str | os.PathLike) -> PipelineConfig:
    """The pipeline config a checkpoint dict stores (an older one's search config, inside the
    model config, read too: :func:`~sparsepose_lite.model.pipeline.split_config`)."""
    try:
        model, search = split_config(ckpt["config"], ckpt.get("search"))
        return PipelineConfig(
            SparsePoseConfig.from_dict(model),
            None if search is None else SearchConfig.from_dict(dict(search)),
        )
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: bad config: {err}") from err


def _read_checkpoint(path: Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """The dict of a model checkpoint of this version (:func:`load_model`'s errors)."""
    ckpt = load_torch_file(path, map_location, what="sparsepose-lite checkpoint")
    if not isinstance(ckpt, dict) or not {"version", "config", "state_dict"} <= set(ckpt):
        raise ValueError(
            f"{path}: not a sparsepose-lite model checkpoint (needs the keys "
            "version, config, state_dict)"
        )
    if ckpt["version"] != CHECKPOINT_VERSION:
        raise ValueError(
            f"{path}: checkpoint version {ckpt['version']!r}, this code reads "
            f"{CHECKPOINT_VERSION!r}"
        )
    return ckpt


def read_checkpoint_config(path: str | os.PathLike) -> PipelineConfig:
    """The pipeline config of the checkpoint at ``path`` (:func:`checkpoint_config`), without
    building its model; the errors of :func:`load_model` for a file that is not one."""
    return checkpoint_config(_read_checkpoint(Path(path)), path)


def load_model(
    path: str | os.PathLike,
    map_location: str | torch.device = "cpu",
    expected_config: SparsePoseConfig | None = None,
) -> PosePipeline:
    """Rebuild a :class:`~sparsepose_lite.model.pipeline.PosePipeline` (the paper's model and
    any search stage) from a checkpoint, in eval mode.

    Args:
        path: the checkpoint file.
        map_location: device to load to.
        expected_config: if given, the checkpoint's model config must equal it.

    Raises:
        FileNotFoundError: no such file.
        ValueError: not a model checkpoint (a damaged file, or one holding other objects than
            tensors and plain Python values: PyTorch's safe loader refuses it), another
            checkpoint version, an unknown or different config, or weights that do not fit
            the config (names the keys).
    """
    path = Path(path)
    ckpt = _read_checkpoint(path, map_location)
    cfg = checkpoint_config(ckpt, path)
    if expected_config is not None and cfg.model != expected_config:
        diff = config_differences(cfg.model, expected_config)
        raise ValueError(
            f"{path}: checkpoint config differs from the expected one: "
            + ", ".join(f"{k}={a!r} (expected {b!r})" for k, (a, b) in diff.items())
        )
    model = PosePipeline.build(cfg, load_encoder_weights=False)
    state = ckpt["state_dict"]
    own = model.flat_state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [
        f"{k} {tuple(state[k].shape)} vs {tuple(v.shape)}"
        for k, v in own.items()
        if k in state and state[k].shape != v.shape
    ]
    if missing or unexpected or shapes:
        raise ValueError(
            f"{path}: weights do not fit the config: missing {missing[:5]}, "
            f"unexpected {unexpected[:5]}, shape mismatches {shapes[:5]}"
        )
    model.load_flat_state_dict(state)
    return model.to(map_location).eval()


def has_search_stage(path: str | os.PathLike) -> bool:
    """Whether the checkpoint at ``path`` holds a ground yaw search stage (the methods
    ``search`` and ``sparsepose-search`` need one; ``train --stage view-head`` adds it)."""
    return read_checkpoint_config(path).search is not None


#: Float images with values past these are refused: they are not in [0, 1] (0..255, or
#: normalized by a mean and std); values just outside, from resampling, are clamped.
FLOAT_RANGE = (-0.5, 1.5)


def _read_image_file(path: str | os.PathLike, i: int) -> np.ndarray:
    """An image file as float32 ``(H, W, 3)`` RGB in [0, 1], any mode
    (:func:`~sparsepose_lite.data.encodings.rgb_float`)."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"image {i}: no such file: {path}")
    try:
        with Image.open(path) as im:
            return rgb_float(im)
    except (UnidentifiedImageError, OSError, ValueError) as err:
        raise ValueError(f"image {i}: {path}: not a readable image ({err})") from None


def _as_image(img: Any, i: int) -> torch.Tensor:
    """One image as float ``(3, H, W)`` in [0, 1].

    Accepts a file path or a PIL image of any mode (converted to RGB: grayscale repeated,
    alpha dropped, 16-bit and float images scaled to [0, 1]:
    :func:`~sparsepose_lite.data.encodings.rgb_float`),
    or a torch/numpy array ``(3, H, W)`` / ``(H, W, 3)`` or grayscale ``(H, W)`` /
    ``(1, H, W)`` / ``(H, W, 1)`` (repeated to RGB), uint8 (divided by 255) or float in [0, 1].
    """
    if isinstance(img, (str, os.PathLike)):
        img = _read_image_file(img, i)
    elif isinstance(img, Image.Image):
        img = rgb_float(img)
    x = img if isinstance(img, torch.Tensor) else torch.as_tensor(np.asarray(img))
    if x.dim() == 2:
        x = x[None]
    elif x.dim() == 3 and x.shape[0] not in (1, 3) and x.shape[-1] in (1, 3):
        x = x.permute(2, 0, 1)
    if x.dim() != 3 or x.shape[0] not in (1, 3):
        raise ValueError(
            f"image {i}: expected (3, H, W) or (H, W, 3), or grayscale (H, W), got {tuple(x.shape)}"
        )
    x = x.expand(3, -1, -1)
    if x.dtype == torch.uint8:
        return x.float() / 255.0
    if not x.is_floating_point():
        raise ValueError(f"image {i}: dtype {x.dtype} is not supported; pass uint8 or float")
    if not torch.isfinite(x).all():
        raise ValueError(f"image {i}: contains non-finite values (NaN or inf)")
    lo, hi = float(x.min()), float(x.max())
    if lo < FLOAT_RANGE[0]:  # first: a normalized image has large values too
        raise ValueError(
            f"image {i}: float values down to {lo:g}, expected [0, 1] (undo any mean/std "
            "normalization: the model takes [0, 1])"
        )
    if hi > FLOAT_RANGE[1]:
        raise ValueError(
            f"image {i}: float values up to {hi:g}, expected [0, 1] (divide by 255 or pass uint8)"
        )
    return x.float()


def _check_intrinsics(K: Any, n: int) -> torch.Tensor:
    if K is None:
        raise ValueError("K is required: SparsePose needs the known intrinsics of every image")
    if isinstance(K, Sequence) and not isinstance(K, torch.Tensor):
        K = torch.stack([torch.as_tensor(np.asarray(k), dtype=torch.float64) for k in K])
    K = torch.as_tensor(K, dtype=torch.float64)
    if K.shape == (3, 3):
        K = K.expand(n, 3, 3)
    if K.shape != (n, 3, 3):
        raise ValueError(f"K: expected shape ({n}, 3, 3) or (3, 3), got {tuple(K.shape)}")
    for i in range(n):
        fx, fy = float(K[i, 0, 0]), float(K[i, 1, 1])
        if not (np.isfinite(fx) and np.isfinite(fy)):
            raise ValueError(f"image {i}: focal length missing (fx={fx}, fy={fy})")
        if fx <= 0 or fy <= 0:
            raise ValueError(f"image {i}: focal length must be positive, got fx={fx}, fy={fy}")
    if not torch.isfinite(K).all():
        raise ValueError("K: contains non-finite values")
    return K


@torch.no_grad()
def predict_poses(
    model: PosePipeline | SparsePose,
    images: Any,
    K: Any,
    return_steps: bool = False,
    seed: int = 0,
    synchronise: bool = False,
    search: bool = False,
) -> dict[str, torch.Tensor]:
    """Camera poses of C images of one object, in the canonical frame (image 0 = reference).

    Each image is resized to the model's ``image_size`` (square; the aspect ratio changes
    and K is adjusted exactly, see :func:`~sparsepose_lite.cameras.crop_resize_intrinsics`).
    With ``search`` the images are *full frames* instead (the object and the ground around it),
    of one size: the ground yaw search finds the poses and the refiner starts from them
    (:func:`sparsepose_lite.model.searched_poses.search_poses`, a departure from the paper).

    Args:
        model: a :class:`~sparsepose_lite.model.pipeline.PosePipeline` (from
            :func:`load_model`) or a :class:`SparsePose`.
        images: ``(C, 3, H, W)`` tensor or array, or a list of C images of any sizes: arrays
            ``(3, H_i, W_i)`` / ``(H_i, W_i, 3)`` (grayscale ``(H_i, W_i)`` and
            ``(1, H_i, W_i)`` are repeated to RGB), PIL images or image file paths (any mode
            PIL reads, 16-bit too: :func:`~sparsepose_lite.data.encodings.rgb_float`; an alpha
            channel dropped). uint8 is divided by 255; float
            images must hold values in [0, 1]: one past 1.5 (e.g. in 0..255) or below -0.5
            (normalized) is refused, values just outside [0, 1] (from resampling) are clamped.
        K: ``(C, 3, 3)`` (or one ``(3, 3)`` for all) pixel intrinsics of the given images.
        return_steps: also return every refinement step (of the pass with image 0 as the
            reference).
        seed: seed of the refiner's sample points (same seed, same output).
        synchronise: run the model once per reference image and synchronise the rotations
            (:mod:`sparsepose_lite.model.synchronise`; a departure from the paper, C times the
            cost, more accurate on wide baselines).
        search: start from the pipeline's ground yaw search instead of the initial estimate
            (the pipeline needs a search stage, ``model.search``; ``synchronise`` does not
            apply).

    Returns:
        dict with ``R (C, 3, 3)`` and ``t (C, 3)`` (OpenCV world-to-camera, float32, CPU),
        each camera's ``confidence (C,)`` in [0, 1] (:mod:`~sparsepose_lite.model.confidence`:
        with ``synchronise`` the reference passes' agreement, with ``search`` the search's
        agreement, else from its predicted angle from image 0); with ``return_steps`` also
        ``R_steps (T+1, C, 3, 3)``, ``t_steps (T+1, C, 3)``.

    Raises:
        ValueError: fewer than 2 images, more than the model takes, a bad image (shape, dtype,
            range, non-finite values or an unreadable file; the message names the image), or
            a missing or non-positive focal length.
        FileNotFoundError: an image path that does not exist.
    """
    loaded, K = _checked_inputs(images, K, model.cfg.max_views)
    n = len(loaded)
    if search:
        return _searched(model, loaded, K, seed, return_steps)
    device = next(model.parameters()).device
    batch_images, batch_K = _model_inputs(loaded, K, model.cfg.image_size, device)
    mask = torch.ones(1, n, dtype=torch.bool, device=device)
    gen = torch.Generator(device=device).manual_seed(seed)
    was_training = model.training
    model.eval()
    try:
        out: dict[str, torch.Tensor] = {}
        if return_steps or not synchronise:  # synchronising runs the reference pass itself
            out = model(batch_images, batch_K, mask, generator=gen)
        if synchronise:
            gen = torch.Generator(device=device).manual_seed(seed)
            out.update(synchronised_poses(model, batch_images, batch_K, mask, generator=gen))
    finally:
        model.train(was_training)
    result = {"R": out["R"][0].float().cpu(), "t": out["t"][0].float().cpu()}
    if synchronise:
        result["confidence"] = out["confidence"][0].float().cpu()
    else:
        result["confidence"] = reference_angle_confidence(result["R"])
    if return_steps:
        result["R_steps"] = out["R_steps"][:, 0].float().cpu()
        result["t_steps"] = out["t_steps"][:, 0].float().cpu()
    return result


def _checked_inputs(images: Any, K: Any, max_views: int) -> tuple[list[torch.Tensor], torch.Tensor]:
    """:func:`predict_poses`' images as ``(3, H_i, W_i)`` float tensors and ``K (C, 3, 3)``."""
    if isinstance(images, (torch.Tensor, np.ndarray)) and images.ndim == 4:
        images = list(images)
    if not isinstance(images, Sequence) or isinstance(images, (str, bytes)):
        raise ValueError("images: expected a (C, 3, H, W) tensor or a list of images")
    n = len(images)
    if n < 2:
        raise ValueError(f"need at least 2 images to estimate relative poses, got {n}")
    if n > max_views:
        raise ValueError(f"got {n} images; this model takes at most {max_views}")
    K = _check_intrinsics(K, n)
    return [_as_image(img, i) for i, img in enumerate(images)], K


def _searched(model: PosePipeline, frames: list, K: torch.Tensor, seed: int, return_steps: bool):
    """``predict_poses(..., search=True)``: full frames of one size through the search."""
    sizes = {tuple(x.shape[-2:]) for x in frames}
    if len(sizes) != 1:
        raise ValueError(f"search: the full frames must have one size, got {sorted(sizes)}")
    out = search_poses(
        model, torch.stack(frames).clamp(0, 1), K, refine=model.refiner is not None, seed=seed
    )
    result = {"R": out["R"], "t": out["t"], "confidence": ground_confidence(out["agreement"])}
    if return_steps:
        result.update(R_steps=out["R_steps"], t_steps=out["t_steps"])
    return result


def _model_inputs(
    frames: list, K: torch.Tensor, S: int, device
) -> tuple[torch.Tensor, torch.Tensor]:
    """Images resized to ``S x S`` as a ``(1, C, 3, S, S)`` batch, and their ``(1, C, 3, 3)`` K."""
    resized = [resize_frames(x, K[i], (S, S)) for i, x in enumerate(frames)]
    return (
        torch.stack([x for x, _ in resized])[None].to(device),
        torch.stack([k for _, k in resized])[None].to(device=device, dtype=torch.float32),
    )
