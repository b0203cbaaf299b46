"""A vectorized ray caster for scenes of analytic primitives: RGB, object mask and depth.

All rays of a batch of frames are cast together (in chunks of :data:`CHUNK` rays), with no
per-pixel Python: for each chunk, the surroundings are met by every ray (a plane and a sphere,
blended without masks, one ``grid_sample``), a slab test keeps the rays through the object's
bounding box, those meet every primitive in closed form (:mod:`.primitives`), and one more
``grid_sample`` textures the object's hits. Shading is Lambertian plus ambient under one
directional light. Float32, no autograd; CPU first, and on CUDA when ``K`` is there.

Speed (``benchmarks/bench_render.py``, one thread, this project's 2-core CPU): about 1,400
images per CPU-second at 64^2 and 340 at 128^2; 24 images/s at 512^2.

The ray of pixel ``(u, v)`` (OpenCV: pixel centres at integers) is ``x = o + s d`` with
``o = -R^T t`` and ``d = R^T K^{-1} (u, v, 1)``, so the ray parameter ``s`` *is* the
camera-frame depth ``z``. ``depth`` is the z of the first hit, object or surroundings;
with ``background="plain"`` or ``"random"`` nothing is behind the object and background
pixels get depth 0 (CO3D's "no depth" value).

>>> from sparsepose_lite.world import sample_scene, sample_orbit
>>> scene, orbit = sample_scene("mug", 0), sample_orbit(0, n_frames=4, image_size=32)
>>> out = render(scene, orbit.K, orbit.R, orbit.t, 32)
>>> out["rgb"].shape, out["mask"].dtype, out["depth"].shape
(torch.Size([4, 3, 32, 32]), torch.bool, torch.Size([4, 1, 32, 32]))
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from ..cameras import crop_resize_intrinsics
from .orbits import image_hw
from .primitives import intersect_rays
from .scene import Scene
from .surroundings import shade_background
from .textures import pick_level, sample_bank, texture_bank

__all__ = ["render", "CHUNK"]

CHUNK = 1 << 16  # rays per chunk: big enough for two threads, small enough for the cache


def _levels(scene: Scene, K: torch.Tensor, centers: torch.Tensor, ss: int) -> dict[str, int]:
    """Texture mip levels whose texels are about the size of a pixel."""
    f = float(K[:, 0, 0].mean()) * ss
    dist = float(centers.norm(dim=1).mean())
    px_per_unit = f / max(dist, 1e-3)
    obj = pick_level(px_per_unit / float(scene.materials.scale.mean()))
    surr = scene.surroundings
    ground = pick_level(px_per_unit / surr.ground_scale)
    backdrop = pick_level(2 * math.pi * f / len(surr.panel_layers))
    return {"object": obj, "ground": ground, "backdrop": backdrop, "screen": pick_level(f)}


def _shade_object(scene: Scene, hit, level: int) -> torch.Tensor:
    """Textured, Lambertian colour ``(H, 3)`` of object hits."""
    mat = scene.materials
    row = mat.table.index_select(0, hit.prim)  # (H, 6): layer, scale, tint (3), tint_mix
    off = mat.offset.view(-1, 2).index_select(0, hit.prim * mat.offset.shape[1] + hit.face)
    uv = (off + hit.uv * row[:, 1:2]).T
    tex = sample_bank(texture_bank(scene.split, level, uv.device), row[:, 0], uv[0], uv[1])
    lum = tex.mean(1, keepdim=True)
    mix = row[:, 5:6]
    albedo = tex * (1 - mix) + row[:, 2:5] * (0.5 + lum) * mix
    lambert = (hit.normal @ scene.light).clamp_min(0)[:, None]
    return albedo * (scene.ambient + (1 - scene.ambient) * lambert)


def _render_rays(scene: Scene, oT, dT, levels, screen=None):
    """Colour ``(N, 3)``, object mask ``(N,)`` and depth ``(N,)`` of rays ``oT, dT (3, N)``."""
    rgb, depth = shade_background(
        scene.surroundings, oT, dT, scene.light, scene.ambient, levels, screen
    )
    mask = torch.zeros(oT.shape[1], dtype=torch.bool, device=oT.device)
    # Cull: only rays through the object's bounding box meet the primitives (slab test).
    pr = scene.prims
    inv = 1.0 / dT
    t1 = (pr.lo[:, None] - oT) * inv
    t2 = (pr.hi[:, None] - oT) * inv
    tn, tf = torch.minimum(t1, t2), torch.maximum(t1, t2)
    t_near = torch.maximum(torch.maximum(tn[0], tn[1]), tn[2])
    t_far = torch.minimum(torch.minimum(tf[0], tf[1]), tf[2])
    cand = (torch.minimum(t_far - t_near, t_far) >= 0).nonzero()[:, 0]
    if cand.numel() == 0:
        return rgb, mask, depth
    hit = intersect_rays(pr, oT.index_select(1, cand), dT.index_select(1, cand))
    # The object stands on the ground inside the backdrop: nothing of the world occludes it.
    if hit.s.numel() == 0:
        return rgb, mask, depth
    idx = cand.index_select(0, hit.ray)
    rgb.index_copy_(0, idx, _shade_object(scene, hit, levels["object"]))
    mask.index_fill_(0, idx, True)
    depth.index_copy_(0, idx, hit.s)
    return rgb, mask, depth


def _chunks(n_frames: int, hw: int, chunk: int):
    """``(f0, f1, p0, p1)`` blocks of whole frames, or of pixel ranges of one frame."""
    if hw <= chunk:
        k = chunk // hw
        for f0 in range(0, n_frames, k):
            yield f0, min(f0 + k, n_frames), 0, hw
    else:
        for f in range(n_frames):
            for p0 in range(0, hw, chunk):
                yield f, f + 1, p0, min(p0 + chunk, hw)


def _check_cameras(K, R, t):
    K, R, t = torch.as_tensor(K), torch.as_tensor(R), torch.as_tensor(t)
    if K.ndim == 2:
        K, R, t = K[None], R[None], t[None]
    if K.ndim != 3 or K.shape[1:] != (3, 3):
        raise ValueError(f"render: K must have shape (F, 3, 3), got {tuple(K.shape)}")
    Fn = K.shape[0]
    if R.shape != (Fn, 3, 3):
        raise ValueError(f"render: R must have shape ({Fn}, 3, 3), got {tuple(R.shape)}")
    if t.shape != (Fn, 3):
        raise ValueError(f"render: t must have shape ({Fn}, 3), got {tuple(t.shape)}")
    for name, x in (("K", K), ("R", R), ("t", t)):
        if not torch.isfinite(x).all():
            raise ValueError(f"render: {name} has non-finite values")
    dev = K.device
    return K.float(), R.to(dev).float(), t.to(dev).float()


def render(
    scene: Scene,
    K: torch.Tensor,
    R: torch.Tensor,
    t: torch.Tensor,
    image_size,
    supersample: int = 1,
    frame_ids: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Render ``F`` views of a scene.

    Args:
        scene: from :func:`~sparsepose_lite.world.sample_scene`.
        K: ``(F, 3, 3)`` intrinsics in pixels for ``image_size``; R: ``(F, 3, 3)``; t: ``(F, 3)``
            OpenCV world-to-camera. A single camera ``(3, 3)``, ``(3, 3)``, ``(3,)`` is accepted.
            The output lives on ``K``'s device.
        image_size: ``int`` or ``(H, W)``.
        supersample: render at ``supersample`` times the resolution and box-filter down
            (anti-aliased edges; the mask is the majority of the sub-pixels and the depth the
            mean of the sub-pixels that agree with it).
        frame_ids: ``(F,)`` ids that seed the per-frame ``"random"`` backgrounds (default
            ``0 .. F-1``).

    Returns:
        ``{"rgb": (F, 3, H, W) float32 in [0, 1], "mask": (F, 1, H, W) bool (object only),
        "depth": (F, 1, H, W) float32 camera-frame z}``.
    """
    H, W = image_hw(image_size)
    ss = int(supersample)
    if ss < 1:
        raise ValueError(f"supersample must be >= 1, got {supersample}")
    K, R, t = _check_cameras(K, R, t)
    Fn, dev = K.shape[0], K.device
    if frame_ids is None:
        frame_ids = torch.arange(Fn)
    frame_ids = torch.as_tensor(frame_ids).cpu()
    if frame_ids.shape != (Fn,):
        raise ValueError(f"render: frame_ids must have shape ({Fn},), got {tuple(frame_ids.shape)}")
    if ss > 1:
        box = torch.tensor([0.0, 0.0, W, H], device=dev).expand(Fn, 4)
        K = crop_resize_intrinsics(K, box, (H * ss, W * ss))
    with torch.no_grad():
        rgb, mask, depth = _cast_frames(scene.to(dev), K, R, t, (H * ss, W * ss), frame_ids)
        if ss > 1:
            rgb, mask, depth = _box_filter(rgb, mask, depth, ss)
        return {"rgb": rgb.contiguous(), "mask": mask.contiguous(), "depth": depth.contiguous()}


