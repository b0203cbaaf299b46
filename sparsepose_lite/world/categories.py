"""Procedural object categories: which exist, how they split, and how an instance is built.

Each category is a function ``builder(rng) -> list[Part]`` with its own structure and random
per-instance proportions (a mug: body and handle; a chair: seat, legs and back; ...): the 16
train categories' in :mod:`.train_shapes`, the 8 held-out ones' in :mod:`.heldout_shapes`.
Builders work in a frame with world **+z up**, the object standing on ``z = 0`` and, where a
category has one, its front towards **+x**; :func:`~.scene.sample_scene` then scales the
object to a largest side of 1 and centres it at the origin. Structure is asymmetric where it
is natural (a mug's handle, a chair's back, a car's cabin set back) so views are not ambiguous.

Names follow CO3D where a CO3D category fits. The split is fixed: :data:`TRAIN_CATEGORIES`
(16) and held-out :data:`TEST_CATEGORIES` (8), mirroring CO3D's unseen-category protocol.
Objects keep to at most :data:`MAX_PARTS` primitives so the renderer stays fast.

>>> parts = build_object("chair", np.random.default_rng(0))
>>> 5 <= len(parts) <= 12
True
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import heldout_shapes, train_shapes
from .primitives import MAX_PARTS, Part

__all__ = [
    "CATEGORIES",
    "TRAIN_CATEGORIES",
    "TEST_CATEGORIES",
    "BUILDERS",
    "MAX_PARTS",
    "build_object",
]

Builder = Callable[[np.random.Generator], list[Part]]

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

# each category's builder is the function of its name in its split's module
BUILDERS: dict[str, Builder] = {
    **{name: getattr(train_shapes, name) for name in TRAIN_CATEGORIES},
    **{name: getattr(heldout_shapes, name) for name in TEST_CATEGORIES},
}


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
