"""The shape families of the 16 train categories (:data:`~.categories.TRAIN_CATEGORIES`).

Each function ``category(rng) -> list[Part]`` builds one random instance: its own structure
(a mug: body and handle; a chair: seat, legs and back; ...) with per-instance proportions drawn
from ``rng``, in the builder frame of :mod:`.categories` (world +z up, standing on ``z = 0``,
its front, where it has one, towards +x). Parts in one :func:`~.primitives.group` share a
material.
"""

from __future__ import annotations

import math

import numpy as np

from .primitives import (
    Part,
    box,
    capsule,
    cone,
    cylinder,
    ellipsoid,
    group,
    rotation_about,
    sphere,
    wheel,
)


def mug(rng: np.random.Generator) -> list[Part]:
    r, h = rng.uniform(0.3, 0.45), rng.uniform(0.6, 1.1)
    top = r * rng.uniform(0.95, 1.2)
    hr = rng.uniform(0.04, 0.07)  # handle thickness
    z0, z1 = h * rng.uniform(0.2, 0.3), h * rng.uniform(0.7, 0.85)
    reach = rng.uniform(0.18, 0.3)
    y_out = r + reach
    return group(0, cone([0, 0, 0], [0, 0, h], r, top)) + group(
        1,
        [
            cylinder([0, r * 0.8, z0], [0, y_out, z0], hr),
            cylinder([0, r * 0.8, z1], [0, y_out, z1], hr),
            cylinder([0, y_out, z0], [0, y_out, z1], hr),
            sphere([0, y_out, z0], hr),
            sphere([0, y_out, z1], hr),
        ],
    )


def chair(rng: np.random.Generator) -> list[Part]:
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
    parts = group(
        0,
        box([0, 0, hs - t / 2], [dep / 2, w / 2, t / 2]),
        box(back_c, [t / 2, w / 2, hb / 2], back_axes),
    ) + group(1, legs)
    if rng.uniform() < 0.5:  # a cushion on the seat
        parts.append(box([0.03, 0, hs + t * 0.6], [dep / 2 * 0.85, w / 2 * 0.85, t * 0.6]))
    return parts


def lamp(rng: np.random.Generator) -> list[Part]:
    rb, hb = rng.uniform(0.25, 0.4), rng.uniform(0.05, 0.12)
    hp, rp = rng.uniform(0.8, 1.3), rng.uniform(0.025, 0.045)
    tilt = rng.uniform(0.3, 0.9)
    arm = rng.uniform(0.3, 0.5)
    top = np.array([0, 0, hb + hp])
    end = top + arm * np.array([math.sin(tilt), 0, math.cos(tilt)])
    sh_h, r_lo, r_hi = rng.uniform(0.3, 0.5), rng.uniform(0.25, 0.4), rng.uniform(0.1, 0.2)
    shade_axis = rotation_about([0, 1, 0], rng.uniform(0.3, 1.0)) @ np.array([0, 0, -1.0])
    return (
        group(0, cylinder([0, 0, 0], [0, 0, hb], rb))
        + group(1, cylinder([0, 0, hb], top, rp), cylinder(top, end, rp), sphere(top, rp * 1.6))
        + group(2, cone(end + shade_axis * sh_h * 0.9, end - shade_axis * sh_h * 0.1, r_lo, r_hi))
        + [sphere(end + shade_axis * sh_h * 0.5, r_hi * 0.7)]
    )


def car(rng: np.random.Generator) -> list[Part]:
    L, W, H = rng.uniform(1.6, 2.2), rng.uniform(0.8, 1.0), rng.uniform(0.3, 0.45)
    rw = rng.uniform(0.16, 0.24)
    z0 = rw * 0.7
    cab_l, cab_h = L * rng.uniform(0.4, 0.55), H * rng.uniform(0.7, 1.1)
    cab_x = -L * rng.uniform(0.05, 0.15)
    wx = L / 2 - rw * 1.3
    parts = group(
        0,
        box([0, 0, z0 + H / 2], [L / 2, W / 2, H / 2]),
        box([cab_x, 0, z0 + H + cab_h / 2], [cab_l / 2, W / 2 * 0.9, cab_h / 2]),
    )
    parts += group(
        1, [wheel(sx * wx, sy * W / 2, rw, rw * 0.8) for sx in (-1, 1) for sy in (-1, 1)]
    )
    parts += group(2, [sphere([L / 2, sy * W * 0.32, z0 + H * 0.6], H * 0.18) for sy in (-1, 1)])
    return parts


def bottle(rng: np.random.Generator) -> list[Part]:
    r, h = rng.uniform(0.2, 0.35), rng.uniform(0.7, 1.3)
    hs, rn = rng.uniform(0.1, 0.25), r * rng.uniform(0.25, 0.45)
    hn = rng.uniform(0.15, 0.35)
    parts = group(
        0,
        cylinder([0, 0, 0], [0, 0, h], r),
        cone([0, 0, h], [0, 0, h + hs], r, rn),
        cylinder([0, 0, h + hs], [0, 0, h + hs + hn], rn),
    )
    parts.append(cylinder([0, 0, h + hs + hn], [0, 0, h + hs + hn + 0.08], rn * 1.15))
    parts.append(cylinder([0, 0, h * 0.3], [0, 0, h * 0.7], r * 1.02))  # the label
    return parts