def _cast_frames(scene: Scene, K, R, t, size: tuple[int, int], frame_ids: torch.Tensor):
    """Colour ``(F, 3, H, W)``, mask ``(F, 1, H, W)`` and depth ``(F, 1, H, W)`` of the rays
    through every pixel centre of ``F`` frames of ``size = (H, W)``, cast in chunks."""
    Hs, Ws = size
    Fn, dev = K.shape[0], K.device
    Rt = R.transpose(1, 2)
    M = Rt @ torch.linalg.inv(K)  # d = M @ (u, v, 1)
    centers = -(Rt @ t[:, :, None])[:, :, 0]
    levels = _levels(scene, K, centers, 1)
    HW = Hs * Ws
    vv, uu = torch.meshgrid(
        torch.arange(Hs, device=dev, dtype=torch.float32),
        torch.arange(Ws, device=dev, dtype=torch.float32),
        indexing="ij",
    )
    pixT = torch.stack([uu.reshape(-1), vv.reshape(-1), torch.ones(HW, device=dev)])
    rgb = torch.empty(Fn, 3, HW, device=dev)
    mask = torch.empty(Fn, 1, HW, dtype=torch.bool, device=dev)
    depth = torch.empty(Fn, 1, HW, device=dev)
    chunk = CHUNK if dev.type == "cpu" else 1 << 21
    for f0, f1, p0, p1 in _chunks(Fn, HW, chunk):
        nf, npx = f1 - f0, p1 - p0
        # (3 nf, 3) @ (3, npx): row (i, f) of the product is component i of frame f's rays.
        dT = (M[f0:f1].transpose(0, 1).reshape(3 * nf, 3) @ pixT[:, p0:p1]).view(3, -1)
        oT = centers[f0:f1].T[:, :, None].expand(3, nf, npx).reshape(3, nf * npx)
        screen = None
        if scene.background == "random":
            pix = (pixT[:2, p0:p1].T + 0.5) / torch.tensor([Ws, Hs], device=dev)
            frame = torch.arange(f0, f1, device=dev).repeat_interleave(npx)
            screen = (pix.repeat(nf, 1), frame, frame_ids)
        c_rgb, c_mask, c_depth = _render_rays(scene, oT, dT, levels, screen)
        rgb[f0:f1, :, p0:p1] = c_rgb.view(nf, npx, 3).transpose(1, 2)
        mask[f0:f1, 0, p0:p1] = c_mask.view(nf, npx)
        depth[f0:f1, 0, p0:p1] = c_depth.view(nf, npx)
    shape = (Fn, -1, Hs, Ws)
    return rgb.view(shape).clamp_(0, 1), mask.view(shape), depth.view(shape)


def _box_filter(rgb, mask, depth, ss: int):
    """``ss x ss`` sub-pixels to one: mean colour, majority mask, and the mean depth of the
    sub-pixels that agree with the mask."""
    rgb = F.avg_pool2d(rgb, ss)
    m = mask.float()
    frac = F.avg_pool2d(m, ss)
    d_obj = F.avg_pool2d(depth * m, ss) / frac.clamp_min(1e-6)
    d_bg = F.avg_pool2d(depth * (1 - m), ss) / (1 - frac).clamp_min(1e-6)
    mask = frac >= 0.5
    return rgb, mask, torch.where(mask, d_obj, d_bg)
