"""Fourier positional encoding (NeRF's gamma), used by the refiner for points and poses.

``gamma(x) = [x, sin(2^0 pi x), cos(2^0 pi x), ..., sin(2^{L-1} pi x), cos(2^{L-1} pi x)]``
applied to every coordinate.

>>> import torch
>>> fourier_encode(torch.tensor([0.5]), n_freqs=2)
tensor([ 5.0000e-01,  1.0000e+00, -4.3711e-08, -8.7423e-08, -1.0000e+00])
"""

from __future__ import annotations

import math

import torch

from ._checks import as_tensor

__all__ = ["fourier_encode", "fourier_encoding_dim"]


def fourier_encoding_dim(in_dim: int, n_freqs: int, include_input: bool = True) -> int:
    """The output width of :func:`fourier_encode`: ``in_dim * (include_input + 2 * n_freqs)``."""
    return in_dim * (int(include_input) + 2 * n_freqs)


def fourier_encode(x: torch.Tensor, n_freqs: int, include_input: bool = True) -> torch.Tensor:
    """Encode each coordinate of ``x`` with sines and cosines of ``n_freqs`` octaves.

    Args:
        x: ``(..., D)``.
        n_freqs: number of frequencies ``L`` (``2^0 pi .. 2^{L-1} pi``).
        include_input: prepend ``x`` itself.

    Returns:
        ``(..., D * (include_input + 2 L))``, ordered ``[x, (sin, cos) of octave 0 for all D,
        (sin, cos) of octave 1, ...]``.
    """
    x = as_tensor(x, "x")
    if x.dim() == 0:
        raise ValueError("x: expected shape (..., D), got a scalar")
    if n_freqs < 0:
        raise ValueError(f"n_freqs must be >= 0, got {n_freqs}")
    freqs = math.pi * 2.0 ** torch.arange(n_freqs, dtype=x.dtype, device=x.device)
    xf = x[..., None, :] * freqs[:, None]  # (..., L, D)
    parts = torch.stack([torch.sin(xf), torch.cos(xf)], dim=-2)  # (..., L, 2, D)
    enc = parts.flatten(-3)
    return torch.cat([x, enc], dim=-1) if include_input else enc
