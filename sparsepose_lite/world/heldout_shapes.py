"""The shape families of the 8 held-out test categories (:data:`~.categories.TEST_CATEGORIES`).

Built like :mod:`.train_shapes` (see there), and never seen in training.
"""

from __future__ import annotations

import math

import numpy as np

from .primitives import (
    MAX_PARTS,
    Part,
    box,
    cone,
    cylinder,
    ellipsoid,
    group,
    rotation_about,
    sphere,
    wheel,
)


def couch(rng: np.random.Generator) -> list[Part]:
    L, D, hs = rng.uniform(1.6, 2.2), rng.uniform(0.7, 0.9), rng.uniform(0.35, 0.45)
    hb, ta = rng.uniform(0.4, 0.6), rng.uniform(0.12, 0.2)
    parts = group(
        0,
        box([0, 0, hs / 2 + 0.05], [D / 2, L / 2, hs / 2]),
        box([-D / 2 + 0.1, 0, hs + hb / 2], [0.1, L / 2, hb / 2]),
        [box([0, sy * (L / 2 - ta / 2), hs + 0.12], [D / 2, ta / 2, 0.17]) for sy in (-1, 1)],
    )
    n = int(rng.integers(2, 4))
    cw = (L - 2 * ta) / n
    parts += group(
        1,
        [
            box([0.05, -L / 2 + ta + cw * (i + 0.5), hs + 0.1], [D / 2 - 0.1, cw / 2 * 0.95, 0.08])
            for i in range(n)
        ],
    )
    parts += group(
        2, [sphere([sx * D * 0.4, sy * L * 0.45, 0.04], 0.045) for sx in (-1, 1) for sy in (-1, 1)]
    )
    return parts


def motorcycle(rng: np.random.Generator) -> list[Part]:
    wb, rw = rng.uniform(1.3, 1.7), rng.uniform(0.25, 0.33)
    parts = group(0, [wheel(sx * wb / 2, 0, rw, 0.14) for sx in (-1, 1)])
    zc = rw * 1.6
    parts += group(
        1,
        ellipsoid([0, 0, zc], [wb * 0.35, 0.16, 0.16]),
        ellipsoid([wb * 0.12, 0, zc + 0.18], [0.25, 0.14, 0.1]),
    )
    parts.append(box([-wb * 0.2, 0, zc + 0.17], [0.25, 0.13, 0.05]))  # seat
    parts.append(box([0, 0, rw * 1.0], [0.2, 0.12, 0.15]))  # engine
    fork_top = np.array([wb * 0.35, 0, zc + 0.35])
    parts += group(
        2,
        cylinder([wb / 2, 0, rw], fork_top, 0.035),
        cylinder(fork_top + [0, -0.3, 0.02], fork_top + [0, 0.3, 0.02], 0.025),
    )
    return parts


def toytruck(rng: np.random.Generator) -> list[Part]:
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
    parts += group(
        1,
        [
            wheel(x, sy * W / 2, rw, 0.16)
            for x in (L / 2 - cab / 2, -L / 2 + rw * 1.5)
            for sy in (-1, 1)
        ],
    )
    return parts


def wineglass(rng: np.random.Generator) -> list[Part]:
    rb, hs = rng.uniform(0.25, 0.35), rng.uniform(0.35, 0.55)
    rg, hg = rng.uniform(0.25, 0.4), rng.uniform(0.35, 0.55)
    parts = [cylinder([0, 0, 0], [0, 0, 0.03], rb), cone([0, 0, 0.03], [0, 0, hs], 0.05, 0.03)]
    parts += group(
        1,
        ellipsoid([0, 0, hs + hg * 0.35], [rg * 0.8, rg * 0.8, hg * 0.4]),
        cone([0, 0, hs + hg * 0.35], [0, 0, hs + hg], rg * 0.8, rg * rng.uniform(0.8, 1.0)),
    )
    parts.append(
        ellipsoid([rg * 0.55, 0, hs + hg * 0.55], [0.06, 0.1, 0.08], rotation_about([0, 0, 1], 0.4))
    )  # a slice of fruit on the rim
    return parts


def plant(rng: np.random.Generator) -> list[Part]:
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
    return parts + group(1, leaves[: MAX_PARTS - 2])


def suitcase(rng: np.random.Generator) -> list[Part]:
    W, D, H = rng.uniform(0.8, 1.1), rng.uniform(0.3, 0.45), rng.uniform(1.0, 1.4)
    z0 = 0.08
    parts = [box([0, 0, z0 + H / 2], [D / 2, W / 2, H / 2])]
    parts.append(box([D / 2 + 0.01, 0, z0 + H / 2], [0.01, W / 2 * 0.8, H / 2 * 0.85]))
    hh = rng.uniform(0.15, 0.4)
    parts += group(
        1,
        [
            cylinder([-D / 4, sy * W * 0.3, z0 + H], [-D / 4, sy * W * 0.3, z0 + H + hh], 0.02)
            for sy in (-1, 1)
        ],
        cylinder([-D / 4, -W * 0.32, z0 + H + hh], [-D / 4, W * 0.32, z0 + H + hh], 0.03),
    )
    parts += group(2, [wheel(-D / 3, sy * W * 0.4, 0.05, 0.05) for sy in (-1, 1)])
    parts.append(box([0, W / 2 + 0.02, z0 + H * 0.6], [0.05, 0.02, 0.12]))  # side handle
    return parts


def parkingmeter(rng: np.random.Generator) -> list[Part]:
    hp, rp = rng.uniform(0.8, 1.1), rng.uniform(0.04, 0.07)
    W, D, H = rng.uniform(0.25, 0.35), rng.uniform(0.2, 0.3), rng.uniform(0.3, 0.45)
    parts = [cylinder([0, 0, 0], [0, 0, 0.05], 0.2), cylinder([0, 0, 0.05], [0, 0, hp], rp)]
    parts += group(
        1,
        box([0, 0, hp + H / 2], [D / 2, W / 2, H / 2]),
        ellipsoid([0, 0, hp + H], [D / 2, W / 2, H * 0.3]),
    )
    parts.append(box([D / 2 + 0.01, 0, hp + H * 0.7], [0.01, W * 0.35, H * 0.15]))  # display
    parts.append(box([D / 2 + 0.01, W * 0.25, hp + H * 0.3], [0.015, 0.02, 0.05]))  # coin slot
    return parts


def robot(rng: np.random.Generator) -> list[Part]:
    W, D, H = rng.uniform(0.5, 0.7), rng.uniform(0.3, 0.4), rng.uniform(0.5, 0.7)
    hl, hh = rng.uniform(0.35, 0.5), rng.uniform(0.25, 0.35)
    zb = hl + H / 2
    parts = group(
        0,
        box([0, 0, zb], [D / 2, W / 2, H / 2]),
        box([0, 0, hl + H + hh / 2 + 0.03], [D * 0.45, W * 0.35, hh / 2]),
    )
    parts += group(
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
    parts += group(
        2, [sphere([D * 0.45, sy * W * 0.14, hl + H + hh * 0.6], 0.05) for sy in (-1, 1)]
    )
    top = hl + H + hh + 0.03
    parts += [
        cylinder([0, 0.05, top], [0, 0.08, top + 0.2], 0.015),
        sphere([0, 0.08, top + 0.2], 0.04),
    ]
    return parts
