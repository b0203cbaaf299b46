"""The synthetic world: procedural object categories, textures, surroundings, orbits, renderer.

It stands in for CO3D on a CPU: object-centric "videos" of many categories with exact
cameras, rendered in milliseconds.

Conventions:

* world **+z up**; an object has a largest bounding-box side of 1, is centred at the origin
  and stands on the ground plane ``z = scene.surroundings.ground_z`` (its lowest point); its
  canonical front, where it has one, faces +x;
* cameras are OpenCV world-to-camera, ``x_cam = R x + t``, pixel centres at integers;
  ``K`` belongs to one image size and :meth:`Orbit.at_size` rescales it (same field of view);
* ``depth`` is the camera-frame z of the first hit (object, ground or backdrop), 0 where
  nothing is behind the object (``background="plain"`` or ``"random"``); ``mask`` is the
  object only.

>>> from sparsepose_lite.world import make_sequence, TRAIN_CATEGORIES
>>> seq = make_sequence(TRAIN_CATEGORIES[0], seed=0, n_frames=100, image_size=64)
>>> seq.render([0, 10, 20])["rgb"].shape
torch.Size([3, 3, 64, 64])

Public API (what the data and model code use):

* ``CATEGORIES``, ``TRAIN_CATEGORIES`` (16), ``TEST_CATEGORIES`` (8, held out)
* ``sample_scene(category, seed, background="world")`` -> :class:`Scene`
* ``sample_orbit(seed, n_frames=100, image_size=128)`` -> :class:`Orbit` ``(K, R, t)``
* ``render(scene, K, R, t, image_size, supersample=1)`` -> ``{"rgb", "mask", "depth"}``
* ``make_sequence(category, seed, n_frames=100, image_size=128, background="world")`` ->
  :class:`Sequence` with ``.render(frame_indices, image_size=None)``

Modules: :mod:`.primitives` (closed-form ray casting), :mod:`.categories` (the categories and
their split), :mod:`.train_shapes` and :mod:`.heldout_shapes` (their shape families),
:mod:`.textures` (photographs and patterns), :mod:`.surroundings` (ground and backdrop),
:mod:`.scene`, :mod:`.orbits`, :mod:`.render`, :mod:`.sequence`, :mod:`.preview` (a PNG grid:
``python -m sparsepose_lite.world.preview --out world.png``).
"""

from .categories import CATEGORIES, TEST_CATEGORIES, TRAIN_CATEGORIES
from .orbits import Orbit, sample_orbit
from .render import render
from .scene import Scene, sample_scene, scene_from_parts
from .sequence import Sequence, make_sequence
from .surroundings import BACKGROUNDS

__all__ = [
    "CATEGORIES",
    "TRAIN_CATEGORIES",
    "TEST_CATEGORIES",
    "BACKGROUNDS",
    "Scene",
    "sample_scene",
    "scene_from_parts",
    "Orbit",
    "sample_orbit",
    "render",
    "Sequence",
    "make_sequence",
]
