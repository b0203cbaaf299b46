"""Analytic primitives and their closed-form ray intersection, batched over rays and primitives.

An object of the synthetic world is a union of a few closed solids, each one of two families:

* **quadrics**: ellipsoids (spheres included) and capped *frusta* (cylinders and cones with flat
  caps), described in one local frame where the surface is
  ``x'^2 + y'^2 + e z'^2 = (m + k z')^2`` clipped to ``|z'| <= 1`` (ellipsoid: ``e = 1, m = 1,
  k = 0``; frustum: ``e = 0``, radius ``m + k z'``), with flat caps at ``z' = +-1``;
* **boxes**: oriented boxes, the cube ``[-1, 1]^3`` in their local frame (slab test).

Every primitive has an affine world-to-local map ``x' = A (x - c)``. A ray ``x = o + s d`` maps
to ``o' + s d'`` with the same ``s``, so intersections are found in local frames, for all rays
and all primitives at once, by two small matrix products and ~50 elementwise operations.
The union's visible surface is the first hit over all primitives (the camera is outside them).

Parts are first described in plain numpy (:class:`Part`, built by :func:`sphere`,
:func:`ellipsoid`, :func:`cylinder`, :func:`cone`, :func:`box`, :func:`capsule`,
:func:`wheel`; :func:`group` gives several one material), then
compiled into tensors (:class:`PrimitiveSet`) for the renderer.

>>> parts = [sphere([0, 0, 0.5], 0.5), box([0, 0, -0.2], [0.4, 0.4, 0.2])]
>>> prims = compile_parts(parts)
>>> o, d = torch.tensor([[0.0, 0.0, 3.0]]), torch.tensor([[0.0, 0.0, -1.0]])
>>> hit = intersect(prims, o, d)
>>> hit.s  # the ray from z = 3 straight down meets the sphere's top at z = 1
tensor([2.])
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

__all__ = [
    "Part",
    "sphere",
    "ellipsoid",
    "cylinder",
    "cone",
    "box",
    "capsule",
    "wheel",
    "group",
    "rotation_about",
    "PrimitiveSet",
    "compile_parts",
    "Hit",
    "intersect",
    "intersect_rays",
    "N_FACES",
    "MAX_PARTS",
]

N_FACES = 6  # texture parts per primitive: quadric side/top/bottom use 0..2, box faces 0..5
_EPS = 1e-5  # hits closer than this along the ray are ignored
MAX_PARTS = 12  # parts of one object at most: the renderer's speed budget


# ----------------------------------------------------------------------------- parts (numpy)


@dataclass(frozen=True)
class Part:
    """One solid of an object, in the object frame (world +z up).

    Attributes:
        kind: ``"ellipsoid"``, ``"frustum"`` or ``"box"``.
        center: ``(3,)`` centre.
        axes: ``(3, 3)`` orthonormal matrix whose columns are the local x, y, z axes.
        size: ``(3,)``: ellipsoid radii; box half-sizes; frustum ``(r_bottom, r_top, half_height)``
            (bottom at local ``z' = -1``).
        group: parts with the same group ``>= 0`` share a material (e.g. the four legs of a
            chair); ``-1``: a material of its own.
    """

    kind: str
    center: np.ndarray
    axes: np.ndarray
    size: np.ndarray
    group: int = -1

    def moved(self, offset=(0.0, 0.0, 0.0), scale: float = 1.0) -> Part:
        """The part scaled about the origin by ``scale``, then translated by ``offset``."""
        return Part(
            self.kind,
            self.center * scale + np.asarray(offset, float),
            self.axes,
            self.size * scale,
            self.group,
        )

    def in_group(self, group: int) -> Part:
        """The same part in material group ``group``."""
        return Part(self.kind, self.center, self.axes, self.size, group)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact axis-aligned bounding box ``(lo (3,), hi (3,))``."""
        if self.kind == "frustum":
            w = self.axes[:, 2]
            ends = [self.center - w * self.size[2], self.center + w * self.size[2]]
            radial = np.sqrt(np.clip(1.0 - w**2, 0.0, None))  # disk extent along each world axis
            lo = np.minimum(ends[0] - radial * self.size[0], ends[1] - radial * self.size[1])
            hi = np.maximum(ends[0] + radial * self.size[0], ends[1] + radial * self.size[1])
            return lo, hi
        if self.kind == "ellipsoid":
            ext = np.sqrt(((self.axes * self.size[None, :]) ** 2).sum(1))
        else:  # box
            ext = (np.abs(self.axes) * self.size[None, :]).sum(1)
        return self.center - ext, self.center + ext

    def bounding_radius(self) -> float:
        """Radius of a sphere about the object origin that contains the part."""
        if self.kind == "frustum":
            w = self.axes[:, 2] * self.size[2]
            r = max(self.size[0], self.size[1])
            return float(max(np.linalg.norm(self.center - w), np.linalg.norm(self.center + w)) + r)
        r = float(self.size.max()) if self.kind == "ellipsoid" else float(np.linalg.norm(self.size))
        return float(np.linalg.norm(self.center)) + r


def rotation_about(axis, angle: float) -> np.ndarray:
    """``(3, 3)`` rotation by ``angle`` radians about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _frame_from_axis(w: np.ndarray) -> np.ndarray:
    """Orthonormal ``(3, 3)`` with third column ``w`` (a unit vector)."""
    helper = np.array([1.0, 0, 0]) if abs(w[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(helper, w)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(w, u), w], axis=1)


def ellipsoid(center, radii, axes=None) -> Part:
    """Ellipsoid with semi-axes ``radii (3,)`` along the columns of ``axes`` (default: world)."""
    axes = np.eye(3) if axes is None else np.asarray(axes, float)
    return Part("ellipsoid", np.asarray(center, float), axes, np.asarray(radii, float))


def sphere(center, radius: float) -> Part:
    """Sphere of ``radius`` at ``center``."""
    return ellipsoid(center, [radius] * 3)


def cone(p0, p1, r0: float, r1: float) -> Part:
    """Capped frustum from ``p0`` (radius ``r0``) to ``p1`` (radius ``r1``); a cone if one is ~0."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    h = float(np.linalg.norm(axis))
    if h < 1e-9:
        raise ValueError(f"cone/cylinder needs two distinct end points, got {p0} and {p1}")
    r0, r1 = max(float(r0), 1e-3), max(float(r1), 1e-3)
    return Part("frustum", (p0 + p1) / 2, _frame_from_axis(axis / h), np.array([r0, r1, h / 2]))


def cylinder(p0, p1, radius: float) -> Part:
    """Capped cylinder of ``radius`` from ``p0`` to ``p1``."""
    return cone(p0, p1, radius, radius)


def box(center, half_sizes, axes=None) -> Part:
    """Oriented box with ``half_sizes (3,)`` along the columns of ``axes`` (default: world)."""
    axes = np.eye(3) if axes is None else np.asarray(axes, float)
    return Part("box", np.asarray(center, float), axes, np.asarray(half_sizes, float))


def capsule(p0, p1, radius: float) -> list[Part]:
    """A cylinder with spherical ends (three parts)."""
    return [cylinder(p0, p1, radius), sphere(p0, radius), sphere(p1, radius)]


def wheel(x: float, y: float, radius: float, width: float) -> Part:
    """A wheel centred at ``(x, y)``: a cylinder along world y touching the ground ``z = 0``."""
    return cylinder([x, y - width / 2, radius], [x, y + width / 2, radius], radius)


def group(index: int, *parts: Part | list[Part]) -> list[Part]:
    """``parts`` (Parts or lists of Parts) flattened into one list, all in material group
    ``index`` (they share a material, like the four legs of a chair)."""
    out = []
    for p in parts:
        out.extend(x.in_group(index) for x in (p if isinstance(p, list) else [p]))
    return out


# ----------------------------------------------------------------------------- compiled tensors

# Per-primitive table columns (one row per primitive, quadrics first): the world-to-local map,
# the centre, the quadric's shape terms, texture lengths, and a box flag.
_A, _C, _Q, _MK, _M2, _RT2, _RB2, _UVL, _HALF, _ISBOX = (
    slice(0, 9),
    slice(9, 12),
    12,
    13,
    14,
    15,
    16,
    slice(17, 19),
    slice(19, 22),
    22,
)
_N_COLS = 23


@dataclass
class PrimitiveSet:
    """Tensors of an object's ``P`` primitives, quadrics first then boxes (global index order).

    Attributes:
        table: ``(P, 23)`` one row per primitive: world-to-local map ``A`` (9, row-major),
            centre ``c`` (3), quadric terms ``q = e - k^2``, ``m k``, ``m^2``, top- and
            bottom-cap radius^2 (``-1``: none), side texture lengths (around, along) in world
            units, box half-sizes (3), and 1 for a box.
        n_quadrics: how many rows are quadrics (the rest are boxes).
        lo, hi: ``(3,)`` the object's axis-aligned bounding box (the renderer's ray culling).
    """

    table: torch.Tensor
    n_quadrics: int
    lo: torch.Tensor
    hi: torch.Tensor

    @property
    def n_boxes(self) -> int:
        return self.table.shape[0] - self.n_quadrics

    def __len__(self) -> int:
        return self.table.shape[0]

    @property
    def A(self) -> torch.Tensor:
        """``(P, 3, 3)`` world-to-local maps."""
        return self.table[:, _A].reshape(-1, 3, 3)

    @property
    def c(self) -> torch.Tensor:
        """``(P, 3)`` centres."""
        return self.table[:, _C]

    def to(self, device) -> PrimitiveSet:
        return PrimitiveSet(
            self.table.to(device), self.n_quadrics, self.lo.to(device), self.hi.to(device)
        )


def compile_parts(parts: list[Part], dtype=torch.float32) -> PrimitiveSet:
    """Turn :class:`Part` s into a :class:`PrimitiveSet` (quadrics first, then boxes).

    The global index of a part (used by materials) is its rank among quadrics, or
    ``n_quadrics +`` its rank among boxes, each in the order given.
    """
    if not parts:
        raise ValueError("compile_parts: an object needs at least one part")
    unknown = {p.kind for p in parts} - {"ellipsoid", "frustum", "box"}
    if unknown:
        raise ValueError(f"compile_parts: unknown part kinds {sorted(unknown)}")
    quad = [p for p in parts if p.kind != "box"]
    boxes = [p for p in parts if p.kind == "box"]
    rows = []
    for p in quad + boxes:
        row = np.zeros(_N_COLS)
        if p.kind == "ellipsoid":
            A = np.diag(1.0 / p.size) @ p.axes.T
            row[_Q], row[_M2], row[_RT2], row[_RB2] = 1.0, 1.0, -1.0, -1.0
            row[_UVL] = [math.pi * (p.size[0] + p.size[1]), p.size[2]]
        elif p.kind == "frustum":
            r0, r1, hh = p.size
            A = np.diag([1.0, 1.0, 1.0 / hh]) @ p.axes.T  # x', y' in world units, z' in [-1, 1]
            m, k = (r0 + r1) / 2, (r1 - r0) / 2
            row[_Q], row[_MK], row[_M2], row[_RT2], row[_RB2] = -k * k, m * k, m * m, r1**2, r0**2
            row[_UVL] = [2 * math.pi * m, hh]
        else:
            A = np.diag(1.0 / p.size) @ p.axes.T
            row[_HALF], row[_ISBOX] = p.size, 1.0
        row[_A], row[_C] = A.reshape(-1), p.center
        rows.append(row)
    lo = np.min([p.aabb()[0] for p in parts], axis=0) - 1e-4
    hi = np.max([p.aabb()[1] for p in parts], axis=0) + 1e-4
    return PrimitiveSet(
        torch.tensor(np.array(rows), dtype=dtype),
        len(quad),
        torch.tensor(lo, dtype=dtype),
        torch.tensor(hi, dtype=dtype),
    )


# ----------------------------------------------------------------------------- intersection
#
# A note on speed: on the CPU, torch.where, boolean indexing, nonzero and min-with-indices
# cost 5-30x a multiply per element. The hot loop over (primitives x rays) therefore uses
# float arithmetic only: an invalid candidate gets a penalty times BIG added to its distance,
# `amin` picks the first hit, and the winner's index is read off a float indicator.

BIG = 1e30
FAR = 1e10  # a candidate farther than this is a miss


@dataclass
class Hit:
    """First hits of rays with an object.

    Attributes:
        s: ``(M,)`` ray parameter of the hit (``x = o + s d``; ``inf`` where missed).
        prim: ``(M,)`` global primitive index.
        face: ``(M,)`` texture part: quadric side 0 / top cap 1 / bottom cap 2; box faces 0..5.
        uv: ``(M, 2)`` surface texture coordinates in world units.
        normal: ``(M, 3)`` unit outward normal in the world (object) frame.
        ray: ``(M,)`` index of each hit among the rays cast (:func:`intersect_rays` returns
            hits only).
    """

    s: torch.Tensor
    prim: torch.Tensor
    face: torch.Tensor
    uv: torch.Tensor
    normal: torch.Tensor
    ray: torch.Tensor


def _to_local(table: torch.Tensor, oT: torch.Tensor, dT: torch.Tensor):
    """Rays in every primitive's frame, ``o', d'`` as ``(3, P, M)``.

    Rays are stored ray-minor (``(3, M)``), so every component of every primitive is a
    contiguous ``(P, M)`` block: elementwise ops on contiguous memory are ~4x faster here than
    on the strided columns of an ``(M, 3, P)`` layout.
    """
    A = table[:, _A].reshape(-1, 3, 3)
    P = A.shape[0]
    W = A.permute(1, 0, 2).reshape(3 * P, 3)  # row (i, p) holds row i of A_p
    bias = -(A @ table[:, _C, None])[:, :, 0].T.reshape(3 * P, 1)
    return torch.addmm(bias, W, oT).view(3, P, -1), (W @ dT).view(3, P, -1)


def _valid(s: torch.Tensor, bad: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """``s`` where ``bad == 0``; elsewhere at least ``1e15 > FAR`` (never nan or -inf).

    ``min(bad * 1e30, 1) * 1e30`` is a step: ``1e30`` for ``bad > 1e-30``, and still above
    ``1e15`` for the smallest positive float32 ``bad`` (a denormal ~1e-45).
    """
    return torch.add(s, bad.mul_(BIG).clamp_max_(1.0).mul_(BIG), out=out).nan_to_num_(BIG, BIG, BIG)


def _quadric_candidates(tab: torch.Tensor, oT, dT, out: torch.Tensor) -> None:
    """Writes the 4 candidate distances (near root, far root, top cap, bottom cap) of each
    quadric into ``out (4, P, M)``."""
    (ox, oy, oz), (dx, dy, dz) = _to_local(tab, oT, dT)
    q, mk, m2, rt2, rb2 = (tab[:, i, None] for i in (_Q, _MK, _M2, _RT2, _RB2))  # (P, 1)
    a = dx * dx + dy * dy + q * dz * dz
    qz = q * oz - mk
    hb = ox * dx + oy * dy + qz * dz
    c = ox * ox + oy * oy + (qz - mk) * oz - m2
    disc = hb * hb - a * c
    sq = disc.clamp_min(0).sqrt_()
    no_root = disc.neg_().clamp_min_(0)
    inv_a = a.reciprocal_()
    for k, sgn in enumerate((-1.0, 1.0)):  # both roots: on a cone the first one can lie on
        s = (sq * sgn - hb).mul_(inv_a)  # the phantom nappe beyond the apex
        z = oz + s * dz
        _valid(s, no_root + (_EPS - s).clamp_min_(0) + z.abs_().sub_(1).clamp_min_(0), out[k])
    inv_dz = dz.reciprocal()
    for k, zc, r2 in ((2, 1.0, rt2), (3, -1.0, rb2)):  # flat caps at z' = +-1
        s = (zc - oz).mul_(inv_dz)
        x, y = ox + s * dx, oy + s * dy
        _valid(s, (_EPS - s).clamp_min_(0) + (x * x + y * y - r2).clamp_min_(0), out[k])


def _box_candidates(tab: torch.Tensor, oT, dT, out: torch.Tensor) -> None:
    """Writes each box's entry distance into ``out (P, M)`` (slab test)."""
    o_l, d_l = _to_local(tab, oT, dT)
    inv = d_l.reciprocal()
    t1 = (-1.0 - o_l).mul_(inv)
    t2 = (1.0 - o_l).mul_(inv)
    t_near = torch.minimum(t1, t2).amax(0)  # (P, M): entering the last slab
    t_far = torch.maximum(t1, t2).amin(0)
    _valid(t_near, (t_near - t_far).clamp_min_(0) + (_EPS - t_near).clamp_min_(0), out)


def _winners(cand: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(best (M,), index (M,) long)`` of the smallest of ``cand (K, M)`` per column."""
    best = cand.amin(0)
    k = torch.arange(1, cand.shape[0] + 1, dtype=cand.dtype, device=cand.device)[:, None]
    is_min = (cand - best).mul_(BIG).clamp_(0, 1).sub_(1).neg_()  # 1 where equal to the best
    return best, (is_min.mul_(k).amax(0) - 1).long()


def _details(prims: PrimitiveSet, oT, dT, s, idx) -> tuple:
    """Primitive, face, texture coordinates and normal of the winning candidates."""
    Pq = prims.n_quadrics
    is_box = idx >= 4 * Pq
    which_q = idx // max(Pq, 1)  # quadric candidates: roots 0, 1, caps 2, 3
    prim = torch.where(is_box, idx - 3 * Pq, idx - which_q * Pq)
    which = torch.where(is_box, 0, which_q)
    T = prims.table.T.contiguous().index_select(1, prim)  # (23, H), contiguous rows
    xw = oT + s * dT
    rel = xw - T[_C]
    A = T[_A]
    p = torch.stack(
        [A[3 * i] * rel[0] + A[3 * i + 1] * rel[1] + A[3 * i + 2] * rel[2] for i in range(3)]
    )  # local hit point (3, H)
    # Quadrics: side normal (x, y, q z - mk), cap normals +-z; side uv (around, along).
    side = which < 2
    top = which == 2
    n_q = torch.stack(
        [
            p[0] * side,
            p[1] * side,
            torch.where(side, T[_Q] * p[2] - T[_MK], torch.where(top, 1.0, -1.0)),
        ]
    )
    ang = torch.atan2(p[1], p[0]) * (0.5 / math.pi) + 0.5
    uvl = T[_UVL]
    uv_q = torch.where(side, torch.stack([ang * uvl[0], p[2] * uvl[1]]), p[:2])
    face_q = (which - 1).clamp_min(0)
    # Boxes: the face is the local axis where |p| is largest (= 1 on the surface).
    ap = p.abs()
    ax = torch.where((ap[0] >= ap[1]) & (ap[0] >= ap[2]), 0, torch.where(ap[1] >= ap[2], 1, 2))
    onehot = torch.nn.functional.one_hot(ax, 3).T.to(p.dtype)  # (3, H)
    sign = torch.sign((p * onehot).sum(0))
    n_b = onehot * sign
    half = T[_HALF]
    scaled = p * half
    u_b = torch.where(ax == 0, scaled[1], scaled[0])
    v_b = torch.where(ax == 2, scaled[1], scaled[2])
    face_b = 2 * ax + (sign > 0).long()
    n_loc = torch.where(is_box, n_b, n_q)
    uv = torch.where(is_box, torch.stack([u_b, v_b]), uv_q)
    face = torch.where(is_box, face_b, face_q)
    # Normals are covectors: world normal = A^T n_local.
    n = torch.stack([A[i] * n_loc[0] + A[3 + i] * n_loc[1] + A[6 + i] * n_loc[2] for i in range(3)])
    n = n * torch.rsqrt((n * n).sum(0).clamp_min(1e-20))
    return prim, face, uv.T, n.T


def intersect_rays(
    prims: PrimitiveSet, oT: torch.Tensor, dT: torch.Tensor, hits_only: bool = True
) -> Hit:
    """First hits of rays stored ray-minor, ``oT, dT`` of shape ``(3, M)``.

    Args:
        prims: the object's primitives.
        oT, dT: ray origins (outside every primitive) and directions.
        hits_only: return only the rays that hit (``Hit.ray`` says which); else all ``M``
            (``s = inf`` and meaningless details where missed).
    """
    Pq, Pb, M = prims.n_quadrics, prims.n_boxes, oT.shape[1]
    cand = torch.empty(4 * Pq + Pb, M, dtype=oT.dtype, device=oT.device)
    if Pq:
        _quadric_candidates(prims.table[:Pq], oT, dT, cand[: 4 * Pq].view(4, Pq, M))
    if Pb:
        _box_candidates(prims.table[Pq:], oT, dT, cand[4 * Pq :])
    best, idx = _winners(cand)
    hit = best < FAR
    if hits_only:
        ray = hit.nonzero()[:, 0]
        best, idx = best.index_select(0, ray), idx.index_select(0, ray)
        oT, dT = oT.index_select(1, ray), dT.index_select(1, ray)
    else:
        ray = torch.arange(oT.shape[1], device=oT.device)
        best = torch.where(hit, best, float("inf"))
    prim, face, uv, n = _details(prims, oT, dT, best, idx)
    return Hit(s=best, prim=prim, face=face, uv=uv, normal=n, ray=ray)


def intersect(prims: PrimitiveSet, o: torch.Tensor, d: torch.Tensor) -> Hit:
    """First hit of each ray ``x = o + s d`` with the union of the primitives.

    Args:
        prims: the object's primitives.
        o: ``(M, 3)`` ray origins (outside every primitive).
        d: ``(M, 3)`` ray directions (any length; ``s`` is in units of ``|d|``).

    Returns:
        A :class:`Hit` of all ``M`` rays (``s = inf`` where missed).
    """
    if o.ndim != 2 or o.shape[-1] != 3 or d.shape != o.shape:
        raise ValueError(
            f"intersect: expected o, d of shape (M, 3), got {tuple(o.shape)}, {tuple(d.shape)}"
        )
    return intersect_rays(prims, o.T.contiguous(), d.T.contiguous(), hits_only=False)
