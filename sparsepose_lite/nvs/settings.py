"""The novel-view fit's settings, :class:`FitSettings` (no torch: the command line reads its
defaults for ``--help``; the fit itself is :func:`sparsepose_lite.nvs.fit.fit_field`)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FitSettings"]


@dataclass(frozen=True)
class FitSettings:
    """The fit's settings (the defaults fit 9 views of 64 x 64 in 1-2 minutes on one core).

    Why these defaults (``docs/learnability.md``, section 22, held-out development sequences
    at C = 9): from the true cameras the fit was limited by pose refinement drifting them
    while the grid was still empty, not by the grid (1600 steps and a 64^3 last stage gave no
    more than 800 steps and 48^3). 800 steps give 20.1 dB (400: 19.5 dB). Holding the poses
    for the first quarter (``pose_warmup = 0.25``) gives 21.4 dB, but then cameras 10 degrees
    off are not pulled in at all, so the default does not hold them. ``pose_lr = 1e-3``
    drifts less than 3e-3 and pulls 5 degree errors in further on those sequences; at 800
    steps it halves 5-10 degree errors on a synthetic scene.

    Attributes:
        steps: optimisation steps (at most).
        seconds: a time budget; the fit stops after it (``None``: none).
        rays: rays per step.
        samples: samples per ray.
        resolutions: grid sides, grown at evenly spaced steps (coarse to fine).
        bound: half the side of the field's cube (world units; the world's objects have a
            bounding radius of about 0.62).
        lr: the grid's Adam learning rate.
        pose_lr: the poses' (decayed to a tenth); 0 turns pose refinement off.
        pose_warmup: the share of the steps at the start during which the poses are held
            (the grid alone is fit); they move from then on. A hold keeps good cameras from
            drifting (0.25 for fits from accurate cameras) but lets the grid commit to
            cameras 10 degrees off, which then are not pulled in.
        mask_weight: weight of the opacity-against-mask error.
        tv_weight: weight of the density's total variation.
        seed: the ray draws and jitter.
    """

    steps: int = 800
    seconds: float | None = None
    rays: int = 2048
    samples: int = 48
    resolutions: tuple[int, ...] = (16, 24, 32, 48)
    bound: float = 0.8
    lr: float = 0.1
    pose_lr: float = 1e-3
    pose_warmup: float = 0.0
    mask_weight: float = 0.5
    tv_weight: float = 1e-3
    seed: int = 0
