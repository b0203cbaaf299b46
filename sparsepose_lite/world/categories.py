"""Procedural object categories: families of shapes built from a few analytic primitives.

Each category is a function ``builder(rng) -> list[Part]`` with its own structure and random
per-instance proportions (a mug: body and handle; a chair: seat, legs and back; ...). Builders
work in a frame with world **+z up**, the object standing on ``z = 0`` and, where a category
has one, its front towards **+x**; :func:`~.scene.sample_scene` then scales the object to a
largest side of 1 and centres it at the origin. Structure is asymmetric where it is natural
(a mug's handle, a chair's back, a car's cabin set back) so views are not ambiguous.

Names follow CO3D where a CO3D category fits. The split is fixed: :data:`TRAIN_CATEGORIES`
(16) and held-out :data:`TEST_CATEGORIES` (8), mirroring CO3D's unseen-category protocol.
Objects keep to at most 12 primitives so the renderer stays fast.

>>> parts = build_object("chair", np.random.default_rng(0))
>>> 5 <= len(parts) <= 12
True
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .primitives import Part, box, capsule, cone, cylinder, ellipsoid, rotation_about, sphere

__all__ = ["CATEGORIES", "TRAIN_CATEGORIES", "TEST_CATEGORIES", "BUILDERS", "build_object"]

Builder = Callable[[np.random.Generator], list[Part]]
BUILDERS: dict[str, Builder] = {}
MAX_PARTS = 12


def _category(fn: Builder) -> Builder:
    BUILDERS[fn.__name__.lstrip("_")] = fn
    return fn


def _g(group: int, *parts) -> list[Part]:
    """Flatten ``parts`` (Parts or lists of Parts) into one material group."""
    out = []
    for p in parts:
        out.extend(x.in_group(group) for x in (p if isinstance(p, list) else [p]))
    return out


def _wheel(x: float, y: float, r: float, w: float) -> Part:
    """A wheel (a cylinder along y) touching the ground ``z = 0``."""
    return cylinder([x, y - w / 2, r], [x, y + w / 2, r], r)


# ----------------------------------------------------------------------------- train categories


@_category
def _mug(rng):
    r, h = rng.uniform(0.3, 0.45), rng.uniform(0.6, 1.1)
    top = r * rng.uniform(0.95, 1.2)
    hr = rng.uniform(0.04, 0.07)  # handle thickness
    z0, z1 = h * rng.uniform(0.2, 0.3), h * rng.uniform(0.7, 0.85)
    reach = rng.uniform(0.18, 0.3)
    y_out = r + reach
    return _g(0, cone([0, 0, 0], [0, 0, h], r, top)) + _g(
        1,
        [
            cylinder([0, r * 0.8, z0], [0, y_out, z0], hr),
            cylinder([0, r * 0.8, z1], [0, y_out, z1], hr),
            cylinder([0, y_out, z0], [0, y_out, z1], hr),
            sphere([0, y_out, z0], hr),
            sphere([0, y_out, z1], hr),
        ],
    )


@_category
def _chair(rng):
    w, dep = rng.uniform(0.8, 1.1), rng.uniform(0.8, 1.1)
    hs, t = rng.uniform(0.8, 1.0), rng.uniform(0.06, 0.12)
    hb, lr = rng.uniform(0.7, 1.1), rng.uniform(0.04, 0.07)
    lean = rng.uniform(0.0, 0.25)
    legs = [
        cylinder(
            [sx * (dep / 2 - lr), sy * (w / 2 - lr), 0],
            [sx * (dep / 2 - lr), sy * (w / 2 - lr), hs - t],
            lr,
        )
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    back_axes = rotation_about([0, 1, 0], -lean)
    back_c = np.array([-dep / 2 + t / 2, 0, hs]) + back_axes @ np.array([0, 0, hb / 2])
    parts = _g(
        0,
        box([0, 0, hs - t / 2], [dep / 2, w / 2, t / 2]),
        box(back_c, [t / 2, w / 2, hb / 2], back_axes),
    ) + _g(1, legs)
    if rng.uniform() < 0.5:  # a cushion on the seat
        parts.append(box([0.03, 0, hs + t * 0.6], [dep / 2 * 0.85, w / 2 * 0.85, t * 0.6]))
    return parts


@_category
def _lamp(rng):
    rb, hb = rng.uniform(0.25, 0.4), rng.uniform(0.05, 0.12)
    hp, rp = rng.uniform(0.8, 1.3), rng.uniform(0.025, 0.045)
    tilt = rng.uniform(0.3, 0.9)
    arm = rng.uniform(0.3, 0.5)
    top = np.array([0, 0, hb + hp])
    end = top + arm * np.array([math.sin(tilt), 0, math.cos(tilt)])
    sh_h, r_lo, r_hi = rng.uniform(0.3, 0.5), rng.uniform(0.25, 0.4), rng.uniform(0.1, 0.2)
    shade_axis = rotation_about([0, 1, 0], rng.uniform(0.3, 1.0)) @ np.array([0, 0, -1.0])
    return (
        _g(0, cylinder([0, 0, 0], [0, 0, hb], rb))
        + _g(1, cylinder([0, 0, hb], top, rp), cylinder(top, end, rp), sphere(top, rp * 1.6))
        + _g(2, cone(end + shade_axis * sh_h * 0.9, end - shade_axis * sh_h * 0.1, r_lo, r_hi))
        + [sphere(end + shade_axis * sh_h * 0.5, r_hi * 0.7)]
    )


@_category
def _car(rng):
    L, W, H = rng.uniform(1.6, 2.2), rng.uniform(0.8, 1.0), rng.uniform(0.3, 0.45)
    rw = rng.uniform(0.16, 0.24)
    z0 = rw * 0.7
    cab_l, cab_h = L * rng.uniform(0.4, 0.55), H * rng.uniform(0.7, 1.1)
    cab_x = -L * rng.uniform(0.05, 0.15)
    wx = L / 2 - rw * 1.3
    parts = _g(
        0,
        box([0, 0, z0 + H / 2], [L / 2, W / 2, H / 2]),
        box([cab_x, 0, z0 + H + cab_h / 2], [cab_l / 2, W / 2 * 0.9, cab_h / 2]),
    )
    parts += _g(1, [_wheel(sx * wx, sy * W / 2, rw, rw * 0.8) for sx in (-1, 1) for sy in (-1, 1)])
    parts += _g(2, [sphere([L / 2, sy * W * 0.32, z0 + H * 0.6], H * 0.18) for sy in (-1, 1)])
    return parts


@_category
def _bottle(rng):
    r, h = rng.uniform(0.2, 0.35), rng.uniform(0.7, 1.3)
    hs, rn = rng.uniform(0.1, 0.25), r * rng.uniform(0.25, 0.45)
    hn = rng.uniform(0.15, 0.35)
    parts = _g(
        0,
        cylinder([0, 0, 0], [0, 0, h], r),
        cone([0, 0, h], [0, 0, h + hs], r, rn),
        cylinder([0, 0, h + hs], [0, 0, h + hs + hn], rn),
    )
    parts.append(cylinder([0, 0, h + hs + hn], [0, 0, h + hs + hn + 0.08], rn * 1.15))
    parts.append(cylinder([0, 0, h * 0.3], [0, 0, h * 0.7], r * 1.02))  # the label
    return parts


@_category
def _table(rng):
    ht, t = rng.uniform(0.6, 0.9), rng.uniform(0.04, 0.08)
    if rng.uniform() < 0.5:  # rectangular, four legs and a drawer on one long side
        L, W, lr = rng.uniform(1.0, 1.6), rng.uniform(0.6, 0.9), rng.uniform(0.03, 0.06)
        parts = [box([0, 0, ht - t / 2], [L / 2, W / 2, t / 2])]
        parts += _g(
            1,
            [
                box(
                    [sx * (L / 2 - 2 * lr), sy * (W / 2 - 2 * lr), (ht - t) / 2],
                    [lr, lr, (ht - t) / 2],
                )
                for sx in (-1, 1)
                for sy in (-1, 1)
            ],
        )
        parts.append(box([L * 0.15, W / 2 - 0.1, ht - t - 0.06], [L * 0.2, 0.1, 0.06]))
        return parts
    R = rng.uniform(0.5, 0.7)
    feet = [
        box([0.0, 0, 0.03], [R * 0.6, 0.06, 0.03], rotation_about([0, 0, 1], a))
        for a in (0.3, 0.3 + math.pi / 2)
    ]
    return (
        [cylinder([0, 0, ht - t], [0, 0, ht], R)]
        + _g(1, cylinder([0, 0, 0], [0, 0, ht - t], rng.uniform(0.04, 0.08)), feet)
        + [box([R * 0.4, R * 0.2, ht + 0.03], [0.12, 0.08, 0.03])]
    )  # a book on top


@_category
def _airplane(rng):
    L, r = rng.uniform(1.6, 2.2), rng.uniform(0.1, 0.16)
    span, chord = rng.uniform(1.4, 2.0), rng.uniform(0.2, 0.35)
    sweep = rng.uniform(0.0, 0.5)
    z = r * 1.5
    parts = _g(
        0,
        ellipsoid([0, 0, z], [L / 2, r, r]),
        cone([L / 2 * 0.9, 0, z], [L / 2 * 1.1, 0, z], r * 0.45, 0.01),
    )
    parts += _g(
        1,
        [
            box(
                [-0.05 - sy * 0.0, sy * span / 4, z],
                [chord / 2, span / 4, 0.02],
                rotation_about([0, 0, 1], sy * sweep),
            )
            for sy in (-1, 1)
        ],
    )
    parts += _g(
        1,
        box([-L / 2 * 0.85, 0, z + r + 0.12], [chord * 0.35, 0.015, 0.14]),
        box([-L / 2 * 0.85, 0, z + 0.03], [chord * 0.3, span * 0.15, 0.015]),
    )
    parts += _g(
        2,
        [
            cylinder(
                [0.1, sy * span * 0.2, z - r * 0.9], [0.35, sy * span * 0.2, z - r * 0.9], r * 0.45
            )
            for sy in (-1, 1)
        ],
    )
    return parts


@_category
def _teddybear(rng):
    rb = rng.uniform(0.3, 0.4)
    rh = rb * rng.uniform(0.65, 0.85)
    zb = rb * 1.1
    zh = zb + rb * 0.9 + rh * 0.8
    parts = _g(
        0,
        ellipsoid([0, 0, zb], [rb * 0.85, rb, rb * 1.1]),
        sphere([0, 0, zh], rh),
        [sphere([0, sy * rh * 0.7, zh + rh * 0.75], rh * 0.3) for sy in (-1, 1)],
        [
            ellipsoid(
                [rb * 0.5, sy * rb * 0.9, zb + rb * 0.2],
                [rb * 0.25, rb * 0.22, rb * 0.45],
                rotation_about([1, 0, 0], sy * 0.5),
            )
            for sy in (-1, 1)
        ],
        [
            ellipsoid([rb * 0.6, sy * rb * 0.55, rb * 0.25], [rb * 0.5, rb * 0.25, rb * 0.25])
            for sy in (-1, 1)
        ],
    )
    parts += _g(1, ellipsoid([rh * 0.85, 0, zh - rh * 0.2], [rh * 0.35, rh * 0.4, rh * 0.3]))
    parts.append(sphere([rh * 1.15, 0, zh - rh * 0.1], rh * 0.1))
    return parts


@_category
def _bench(rng):
    L, D, hs = rng.uniform(1.5, 2.2), rng.uniform(0.4, 0.6), rng.uniform(0.4, 0.55)
    t, hb = rng.uniform(0.04, 0.07), rng.uniform(0.35, 0.55)
    parts = _g(
        0,
        box([0, 0, hs], [D / 2, L / 2, t]),
        box([-D / 2, 0, hs + t + hb / 2], [t, L / 2, hb / 2], rotation_about([0, 1, 0], -0.15)),
    )
    parts += _g(
        1,
        [
            box([sx * D * 0.4, sy * L * 0.42, hs / 2], [0.04, 0.04, hs / 2])
            for sx in (-1, 1)
            for sy in (-1, 1)
        ],
    )
    parts += _g(1, [box([0, sy * L / 2, hs + 0.2], [D * 0.45, 0.03, 0.03]) for sy in (-1, 1)])
    return parts


@_category
def _hydrant(rng):
    r, h = rng.uniform(0.22, 0.3), rng.uniform(0.6, 0.9)
    parts = _g(
        0,
        cylinder([0, 0, 0.08], [0, 0, h], r),
        sphere([0, 0, h], r * 0.98),
        cylinder([0, 0, h], [0, 0, h + r * 1.25], r * 0.25),
    )
    parts.append(cylinder([0, 0, 0], [0, 0, 0.08], r * 1.35))
    zs = h * rng.uniform(0.55, 0.75)
    parts += _g(1, [cylinder([0, 0, zs], [0, sy * (r + 0.1), zs], r * 0.28) for sy in (-1, 1)])
    parts.append(cylinder([0, 0, zs * 0.85], [r + 0.16, 0, zs * 0.85], r * 0.4))
    return parts


@_category
def _umbrella(rng):
    R, hc = rng.uniform(0.7, 1.0), rng.uniform(0.25, 0.4)
    hs = rng.uniform(0.8, 1.1)
    tilt = rotation_about([0, 1, 0], rng.uniform(0.05, 0.25))
    top = tilt @ np.array([0, 0, hs])
    rim = tilt @ np.array([0, 0, hs - hc])
    hook = np.array([0.12, 0, 0.12])
    parts = [cone(rim, top, R, 0.02), cylinder(rim - (top - rim) * 0.02, rim, R * 1.01)]
    parts += _g(
        1,
        cylinder([0, 0, 0.12], top * 1.08, 0.025),
        sphere([0, 0, 0.12], 0.04),
        cylinder([0, 0, 0.12], hook, 0.035),
        sphere(hook, 0.035),
    )
    return parts


@_category
def _toilet(rng):
    rb, hb = rng.uniform(0.3, 0.4), rng.uniform(0.35, 0.45)
    parts = _g(
        0,
        cone([0, 0, 0], [0.05, 0, hb * 0.6], rb * 0.55, rb * 0.7),
        ellipsoid([0.08, 0, hb * 0.75], [rb * 1.2, rb, hb * 0.3]),
        box([-rb * 1.1, 0, hb + 0.3], [0.12, rb * 0.9, 0.3]),
    )
    parts.append(ellipsoid([0.08, 0, hb * 1.02], [rb * 1.15, rb * 0.95, 0.04]))  # the seat
    parts.append(sphere([-rb * 1.1, rb * 0.45, hb + 0.62], 0.04))  # flush button
    return parts


@_category
def _tv(rng):
    W, H, T = rng.uniform(1.2, 1.8), rng.uniform(0.7, 1.0), rng.uniform(0.05, 0.12)
    hs = rng.uniform(0.15, 0.3)
    parts = _g(
        0,
        box([0, 0, hs + H / 2], [T / 2, W / 2, H / 2]),
        box([-T, 0, hs / 2 + 0.02], [0.05, 0.08, hs / 2]),
        box([-T, 0, 0.02], [0.25, W * 0.25, 0.02]),
    )
    parts.append(box([T / 2 + 0.005, 0, hs + H / 2 + 0.02], [0.005, W / 2 * 0.92, H / 2 * 0.88]))
    parts.append(sphere([T / 2, W / 2 * 0.85, hs + 0.04], 0.025))  # a power light
    return parts


@_category
def _vase(rng):
    r, h = rng.uniform(0.3, 0.45), rng.uniform(0.5, 0.8)
    rn, hn = r * rng.uniform(0.3, 0.55), rng.uniform(0.2, 0.4)
    parts = _g(
        0,
        ellipsoid([0, 0, h / 2 + 0.05], [r, r, h / 2]),
        cone([0, 0, h * 0.85], [0, 0, h + hn], rn, rn * rng.uniform(1.1, 1.6)),
    )
    parts.append(cylinder([0, 0, 0], [0, 0, 0.1], r * 0.6))
    if rng.uniform() < 0.6:  # one handle on one side
        parts += _g(1, capsule([0, rn * 1.1, h + hn * 0.6], [0, r * 0.85, h * 0.7], 0.035))
    return parts


@_category
def _backpack(rng):
    W, D, H = rng.uniform(0.7, 0.9), rng.uniform(0.35, 0.5), rng.uniform(0.9, 1.2)
    parts = _g(
        0, box([0, 0, H / 2], [D / 2, W / 2, H / 2]), ellipsoid([0, 0, H], [D / 2, W / 2, H * 0.12])
    )
    parts.append(box([D / 2 + 0.06, 0, H * 0.3], [0.08, W * 0.38, H * 0.2]))  # front pocket
    parts += _g(
        1, [box([-D / 2 - 0.03, sy * W * 0.25, H * 0.55], [0.03, 0.06, H * 0.4]) for sy in (-1, 1)]
    )
    parts.append(cylinder([0, -0.12, H * 1.12], [0, 0.12, H * 1.12], 0.03))
    return parts


@_category
def _snowman(rng):
    r1 = rng.uniform(0.4, 0.5)
    r2, r3 = r1 * rng.uniform(0.65, 0.8), r1 * rng.uniform(0.45, 0.55)
    z1, z2 = r1, 2 * r1 + r2 * 0.7
    z3 = z2 + r2 * 0.8 + r3 * 0.8
    parts = _g(0, sphere([0, 0, z1], r1), sphere([0, 0, z2], r2), sphere([0, 0, z3], r3))
    parts.append(cone([r3 * 0.8, 0, z3], [r3 * 1.8, 0, z3 - 0.03], r3 * 0.18, 0.01))
    parts += _g(1, [sphere([r3 * 0.8, sy * r3 * 0.35, z3 + r3 * 0.3], r3 * 0.1) for sy in (-1, 1)])
    parts += _g(
        2,
        cylinder([0, 0, z3 + r3 * 0.7], [0, 0, z3 + r3 * 0.8], r3 * 1.2),
        cylinder([0, 0, z3 + r3 * 0.8], [0, 0, z3 + r3 * 1.6], r3 * 0.75),
    )
    arm = rng.uniform(0.3, 0.5)
    parts += _g(3, cylinder([0, r2 * 0.9, z2], [0.1, r2 + arm, z2 + arm * 0.6], 0.025))
    return parts


# ----------------------------------------------------------------------------- test categories


@_category
def _couch(rng):
    L, D, hs = rng.uniform(1.6, 2.2), rng.uniform(0.7, 0.9), rng.uniform(0.35, 0.45)
    hb, ta = rng.uniform(0.4, 0.6), rng.uniform(0.12, 0.2)
    parts = _g(
        0,
        box([0, 0, hs / 2 + 0.05], [D / 2, L / 2, hs / 2]),
        box([-D / 2 + 0.1, 0, hs + hb / 2], [0.1, L / 2, hb / 2]),
        [box([0, sy * (L / 2 - ta / 2), hs + 0.12], [D / 2, ta / 2, 0.17]) for sy in (-1, 1)],
    )
    n = int(rng.integers(2, 4))
    cw = (L - 2 * ta) / n
    parts += _g(
        1,
        [
            box([0.05, -L / 2 + ta + cw * (i + 0.5), hs + 0.1], [D / 2 - 0.1, cw / 2 * 0.95, 0.08])
            for i in range(n)
        ],
    )
    parts += _g(
        2, [sphere([sx * D * 0.4, sy * L * 0.45, 0.04], 0.045) for sx in (-1, 1) for sy in (-1, 1)]
    )
    return parts


@_category
def _motorcycle(rng):
    wb, rw = rng.uniform(1.3, 1.7), rng.uniform(0.25, 0.33)
    parts = _g(0, [_wheel(sx * wb / 2, 0, rw, 0.14) for sx in (-1, 1)])
    zc = rw * 1.6
    parts += _g(
        1,
        ellipsoid([0, 0, zc], [wb * 0.35, 0.16, 0.16]),
        ellipsoid([wb * 0.12, 0, zc + 0.18], [0.25, 0.14, 0.1]),
    )
    parts.append(box([-wb * 0.2, 0, zc + 0.17], [0.25, 0.13, 0.05]))  # seat
    parts.append(box([0, 0, rw * 1.0], [0.2, 0.12, 0.15]))  # engine
    fork_top = np.array([wb * 0.35, 0, zc + 0.35])
    parts += _g(
        2,
        cylinder([wb / 2, 0, rw], fork_top, 0.035),
        cylinder(fork_top + [0, -0.3, 0.02], fork_top + [0, 0.3, 0.02], 0.025),
    )
    return parts


@_category
def _toytruck(rng):
    L, W = rng.uniform(1.6, 2.1), rng.uniform(0.7, 0.9)
    rw = rng.uniform(0.15, 0.22)
    cab = L * rng.uniform(0.25, 0.35)
    hc, hb = rng.uniform(0.5, 0.7), rng.uniform(0.45, 0.65)
    z0 = rw
    parts = [box([0, 0, z0], [L / 2, W / 2 * 0.9, 0.05])]
    parts.append(box([L / 2 - cab / 2, 0, z0 + hc / 2], [cab / 2, W / 2, hc / 2]))
    parts.append(
        box([-cab / 2 - 0.02, 0, z0 + hb / 2 + 0.05], [(L - cab) / 2 - 0.02, W / 2, hb / 2])
    )
    parts.append(box([L / 2 + 0.01, 0, z0 + hc * 0.7], [0.01, W / 2 * 0.8, hc * 0.18]))  # window
    parts += _g(
        1,
        [
            _wheel(x, sy * W / 2, rw, 0.16)
            for x in (L / 2 - cab / 2, -L / 2 + rw * 1.5)
            for sy in (-1, 1)
        ],
    )
    return parts


@_category
def _wineglass(rng):
    rb, hs = rng.uniform(0.25, 0.35), rng.uniform(0.35, 0.55)
    rg, hg = rng.uniform(0.25, 0.4), rng.uniform(0.35, 0.55)
    parts = [cylinder([0, 0, 0], [0, 0, 0.03], rb), cone([0, 0, 0.03], [0, 0, hs], 0.05, 0.03)]
    parts += _g(
        1,
        ellipsoid([0, 0, hs + hg * 0.35], [rg * 0.8, rg * 0.8, hg * 0.4]),
        cone([0, 0, hs + hg * 0.35], [0, 0, hs + hg], rg * 0.8, rg * rng.uniform(0.8, 1.0)),
    )
    parts.append(
        ellipsoid([rg * 0.55, 0, hs + hg * 0.55], [0.06, 0.1, 0.08], rotation_about([0, 0, 1], 0.4))
    )  # a slice of fruit on the rim
    return parts


@_category
def _plant(rng):
    rp, hp = rng.uniform(0.25, 0.35), rng.uniform(0.35, 0.5)
    parts = [
        cone([0, 0, 0], [0, 0, hp], rp * 0.75, rp),
        cylinder([0, 0, hp], [0, 0, hp + 0.02], rp * 0.92),
    ]
    n = int(rng.integers(4, 8))
    leaves = []
    for i in range(n):
        az = 2 * math.pi * i / n + rng.uniform(-0.3, 0.3)
        up = rng.uniform(0.4, 0.9)
        ln = rng.uniform(0.3, 0.55)
        axis = np.array([math.cos(az) * math.cos(up), math.sin(az) * math.cos(up), math.sin(up)])
        base = np.array([0, 0, hp])
        R = np.stack(
            [
                axis,
                np.cross([0, 0, 1.0], axis) / np.linalg.norm(np.cross([0, 0, 1.0], axis)),
                np.zeros(3),
            ],
            1,
        )
        R[:, 2] = np.cross(R[:, 0], R[:, 1])
        leaves.append(ellipsoid(base + axis * ln * 0.55, [ln * 0.55, ln * 0.2, 0.02], R))
    return parts + _g(1, leaves[: MAX_PARTS - 2])


@_category
def _suitcase(rng):
    W, D, H = rng.uniform(0.8, 1.1), rng.uniform(0.3, 0.45), rng.uniform(1.0, 1.4)
    z0 = 0.08
    parts = [box([0, 0, z0 + H / 2], [D / 2, W / 2, H / 2])]
    parts.append(box([D / 2 + 0.01, 0, z0 + H / 2], [0.01, W / 2 * 0.8, H / 2 * 0.85]))
    hh = rng.uniform(0.15, 0.4)
    parts += _g(
        1,
        [
            cylinder([-D / 4, sy * W * 0.3, z0 + H], [-D / 4, sy * W * 0.3, z0 + H + hh], 0.02)
            for sy in (-1, 1)
        ],
        cylinder([-D / 4, -W * 0.32, z0 + H + hh], [-D / 4, W * 0.32, z0 + H + hh], 0.03),
    )
    parts += _g(2, [_wheel(-D / 3, sy * W * 0.4, 0.05, 0.05) for sy in (-1, 1)])
    parts.append(box([0, W / 2 + 0.02, z0 + H * 0.6], [0.05, 0.02, 0.12]))  # side handle
    return parts


@_category
def _parkingmeter(rng):
    hp, rp = rng.uniform(0.8, 1.1), rng.uniform(0.04, 0.07)
    W, D, H = rng.uniform(0.25, 0.35), rng.uniform(0.2, 0.3), rng.uniform(0.3, 0.45)
    parts = [cylinder([0, 0, 0], [0, 0, 0.05], 0.2), cylinder([0, 0, 0.05], [0, 0, hp], rp)]
    parts += _g(
        1,
        box([0, 0, hp + H / 2], [D / 2, W / 2, H / 2]),
        ellipsoid([0, 0, hp + H], [D / 2, W / 2, H * 0.3]),
    )
    parts.append(box([D / 2 + 0.01, 0, hp + H * 0.7], [0.01, W * 0.35, H * 0.15]))  # display
    parts.append(box([D / 2 + 0.01, W * 0.25, hp + H * 0.3], [0.015, 0.02, 0.05]))  # coin slot
    return parts


@_category
def _robot(rng):
    W, D, H = rng.uniform(0.5, 0.7), rng.uniform(0.3, 0.4), rng.uniform(0.5, 0.7)
    hl, hh = rng.uniform(0.35, 0.5), rng.uniform(0.25, 0.35)
    zb = hl + H / 2
    parts = _g(
        0,
        box([0, 0, zb], [D / 2, W / 2, H / 2]),
        box([0, 0, hl + H + hh / 2 + 0.03], [D * 0.45, W * 0.35, hh / 2]),
    )
    parts += _g(
        1,
        [box([0, sy * W * 0.25, hl / 2], [0.08, 0.08, hl / 2]) for sy in (-1, 1)],
        [
            cylinder(
                [0, sy * (W / 2 + 0.05), zb + H * 0.35],
                [0.15, sy * (W / 2 + 0.12), zb - H * 0.3],
                0.05,
            )
            for sy in (-1, 1)
        ],
    )
    parts += _g(2, [sphere([D * 0.45, sy * W * 0.14, hl + H + hh * 0.6], 0.05) for sy in (-1, 1)])
    top = hl + H + hh + 0.03
    parts += [
        cylinder([0, 0.05, top], [0, 0.08, top + 0.2], 0.015),
        sphere([0, 0.08, top + 0.2], 0.04),
    ]
    return parts


TRAIN_CATEGORIES: tuple[str, ...] = (
    "mug",
    "chair",
    "lamp",
    "car",
    "bottle",
    "table",
    "airplane",
    "teddybear",
    "bench",
    "hydrant",
    "umbrella",
    "toilet",
    "tv",
    "vase",
    "backpack",
    "snowman",
)
TEST_CATEGORIES: tuple[str, ...] = (
    "couch",
    "motorcycle",
    "toytruck",
    "wineglass",
    "plant",
    "suitcase",
    "parkingmeter",
    "robot",
)
CATEGORIES: tuple[str, ...] = TRAIN_CATEGORIES + TEST_CATEGORIES
assert set(CATEGORIES) == set(BUILDERS), sorted(set(CATEGORIES) ^ set(BUILDERS))


def build_object(category: str, rng: np.random.Generator) -> list[Part]:
    """The parts of one random instance of ``category`` (builder frame, standing on ``z = 0``).

    Raises:
        ValueError: unknown category.
    """
    if category not in BUILDERS:
        raise ValueError(f"unknown category {category!r}; expected one of {CATEGORIES}")
    parts = BUILDERS[category](rng)
    if len(parts) > MAX_PARTS:  # a guard for the renderer's speed budget
        raise AssertionError(f"{category}: {len(parts)} parts > {MAX_PARTS}")
    return parts