def table(rng: np.random.Generator) -> list[Part]:
    ht, t = rng.uniform(0.6, 0.9), rng.uniform(0.04, 0.08)
    if rng.uniform() < 0.5:  # rectangular, four legs and a drawer on one long side
        L, W, lr = rng.uniform(1.0, 1.6), rng.uniform(0.6, 0.9), rng.uniform(0.03, 0.06)
        parts = [box([0, 0, ht - t / 2], [L / 2, W / 2, t / 2])]
        parts += group(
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
        + group(1, cylinder([0, 0, 0], [0, 0, ht - t], rng.uniform(0.04, 0.08)), feet)
        + [box([R * 0.4, R * 0.2, ht + 0.03], [0.12, 0.08, 0.03])]
    )  # a book on top


def airplane(rng: np.random.Generator) -> list[Part]:
    L, r = rng.uniform(1.6, 2.2), rng.uniform(0.1, 0.16)
    span, chord = rng.uniform(1.4, 2.0), rng.uniform(0.2, 0.35)
    sweep = rng.uniform(0.0, 0.5)
    z = r * 1.5
    parts = group(
        0,
        ellipsoid([0, 0, z], [L / 2, r, r]),
        cone([L / 2 * 0.9, 0, z], [L / 2 * 1.1, 0, z], r * 0.45, 0.01),
    )
    parts += group(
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
    parts += group(
        1,
        box([-L / 2 * 0.85, 0, z + r + 0.12], [chord * 0.35, 0.015, 0.14]),
        box([-L / 2 * 0.85, 0, z + 0.03], [chord * 0.3, span * 0.15, 0.015]),
    )
    parts += group(
        2,
        [
            cylinder(
                [0.1, sy * span * 0.2, z - r * 0.9], [0.35, sy * span * 0.2, z - r * 0.9], r * 0.45
            )
            for sy in (-1, 1)
        ],
    )
    return parts


def teddybear(rng: np.random.Generator) -> list[Part]:
    rb = rng.uniform(0.3, 0.4)
    rh = rb * rng.uniform(0.65, 0.85)
    zb = rb * 1.1
    zh = zb + rb * 0.9 + rh * 0.8
    parts = group(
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
    parts += group(1, ellipsoid([rh * 0.85, 0, zh - rh * 0.2], [rh * 0.35, rh * 0.4, rh * 0.3]))
    parts.append(sphere([rh * 1.15, 0, zh - rh * 0.1], rh * 0.1))
    return parts


def bench(rng: np.random.Generator) -> list[Part]:
    L, D, hs = rng.uniform(1.5, 2.2), rng.uniform(0.4, 0.6), rng.uniform(0.4, 0.55)
    t, hb = rng.uniform(0.04, 0.07), rng.uniform(0.35, 0.55)
    parts = group(
        0,
        box([0, 0, hs], [D / 2, L / 2, t]),
        box([-D / 2, 0, hs + t + hb / 2], [t, L / 2, hb / 2], rotation_about([0, 1, 0], -0.15)),
    )
    parts += group(
        1,
        [
            box([sx * D * 0.4, sy * L * 0.42, hs / 2], [0.04, 0.04, hs / 2])
            for sx in (-1, 1)
            for sy in (-1, 1)
        ],
    )
    parts += group(1, [box([0, sy * L / 2, hs + 0.2], [D * 0.45, 0.03, 0.03]) for sy in (-1, 1)])
    return parts


def hydrant(rng: np.random.Generator) -> list[Part]:
    r, h = rng.uniform(0.22, 0.3), rng.uniform(0.6, 0.9)
    parts = group(
        0,
        cylinder([0, 0, 0.08], [0, 0, h], r),
        sphere([0, 0, h], r * 0.98),
        cylinder([0, 0, h], [0, 0, h + r * 1.25], r * 0.25),
    )
    parts.append(cylinder([0, 0, 0], [0, 0, 0.08], r * 1.35))
    zs = h * rng.uniform(0.55, 0.75)
    parts += group(1, [cylinder([0, 0, zs], [0, sy * (r + 0.1), zs], r * 0.28) for sy in (-1, 1)])
    parts.append(cylinder([0, 0, zs * 0.85], [r + 0.16, 0, zs * 0.85], r * 0.4))
    return parts


def umbrella(rng: np.random.Generator) -> list[Part]:
    R, hc = rng.uniform(0.7, 1.0), rng.uniform(0.25, 0.4)
    hs = rng.uniform(0.8, 1.1)
    tilt = rotation_about([0, 1, 0], rng.uniform(0.05, 0.25))
    top = tilt @ np.array([0, 0, hs])
    rim = tilt @ np.array([0, 0, hs - hc])
    hook = np.array([0.12, 0, 0.12])
    parts = [cone(rim, top, R, 0.02), cylinder(rim - (top - rim) * 0.02, rim, R * 1.01)]
    parts += group(
        1,
        cylinder([0, 0, 0.12], top * 1.08, 0.025),
        sphere([0, 0, 0.12], 0.04),
        cylinder([0, 0, 0.12], hook, 0.035),
        sphere(hook, 0.035),
    )
    return parts


def toilet(rng: np.random.Generator) -> list[Part]:
    rb, hb = rng.uniform(0.3, 0.4), rng.uniform(0.35, 0.45)
    parts = group(
        0,
        cone([0, 0, 0], [0.05, 0, hb * 0.6], rb * 0.55, rb * 0.7),
        ellipsoid([0.08, 0, hb * 0.75], [rb * 1.2, rb, hb * 0.3]),
        box([-rb * 1.1, 0, hb + 0.3], [0.12, rb * 0.9, 0.3]),
    )
    parts.append(ellipsoid([0.08, 0, hb * 1.02], [rb * 1.15, rb * 0.95, 0.04]))  # the seat
    parts.append(sphere([-rb * 1.1, rb * 0.45, hb + 0.62], 0.04))  # flush button
    return parts


def tv(rng: np.random.Generator) -> list[Part]:
    W, H, T = rng.uniform(1.2, 1.8), rng.uniform(0.7, 1.0), rng.uniform(0.05, 0.12)
    hs = rng.uniform(0.15, 0.3)
    parts = group(
        0,
        box([0, 0, hs + H / 2], [T / 2, W / 2, H / 2]),
        box([-T, 0, hs / 2 + 0.02], [0.05, 0.08, hs / 2]),
        box([-T, 0, 0.02], [0.25, W * 0.25, 0.02]),
    )
    parts.append(box([T / 2 + 0.005, 0, hs + H / 2 + 0.02], [0.005, W / 2 * 0.92, H / 2 * 0.88]))
    parts.append(sphere([T / 2, W / 2 * 0.85, hs + 0.04], 0.025))  # a power light
    return parts


def vase(rng: np.random.Generator) -> list[Part]:
    r, h = rng.uniform(0.3, 0.45), rng.uniform(0.5, 0.8)
    rn, hn = r * rng.uniform(0.3, 0.55), rng.uniform(0.2, 0.4)
    parts = group(
        0,
        ellipsoid([0, 0, h / 2 + 0.05], [r, r, h / 2]),
        cone([0, 0, h * 0.85], [0, 0, h + hn], rn, rn * rng.uniform(1.1, 1.6)),
    )
    parts.append(cylinder([0, 0, 0], [0, 0, 0.1], r * 0.6))
    if rng.uniform() < 0.6:  # one handle on one side
        parts += group(1, capsule([0, rn * 1.1, h + hn * 0.6], [0, r * 0.85, h * 0.7], 0.035))
    return parts


def backpack(rng: np.random.Generator) -> list[Part]:
    W, D, H = rng.uniform(0.7, 0.9), rng.uniform(0.35, 0.5), rng.uniform(0.9, 1.2)
    parts = group(
        0, box([0, 0, H / 2], [D / 2, W / 2, H / 2]), ellipsoid([0, 0, H], [D / 2, W / 2, H * 0.12])
    )
    parts.append(box([D / 2 + 0.06, 0, H * 0.3], [0.08, W * 0.38, H * 0.2]))  # front pocket
    parts += group(
        1, [box([-D / 2 - 0.03, sy * W * 0.25, H * 0.55], [0.03, 0.06, H * 0.4]) for sy in (-1, 1)]
    )
    parts.append(cylinder([0, -0.12, H * 1.12], [0, 0.12, H * 1.12], 0.03))
    return parts


def snowman(rng: np.random.Generator) -> list[Part]:
    r1 = rng.uniform(0.4, 0.5)
    r2, r3 = r1 * rng.uniform(0.65, 0.8), r1 * rng.uniform(0.45, 0.55)
    z1, z2 = r1, 2 * r1 + r2 * 0.7
    z3 = z2 + r2 * 0.8 + r3 * 0.8
    parts = group(0, sphere([0, 0, z1], r1), sphere([0, 0, z2], r2), sphere([0, 0, z3], r3))
    parts.append(cone([r3 * 0.8, 0, z3], [r3 * 1.8, 0, z3 - 0.03], r3 * 0.18, 0.01))
    parts += group(
        1, [sphere([r3 * 0.8, sy * r3 * 0.35, z3 + r3 * 0.3], r3 * 0.1) for sy in (-1, 1)]
    )
    parts += group(
        2,
        cylinder([0, 0, z3 + r3 * 0.7], [0, 0, z3 + r3 * 0.8], r3 * 1.2),
        cylinder([0, 0, z3 + r3 * 0.8], [0, 0, z3 + r3 * 1.6], r3 * 0.75),
    )
    arm = rng.uniform(0.3, 0.5)
    parts += group(3, cylinder([0, r2 * 0.9, z2], [0.1, r2 + arm, z2 + arm * 0.6], 0.025))
    return parts
