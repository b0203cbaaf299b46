"""Fitting a :class:`~.field.VoxelField` to C masked views, with BARF-style pose refinement,
and the similarity alignments that carry cameras between frames.

**The fit.** The targets are the views composited on white by their masks (CO3D's few-view
benchmarks' white background). Each step draws a batch of rays from all views and minimises
the colour error, plus the error of the rendered opacity against the mask (the masks are given
with the images) and a small total variation of the density. Every camera has a pose
correction ``(omega, delta)`` in its own frame, ``R' = exp(omega) R``, ``t' = exp(omega) t +
delta``, optimised jointly with the grid, as in BARF (Lin et al., ICCV 2021).

*Departure from BARF, coarse to fine.* BARF anneals the frequencies of its positional encoding
so that early pose gradients come from a smooth field. A grid has no encoding; its analogue is
the grid's resolution: the fit starts on a coarse grid (``resolutions[0]``) and grows it by
trilinear interpolation at evenly spaced steps, so the poses first align to a blurred scene.
The poses' learning rate decays to a tenth over the fit.

*Warm-up* (``pose_warmup``, off by default). The poses can be held for the first share of the
steps: while the grid is still empty the photometric gradient says little about the cameras,
and true cameras drift by about 1° then, most of it in the first 50 steps (1.3 dB on held-out
views at C = 9). A hold stops that, but lets the grid commit to cameras that are 10° off,
which are then not pulled in (``docs/learnability.md``, section 22).

**Frames** (:func:`align_similarity`). A method's cameras are in its own frame (a canonical
frame of an arbitrary scale, ``docs/conventions.md``). Before the fit they are put into the
truth's world by the similarity that takes their centres onto the true input centres (Umeyama,
:func:`sparsepose_lite.alignment.umeyama`), so the field's cube sits on the object. After it,
the refined input cameras are aligned to the true ones again, and the held-out true cameras are
carried through the inverse of that similarity into the field's frame to be rendered. This is
BARF's evaluation protocol without its test-time pose optimisation. Where a method's centres
all coincide (``identity``: BARF alone), no similarity is defined by them; the cameras are then
placed by the rigid motion that takes camera 0 onto the true camera 0, scaled so that its
distance to the origin is the true one: every camera starts at the true pose of input 0.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from ..alignment import umeyama
from ..cameras import camera_centers
from ..rotations import axis_angle_to_matrix
from .field import VoxelField, pixel_grid, unproject_pixels
from .settings import FitSettings

__all__ = [
    "FitSettings",
    "Similarity",
    "align_similarity",
    "fit_field",
    "render_views",
    "white_background",
]


@dataclass(frozen=True)
class Similarity:
    """``x -> s R x + t`` of world points, and what it does to cameras."""

    s: float
    R: torch.Tensor
    t: torch.Tensor

    def cameras(
        self, R_w2c: torch.Tensor, t_w2c: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The same cameras ``(C, 3, 3), (C, 3)`` in the transformed world (centres moved by the
        similarity, orientations rotated by ``R``)."""
        c = self.s * camera_centers(R_w2c, t_w2c) @ self.R.T + self.t
        R_new = R_w2c @ self.R.T
        return R_new, -(R_new @ c[..., None])[..., 0]

    def inverse(self) -> Similarity:
        Ri = self.R.T
        return Similarity(1.0 / self.s, Ri, -(Ri @ self.t) / self.s)


def align_similarity(
    R_src: torch.Tensor,
    t_src: torch.Tensor,
    R_dst: torch.Tensor,
    t_dst: torch.Tensor,
    axes: bool = True,
) -> Similarity:
    """The similarity taking cameras ``src`` onto ``dst`` (both ``(C, 3, 3), (C, 3)``): Umeyama on
    the centres; where the ``src`` centres coincide, camera 0 onto camera 0 (module docstring).

    >>> import torch
    >>> from sparsepose_lite.cameras import look_at
    >>> eye = torch.tensor([[2.0, 0, 0], [0, 2, 0], [0, 0, 2]])
    >>> R, t = look_at(eye, torch.zeros(3), up=torch.tensor([1.0, 1, 0]))
    >>> S = Similarity(0.5, torch.eye(3), torch.tensor([1.0, 0, 0]))
    >>> R2, t2 = S.cameras(R, t)
    >>> A = align_similarity(R2, t2, R, t)
    >>> R3, t3 = A.cameras(R2, t2)
    >>> torch.allclose(R3, R, atol=1e-5), torch.allclose(t3, t, atol=1e-5)
    (True, True)
    """
    c_src, c_dst = camera_centers(R_src, t_src), camera_centers(R_dst, t_dst)
    spread = (c_src - c_src.mean(0)).norm(dim=-1).max()
    if len(c_src) >= 2 and spread > 1e-6 * max(1.0, float(c_src.norm(dim=-1).max())):
        s, R, t = umeyama(c_src, c_dst)
        if float(s) > 0 and axes:
            # Refine on the centres and the points one scene radius along each camera's axes,
            # so that the cameras' orientations count as well as their positions.
            r_src = float((c_src - c_src.mean(0)).norm(dim=-1).mean())
            r_dst = r_src * float(s)
            p_src = torch.cat([c_src, (c_src[:, None] + r_src * R_src).reshape(-1, 3)])
            p_dst = torch.cat([c_dst, (c_dst[:, None] + r_dst * R_dst).reshape(-1, 3)])
            s, R, t = umeyama(p_src, p_dst)
        if float(s) > 0:
            return Similarity(float(s), R, t)
    R = R_dst[0].T @ R_src[0]
    s = float(c_dst[0].norm() / c_src[0].norm().clamp_min(1e-9))
    return Similarity(s, R, c_dst[0] - s * (R @ c_src[0]))


