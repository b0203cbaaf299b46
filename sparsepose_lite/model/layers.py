"""Small building blocks shared by the initializer and the refiner: an MLP and a transformer.

Example:
    >>> mlp = MLP(16, hidden=32, layers=3, out=7)
    >>> tuple(mlp(torch.zeros(5, 16)).shape)
    (5, 7)
"""

from __future__ import annotations

import torch
from torch import nn


class MLP(nn.Sequential):
    """``layers`` hidden layers of width ``hidden`` with GELU, then a linear output layer.

    Args:
        d_in: input width.
        hidden: hidden width.
        layers: number of hidden layers (the paper's table: 3 for N_init and N_pose).
        out: output width.
    """

    def __init__(self, d_in: int, hidden: int, layers: int, out: int) -> None:
        mods: list[nn.Module] = []
        for i in range(layers):
            mods += [nn.Linear(d_in if i == 0 else hidden, hidden), nn.GELU()]
        mods.append(nn.Linear(hidden if layers else d_in, out))
        super().__init__(*mods)

    @property
    def last(self) -> nn.Linear:
        return self[-1]


class ViewTransformer(nn.Module):
    """Self-attention across the C views of each sequence, with a skip connection.

    ``y = T(x) + x`` (the paper's Eq. 2 and its refiner analogue); padded views are excluded
    from the attention keys, so they never change the output of a real view.

    Args:
        dim: token width.
        layers: transformer layers (pre-norm, GELU).
        heads: attention heads.
        ff_dim: hidden width of the feed-forward blocks.
    """

    def __init__(self, dim: int, layers: int, heads: int, ff_dim: int) -> None:
        super().__init__()
        layer = nn.TransformerEncoderLayer(
            dim, heads, ff_dim, dropout=0.0, activation="gelu", batch_first=True, norm_first=True
        )
        # enable_nested_tensor=False: the nested fast path would return zeros at padded views
        # in eval mode and different numerics than training mode.
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(dim)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``x (B, C, dim)``, ``mask (B, C)`` bool (True = real view) -> ``(B, C, dim)``."""
        if x.dim() != 3 or mask.shape != x.shape[:2]:
            raise ValueError(
                f"x (B, C, dim) and mask (B, C) expected, got {tuple(x.shape)} "
                f"and {tuple(mask.shape)}"
            )
        return self.norm(self.encoder(x, src_key_padding_mask=~mask)) + x
