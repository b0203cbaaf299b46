"""The initial pose estimate: ``T_init`` over the C image tokens, a skip, and ``N_init``.

Paper, Sec. 3.1: ``f_i = E(I_i) + p_i`` (a learnable embedding per view index),
``g_i = T_init({f_1..f_C}) + f_i``, ``R_i^(0), t_i^(0) = N_init(g_i)`` with the rotation as a
quaternion.

**Translation parametrisation** (``init_translation``, a documented departure): by default the
translation output is an offset from ``e_z - R e_z``, the pose whose camera looks at the
canonical centre (0, 0, 1) from distance 1; ``"direct"`` is the paper's plain regression.

**Camera 0 is fixed, not predicted.** In the canonical frame camera 0 is ``R = I, t = 0`` by
definition, so a prediction for it could only be wrong; its token still takes part in the
attention (index embedding 0 marks it as the reference) but its output is replaced by the
identity. The same holds in the refiner, which never updates camera 0. Padded views get the
identity as well, so every output is finite.

Example:
    >>> init = PoseInitializer(in_dim=256, dim=128, layers=1, heads=4, ff_dim=256,
    ...                        mlp_hidden=128, mlp_layers=2, max_views=9)
    >>> R, t, q = init(torch.randn(2, 5, 256), torch.ones(2, 5, dtype=torch.bool))
    >>> tuple(R.shape), tuple(t.shape), tuple(q.shape)
    ((2, 5, 3, 3), (2, 5, 3), (2, 5, 4))
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..rotations import quaternion_to_matrix
from .layers import MLP, ViewTransformer


def free_cameras(mask: torch.Tensor) -> torch.Tensor:
    """``(B, C)`` bool: True where a camera's pose is free (real and not camera 0).

    Camera 0 is fixed by the canonical frame and padded cameras (``mask`` False) are absent,
    so neither is predicted, updated nor scored.

    >>> free_cameras(torch.tensor([[True, True, True, False]])).tolist()
    [[False, True, True, False]]
    """
    free = mask.clone()
    free[:, 0] = False
    return free


class PoseInitializer(nn.Module):
    """``T_init`` + skip + ``N_init``: global image vectors to initial poses.

    Args:
        in_dim: width of the encoder's global vector.
        dim: token width of ``T_init`` (the input is linearly projected when it differs).
        layers, heads, ff_dim: ``T_init`` (the paper: 8 heads, hidden 2048).
        mlp_hidden, mlp_layers: ``N_init`` (the paper: 3 hidden layers of 512, GELU).
        max_views: size of the index embedding (the largest C).
        translation: ``"look_at"`` (an offset from the look-at pose) or ``"direct"``.
    """

    def __init__(
        self,
        in_dim: int,
        dim: int,
        layers: int,
        heads: int,
        ff_dim: int,
        mlp_hidden: int,
        mlp_layers: int,
        max_views: int,
        translation: str = "look_at",
    ) -> None:
        super().__init__()
        if translation not in ("look_at", "direct"):
            raise ValueError(f"translation must be 'look_at' or 'direct', got {translation!r}")
        self.translation = translation
        self.proj = nn.Identity() if in_dim == dim else nn.Linear(in_dim, dim)
        self.index_embedding = nn.Parameter(torch.randn(max_views, dim) * 0.02)
        self.transformer = ViewTransformer(dim, layers, heads, ff_dim)
        self.head = MLP(dim, mlp_hidden, mlp_layers, 7)  # quaternion (4) + translation (3)
        self.max_views = max_views

    def forward(
        self, global_feats: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Initial canonical-frame poses.

        Args:
            global_feats: ``(B, C, in_dim)`` one vector per image.
            mask: ``(B, C)`` bool, True for real views; view 0 must be real.

        Returns:
            ``R (B, C, 3, 3)``, ``t (B, C, 3)`` (OpenCV world-to-camera, camera 0 = identity)
            and the unit quaternions ``q (B, C, 4)`` (w, x, y, z) that gave ``R``.
        """
        C = global_feats.shape[1]
        if C > self.max_views:
            raise ValueError(f"got C={C} views; this model takes at most {self.max_views}")
        f = self.proj(global_feats) + self.index_embedding[:C]
        g = self.transformer(f, mask)
        out = self.head(g)
        # offset by the identity quaternion: an untrained N_init starts near R = I (a small
        # departure that only changes the starting point of training)
        q = F.normalize(out[..., :4] + out.new_tensor([1.0, 0.0, 0.0, 0.0]), dim=-1, eps=1e-6)
        free = free_cameras(mask)
        identity_q = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=q.dtype, device=q.device)
        q = torch.where(free[..., None], q, identity_q)
        R = quaternion_to_matrix(q)
        t = out[..., 4:]
        if self.translation == "look_at":  # offset from "look at (0, 0, 1) from distance 1"
            e_z = torch.tensor([0.0, 0.0, 1.0], dtype=t.dtype, device=t.device)
            t = t + e_z - R[..., :, 2]
        t = torch.where(free[..., None], t, torch.zeros_like(t))
        return R, t, q