def white_background(images: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """``images (..., 3, H, W)`` composited on white by ``masks (..., 1, H, W)``."""
    return images * masks + (1.0 - masks)


def _corrected(R, t, omega, delta):
    dR = axis_angle_to_matrix(omega)
    return dR @ R, (dR @ t[..., None])[..., 0] + delta


def _fit_losses(
    field: VoxelField,
    o: torch.Tensor,
    d: torch.Tensor,
    target: torch.Tensor,
    mask: torch.Tensor,
    st: FitSettings,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The colour MSE of rays ``o``, ``d`` (``(N, 3)``) against ``target`` (``(N, 3)``), and
    the loss to minimise: plus the mask MSE against ``mask`` (``(N,)``) and total variation."""
    rgb, alpha = field.render_rays(o, d, jitter=True)
    loss = ((rgb - target) ** 2).mean()
    total = loss + st.mask_weight * ((alpha - mask) ** 2).mean()
    return loss, total + st.tv_weight * field.total_variation()


def fit_field(
    images: torch.Tensor,
    masks: torch.Tensor,
    K: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    settings: FitSettings | None = None,
    refine: Sequence[bool] | bool = True,
    should_stop=None,
) -> tuple[VoxelField, torch.Tensor, torch.Tensor, dict]:
    """Fit a field to C views, refining their poses (module docstring).

    Args:
        images: ``(C, 3, H, W)`` in [0, 1] (composited on white inside).
        masks: ``(C, 1, H, W)`` in [0, 1].
        K, R, t: ``(C, 3, 3)``, ``(C, 3, 3)``, ``(C, 3)`` starting cameras in the field's world.
        settings: :class:`FitSettings`.
        refine: refine the poses (all, or per camera).
        should_stop: optional callable; a true answer ends the fit early.

    Returns:
        The field, the refined ``R (C, 3, 3)`` and ``t (C, 3)``, and ``info`` (``steps``,
        ``seconds``, ``loss``: the last step's colour MSE).
    """
    C, _, H, W = images.shape
    st = settings or FitSettings()
    gen = torch.Generator().manual_seed(st.seed)
    torch.manual_seed(st.seed)
    target = white_background(images, masks).permute(0, 2, 3, 1).reshape(C, -1, 3).float()
    mask = masks.reshape(C, -1).float()
    K, R, t = K.float(), R.float(), t.float()
    field = VoxelField(st.resolutions[0], st.bound, st.samples)
    omega = torch.zeros(C, 3, requires_grad=True)
    delta = torch.zeros(C, 3, requires_grad=True)
    free = torch.as_tensor(refine, dtype=torch.float32).expand(C).clone()[:, None]
    free[0] = 0.0  # camera 0 holds the gauge (the final alignment takes out the rest)
    uv = pixel_grid(H, W, dtype=K.dtype)  # (H * W, 2): (u, v) of each pixel
    switch = [round(st.steps * k / len(st.resolutions)) for k in range(1, len(st.resolutions))]

    def optimiser():
        groups = [{"params": [field.density, field.colour], "lr": st.lr}]
        if st.pose_lr > 0:
            groups.append({"params": [omega, delta], "lr": st.pose_lr})
        return torch.optim.Adam(groups)

    opt = optimiser()
    started, step, loss = time.perf_counter(), 0, torch.tensor(float("nan"))
    for step in range(st.steps):
        if step in switch:
            field.upsample(st.resolutions[switch.index(step) + 1])
            opt = optimiser()
        if st.pose_lr > 0:
            held = step < st.pose_warmup * st.steps
            opt.param_groups[-1]["lr"] = 0.0 if held else st.pose_lr * 0.1 ** (step / st.steps)
        cam = torch.randint(0, C, (st.rays,), generator=gen)
        px = torch.randint(0, H * W, (st.rays,), generator=gen)
        Rc, tc = _corrected(R[cam], t[cam], omega[cam] * free[cam], delta[cam] * free[cam])
        o, d = unproject_pixels(K[cam], Rc, tc, uv[px, None])  # (N, 1, 3) each
        o, d = o[:, 0], d[:, 0]
        loss, total = _fit_losses(field, o, d, target[cam, px], mask[cam, px], st)
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        if (st.seconds is not None and time.perf_counter() - started > st.seconds) or (
            should_stop is not None and should_stop()
        ):
            break
    with torch.no_grad():
        R_fit, t_fit = _corrected(R, t, omega * free, delta * free)
    info = {
        "steps": step + 1,
        "seconds": time.perf_counter() - started,
        "loss": float(loss.detach()),
    }
    return field, R_fit.detach(), t_fit.detach(), info


def render_views(field: VoxelField, K, R, t, hw) -> torch.Tensor:
    """``(V, 3, H, W)`` renders of V cameras, clamped to [0, 1]."""
    with torch.no_grad():
        return torch.stack(
            [
                field.render_image(K[i].float(), R[i].float(), t[i].float(), hw)[0]
                for i in range(len(K))
            ]
        ).clamp(0, 1)
