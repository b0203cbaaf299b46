"""A scene: one procedural object with its materials, its surroundings and a light.

:func:`sample_scene` is deterministic in ``(category, seed, background)``. The object is
normalized to a largest bounding-box side of 1, centred at the origin, world **+z up**, its
lowest point resting on the ground plane ``z = ground_z``. Every primitive gets its own
region of a photograph or pattern from the category's texture split (the texture is fixed in
the object's frame), a face-dependent offset (so the sides of a box differ) and an optional
colour tint.

>>> scene = sample_scene("mug", seed=0)
>>> scene.split, scene.category, len(scene.prims) > 1
('train', 'mug', True)
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, fields

import numpy as np
import torch

from .categories import TEST_CATEGORIES, TRAIN_CATEGORIES, build_object
from .primitives import N_FACES, Part, PrimitiveSet, compile_parts
from .surroundings import Surroundings, sample_surroundings
from .textures import n_layers

__all__ = ["Materials", "Scene", "sample_scene", "scene_from_parts", "scene_rng"]


@dataclass
class Materials:
    """Per-primitive texture parameters (``P`` primitives, global index order).

    Attributes:
        table: ``(P, 6)`` one row per primitive: texture layer of the split's bank (a float
            holding an integer), scale (tile units per world unit), tint colour (3), and
            tint_mix (how much of the tint replaces the texture's hue).
        offset: ``(P, 6, 2)`` tile-coordinate offset of each face.
    """

    table: torch.Tensor
    offset: torch.Tensor

    @property
    def layer(self) -> torch.Tensor:
        return self.table[:, 0].long()

    @property
    def scale(self) -> torch.Tensor:
        return self.table[:, 1]

    def to(self, device) -> Materials:
        return Materials(**{f.name: getattr(self, f.name).to(device) for f in fields(self)})


@dataclass
class Scene:
    """Everything the renderer needs for one sequence.

    Attributes:
        category, seed: what it was drawn from; split: ``"train"`` or ``"test"`` textures.
        prims: the object's primitives (:class:`~.primitives.PrimitiveSet`).
        materials: their textures.
        surroundings: ground, backdrop and background mode.
        light: ``(3,)`` unit direction towards the (directional) light; ambient: in [0, 1].
    """

    category: str
    seed: int
    split: str
    prims: PrimitiveSet
    materials: Materials
    surroundings: Surroundings
    light: torch.Tensor
    ambient: float

    @property
    def background(self) -> str:
        return self.surroundings.background

    def to(self, device) -> Scene:
        """The scene with its tensors on ``device`` (textures move lazily, cached)."""
        return Scene(
            self.category,
            self.seed,
            self.split,
            self.prims.to(device),
            self.materials.to(device),
            self.surroundings,
            self.light.to(device),
            self.ambient,
        )


def scene_rng(category: str, seed: int, salt: str = "scene") -> np.random.Generator:
    """A numpy generator fixed by ``(category, seed, salt)``, the same in every process."""
    salt_key = zlib.crc32(f"{category}/{salt}".encode())
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, salt_key])


def _split_of(category: str) -> str:
    if category in TRAIN_CATEGORIES:
        return "train"
    if category in TEST_CATEGORIES:
        return "test"
    raise ValueError(
        f"unknown category {category!r}; expected one of {TRAIN_CATEGORIES + TEST_CATEGORIES}"
    )


def sample_scene(category: str, seed: int, background: str = "world") -> Scene:
    """Draw one object of ``category`` with textures, surroundings and light.

    Args:
        category: one of ``CATEGORIES``; train categories use train textures, test ones test.
        seed: any integer; the same ``(category, seed, background)`` gives the same scene.
        background: ``"world"`` (ground + backdrop), ``"plain"`` or ``"random"``.

    Returns:
        A :class:`Scene`.
    """
    split = _split_of(category)
    rng = scene_rng(category, seed)
    parts = build_object(category, rng)
    lo = np.min([p.aabb()[0] for p in parts], 0)
    hi = np.max([p.aabb()[1] for p in parts], 0)
    scale = 1.0 / float((hi - lo).max())
    parts = [p.moved(-(lo + hi) / 2 * scale, scale) for p in parts]
    return scene_from_parts(parts, rng, split, background, category=category, seed=seed)


def scene_from_parts(
    parts: list[Part],
    rng: np.random.Generator,
    split: str = "train",
    background: str = "world",
    category: str = "custom",
    seed: int = 0,
) -> Scene:
    """A scene around given parts (used as they are: no rescaling), with random materials.

    The ground plane is put at the parts' lowest point. Handy for custom objects and for
    tests with known geometry.

    >>> from sparsepose_lite.world.primitives import sphere
    >>> scene = scene_from_parts([sphere([0, 0, 0], 0.5)], np.random.default_rng(0))
    >>> scene.surroundings.ground_z
    -0.5
    """
    n_layers(split)  # validates the split
    prims = compile_parts(parts)
    order = [p for p in parts if p.kind != "box"] + [p for p in parts if p.kind == "box"]
    lo = np.min([p.aabb()[0] for p in parts], 0)
    hi = np.max([p.aabb()[1] for p in parts], 0)

    P, L = len(order), n_layers(split)
    # A few materials per object; parts of one group (the legs of a chair) share one, the
    # others draw theirs at random. A material is a texture layer, a scale and a tint.
    n_mat = int(rng.integers(3, 6))
    mat_layers = rng.choice(L, size=n_mat, replace=n_mat > L)
    mat_tint = rng.uniform(0.15, 1.0, (n_mat, 3))
    mat_mix = rng.uniform(0.0, 0.6, n_mat) * (rng.uniform(size=n_mat) < 0.6)
    mat_scale = rng.uniform(0.5, 0.9, n_mat)
    group_mat = rng.permutation(n_mat)  # distinct groups get distinct materials first
    which = np.array(
        [group_mat[p.group % n_mat] if p.group >= 0 else rng.integers(n_mat) for p in order]
    )
    table = np.concatenate(
        [mat_layers[which, None], mat_scale[which, None], mat_tint[which], mat_mix[which, None]], 1
    )
    materials = Materials(
        table=torch.tensor(table, dtype=torch.float32),
        offset=torch.tensor(rng.uniform(0, 1, (P, N_FACES, 2)), dtype=torch.float32),
    )
    el, az = np.deg2rad(rng.uniform(35, 70)), rng.uniform(0, 2 * np.pi)
    light = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    extent = hi - lo
    surroundings = sample_surroundings(
        rng,
        split,
        ground_z=float(lo[2]),
        background=background,
        footprint=0.5 * float(np.hypot(extent[0], extent[1])),
        light_dir=light,
        exclude=mat_layers,
    )
    return Scene(
        category=category,
        seed=int(seed),
        split=split,
        prims=prims,
        materials=materials,
        surroundings=surroundings,
        light=torch.tensor(light, dtype=torch.float32),
        ambient=float(rng.uniform(0.4, 0.55)),
    )
