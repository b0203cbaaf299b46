"""Input checks shared by the package: shapes, finiteness, numpy -> torch and files written by
``torch.save`` (the commands' output folders are checked by :mod:`sparsepose_lite.folders`).

Every public geometry function validates its inputs here so that bad input fails with a
message naming the argument, the expected shape and the received one -- never with an opaque
error from deep inside torch.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch


def as_tensor(x: Any, name: str, dtype: torch.dtype | None = None) -> torch.Tensor:
    """Return ``x`` as a floating-point tensor (numpy arrays and lists are converted).

    Integer input becomes ``torch.get_default_dtype()``; float64 stays float64.
    """
    if isinstance(x, torch.Tensor):
        t = x
    elif isinstance(x, (np.ndarray, list, tuple, float, int)):
        t = torch.as_tensor(np.asarray(x))
    else:
        raise TypeError(f"{name}: expected a torch.Tensor or numpy array, got {type(x).__name__}")
    if dtype is not None:
        t = t.to(dtype)
    elif not t.is_floating_point():
        t = t.to(torch.get_default_dtype())
    return t


def check_shape(x: torch.Tensor, name: str, trailing: tuple[int, ...], min_dims: int = 0) -> None:
    """Raise ``ValueError`` unless ``x.shape`` ends with ``trailing`` (``-1`` = any size).

    Args:
        x: the tensor to check.
        name: the argument's name, used in the message.
        trailing: expected trailing sizes, e.g. ``(3, 3)``.
        min_dims: the least number of leading dimensions required before ``trailing``.
    """
    shape = tuple(x.shape)
    n = len(trailing)
    ok = len(shape) >= n + min_dims and all(
        e == -1 or s == e for s, e in zip(shape[len(shape) - n :], trailing, strict=False)
    )
    if not ok:
        dims = ["N"] * min_dims if min_dims else ["..."]
        exp = "(" + ", ".join(dims + ["*" if e == -1 else str(e) for e in trailing]) + ")"
        raise ValueError(f"{name}: expected shape {exp}, got {shape}")


class NonFiniteValues(ValueError):
    """What :func:`check_finite` raises (a learned method tells by it the NaN of its own
    weights, its inputs checked before, from other bad input)."""


def check_finite(x: torch.Tensor, name: str) -> None:
    """Raise :class:`NonFiniteValues` (a ``ValueError``) if ``x`` holds NaN or infinity."""
    if not torch.isfinite(x).all():
        bad = int((~torch.isfinite(x)).sum())
        raise NonFiniteValues(f"{name}: contains {bad} non-finite value(s) (NaN or inf)")


def check_same_leading(
    a: torch.Tensor, b: torch.Tensor, na: str, nb: str, trail_a: int, trail_b: int
) -> None:
    """Raise ``ValueError`` unless the leading (batch) dims of ``a`` and ``b`` broadcast."""
    la, lb = a.shape[: a.dim() - trail_a], b.shape[: b.dim() - trail_b]
    # by hand: torch.broadcast_shapes imports sympy on first use (~1 s per process)
    if any(x != y and 1 not in (x, y) for x, y in zip(reversed(la), reversed(lb), strict=False)):
        raise ValueError(
            f"{na} {tuple(a.shape)} and {nb} {tuple(b.shape)}: leading dimensions "
            f"{tuple(la)} and {tuple(lb)} do not broadcast"
        )


def check_pose(R: Any, t: Any) -> tuple[torch.Tensor, torch.Tensor]:
    """``R (..., 3, 3)`` and ``t (..., 3)`` as tensors of one dtype with broadcasting leading
    dimensions; otherwise ``ValueError`` naming the argument."""
    R = as_tensor(R, "R")
    t = as_tensor(t, "t", dtype=R.dtype)
    check_shape(R, "R", (3, 3))
    check_shape(t, "t", (3,))
    check_same_leading(R, t, "R", "t", 2, 1)
    return R, t


def load_torch_file(path: str | os.PathLike, map_location: Any = "cpu", what: str = "file") -> Any:
    """``torch.load(path, weights_only=True)``, with one line instead of PyTorch's error.

    PyTorch's safe loader refuses a damaged file and a pickle of arbitrary objects alike; its
    message then suggests turning the safe loader off, which would let such a file run code.
    This one only says the file was refused.

    Args:
        path: the file.
        map_location: passed to ``torch.load``.
        what: what the file should be, for the message (e.g. ``"sparsepose-lite checkpoint"``).

    Raises:
        FileNotFoundError: no such file.
        ValueError: PyTorch's safe loader refused the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    try:
        with warnings.catch_warnings():  # PyTorch's notes on the pickle protocol, if any
            warnings.simplefilter("ignore")
            return torch.load(path, map_location=map_location, weights_only=True)
    except OSError:
        raise
    except Exception:  # pickle errors, damaged or truncated zip archives, empty files
        raise ValueError(
            f"{path}: not a {what}, or it holds objects other than tensors and plain Python "
            "values; PyTorch's safe loader refused it"
        ) from None
