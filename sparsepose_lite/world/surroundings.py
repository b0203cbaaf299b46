"""World-fixed surroundings: a photo-textured ground plane and a distant panoramic backdrop.

As in a CO3D capture, the room turns in the image as the camera orbits, which tells a pose
model (and COLMAP) how far the camera moved. Both are fixed in the world for a whole sequence
and drawn anew per sequence:

* the **ground** is the plane ``z = ground_z`` (the object stands on it), textured by one
  photograph or pattern stretched over several world units (mirrored beyond, never tiled
  small), with a soft contact shadow under the object;
* the **backdrop** is the inside of a sphere of radius ``radius`` about the origin, its wall
  split by azimuth into 3-5 panels, each a different photograph (the walls of a room), with a
  sky-coloured ceiling above the photographs.

``background="plain"`` (one colour per sequence) and ``"random"`` (a different photo crop in
every frame, fixed to the screen) remove that cue; they exist for ablations. Their depth is 0.

>>> surr = sample_surroundings(np.random.default_rng(0), "train", ground_z=-0.4)
>>> surr.radius > 5.0
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from .textures import n_layers, sample_bank, texture_bank

__all__ = ["BACKGROUNDS", "Surroundings", "sample_surroundings", "shade_background"]

BACKGROUNDS = ("world", "plain", "random")


@dataclass
class Surroundings:
    """Parameters of a sequence's surroundings (plain Python / numpy, device-free).

    Attributes:
        background: ``"world"``, ``"plain"`` or ``"random"``.
        split: texture split, ``"train"`` or ``"test"``.
        ground_z: height of the ground plane (world +z up).
        ground_layer, ground_offset (2,), ground_scale, ground_angle: the ground texture: tile
            coordinates ``= rot(angle) @ (x, y) * scale + offset``.
        radius: backdrop sphere radius; panel_layers: one layer per panel; panel_phase: azimuth
            offset in turns; band: ``(lo, hi)`` of ``z / radius`` covered by the photographs.
        sky: ``(3,)`` ceiling colour; backdrop_gain: brightness of the (unlit) backdrop.
        shadow_center (2,), shadow_sigma, shadow_strength: the contact shadow.
        plain_color: ``(3,)`` colour of the plain background.
        seed: seed of the per-frame random backgrounds.
    """

    background: str
    split: str
    ground_z: float
    ground_layer: int
    ground_offset: np.ndarray
    ground_scale: float
    ground_angle: float
    radius: float
    panel_layers: np.ndarray
    panel_phase: float
    band: tuple[float, float]
    sky: np.ndarray
    backdrop_gain: float
    shadow_center: np.ndarray
    shadow_sigma: float
    shadow_strength: float
    plain_color: np.ndarray
    seed: int


def sample_surroundings(
    rng: np.random.Generator,
    split: str,
    ground_z: float,
    background: str = "world",
    footprint: float = 0.4,
    light_dir: np.ndarray | None = None,
    exclude=(),
) -> Surroundings:
    """Draw the surroundings of one sequence.

    Args:
        rng: numpy generator (the scene's).
        split: texture split.
        ground_z: height of the object's lowest point.
        background: one of :data:`BACKGROUNDS`.
        footprint: rough radius of the object's footprint (sets the shadow's size).
        light_dir: ``(3,)`` unit direction towards the light (offsets the shadow).
        exclude: texture layers the object uses (the ground avoids them).
    """
    if background not in BACKGROUNDS:
        raise ValueError(f"unknown background {background!r}; expected one of {BACKGROUNDS}")
    L = n_layers(split)
    free = [i for i in range(L) if i not in set(exclude)] or list(range(L))
    ground_layer = int(rng.choice(free))
    others = [i for i in range(L) if i != ground_layer]
    n_panels = int(rng.integers(3, 6))
    panels = rng.choice(others, size=n_panels, replace=len(others) < n_panels)
    light = np.array([0.3, 0.2, 1.0]) if light_dir is None else np.asarray(light_dir)
    shadow = -light[:2] / max(light[2], 0.3) * 0.15 * footprint
    return Surroundings(
        background=background,
        split=split,
        ground_z=float(ground_z),
        ground_layer=ground_layer,
        ground_offset=rng.uniform(0, 1, 2),
        ground_scale=float(rng.uniform(0.12, 0.3)),
        ground_angle=float(rng.uniform(0, 2 * np.pi)),
        radius=float(rng.uniform(6.0, 10.0)),
        panel_layers=np.asarray(panels, np.int64),
        panel_phase=float(rng.uniform()),
        band=(float(rng.uniform(-0.25, -0.1)), float(rng.uniform(0.45, 0.7))),
        sky=rng.uniform(0.55, 0.95, 3),
        backdrop_gain=float(rng.uniform(0.75, 1.0)),
        shadow_center=shadow,
        shadow_sigma=float(footprint * rng.uniform(0.9, 1.3)),
        shadow_strength=float(rng.uniform(0.35, 0.55)),
        plain_color=rng.uniform(0.2, 0.8) * np.ones(3) + rng.uniform(-0.1, 0.1, 3),
        seed=int(rng.integers(2**31)),
    )


def _random_backgrounds(surr: Surroundings, frame_ids: torch.Tensor, device, dtype):
    """Per-frame screen-space photo crops: layer ``(F,)``, offset ``(F, 2)``, scale ``(F,)``."""
    rows = [np.random.default_rng([surr.seed, int(f)]) for f in frame_ids.tolist()]
    layer = torch.tensor([int(r.integers(n_layers(surr.split))) for r in rows], device=device)
    par = torch.tensor(np.array([r.uniform(0, 1, 3) for r in rows]), dtype=dtype, device=device)
    return layer, par[:, :2] * 0.5, 0.4 + 0.6 * par[:, 2]


def shade_background(
    surr: Surroundings,
    oT: torch.Tensor,
    dT: torch.Tensor,
    light: torch.Tensor,
    ambient: float,
    levels: dict[str, int],
    screen=None,
):
    """Colour and depth of the surroundings along ``N`` rays (stored ray-minor).

    Args:
        surr: the surroundings.
        oT, dT: ``(3, N)`` ray origins and directions (``s`` = camera z along ``d``).
        light: ``(3,)`` unit direction towards the light; ambient: ambient term.
        levels: texture levels ``{"ground": S, "backdrop": S, "screen": S}``.
        screen: for ``"random"`` only: ``(pix (N, 2), frame (N,), frame_ids (F,))``, the
            pixel coordinates over the image size, each ray's frame in the batch, frame ids.

    Returns:
        ``rgb (N, 3)`` and ``depth (N,)`` (0 for plain and random backgrounds).
    """
    N, dev, dt = oT.shape[1], oT.device, oT.dtype
    if surr.background == "plain":
        col = torch.tensor(surr.plain_color, dtype=dt, device=dev)
        return col.expand(N, 3).clone(), torch.zeros(N, dtype=dt, device=dev)
    if surr.background == "random":
        pix, frame, frame_ids = screen
        layer, off, scale = _random_backgrounds(surr, frame_ids, dev, dt)
        uv = pix * scale[frame, None] + off[frame]
        atlas = texture_bank(surr.split, levels["screen"], dev)
        uv = uv.T.contiguous()
        return (
            sample_bank(atlas, layer[frame], uv[0], uv[1]),
            torch.zeros(N, dtype=dt, device=dev),
        )

    # Ground plane z = ground_z (the camera is above it) and the backdrop sphere (from inside).
    # Float arithmetic only (no masks): both are computed for every ray, then blended with
    # g = 1 where the ground is nearer, and textured by one grid_sample.
    ox, oy, oz = oT
    dx, dy, dz = dT
    s_g = (surr.ground_z - oz) / dz.clamp_max(-1e-12)  # > 0; huge for rays going up
    a = dx * dx + dy * dy + dz * dz
    hb = ox * dx + oy * dy + oz * dz
    c = ox * ox + oy * oy + oz * oz - surr.radius**2
    s_b = (hb * hb - a * c).clamp_min_(0).sqrt_().sub_(hb).div_(a)
    g = (s_b - s_g).mul_(1e30).clamp_(0, 1)
    s = torch.minimum(s_g, s_b)
    x, y, z = ox + s * dx, oy + s * dy, oz + s * dz

    ca, sa = math.cos(surr.ground_angle), math.sin(surr.ground_angle)
    k, (u0, v0) = surr.ground_scale, surr.ground_offset
    u_g, v_g = (x * ca - y * sa) * k + u0, (x * sa + y * ca) * k + v0
    n_p = len(surr.panel_layers)
    az = (torch.atan2(y, x) * (0.5 / math.pi) + (0.5 + surr.panel_phase)) * n_p
    az_floor = az.floor()
    panel = az_floor - n_p * torch.floor((az_floor + 0.5) * (1.0 / n_p))  # mod n_p
    panel_layer = surr_layer_table(surr, dev, dt).index_select(0, panel.long().clamp_(0, n_p - 1))
    lo, hi = surr.band
    v = (z * (1.0 / surr.radius) - lo) * (1.0 / (hi - lo))  # 0 at the photos' bottom
    u_b, v_b = az - az_floor, (1.0 - v).clamp_(0, 1)
    layer = panel_layer + (surr.ground_layer - panel_layer) * g
    level = max(levels["ground"], levels["backdrop"])
    alb = sample_bank(
        texture_bank(surr.split, level, dev), layer, u_b + (u_g - u_b) * g, v_b + (v_g - v_b) * g
    )

    cx, cy = surr.shadow_center
    x0, y0 = x - cx, y - cy
    r2 = x0 * x0 + y0 * y0
    lit = ambient + (1.0 - ambient) * max(float(light[2]), 0.0)
    shade_g = lit * (1.0 - surr.shadow_strength * torch.exp(r2 * (-1.0 / surr.shadow_sigma**2)))
    gain = surr.backdrop_gain + (shade_g - surr.backdrop_gain) * g
    w = ((v - 1.0) * (1 / 0.08)).clamp_(0, 1).mul_(1 - g)  # photos fade into the ceiling
    sky = torch.tensor(surr.sky, dtype=dt, device=dev)
    rgb = alb * (gain * (1 - w))[:, None] + sky * w[:, None]
    return rgb, s


def surr_layer_table(surr: Surroundings, device, dtype) -> torch.Tensor:
    """The backdrop panels' layer indices as a float tensor ``(n_panels,)``."""
    return torch.as_tensor(surr.panel_layers, device=device).to(dtype)
