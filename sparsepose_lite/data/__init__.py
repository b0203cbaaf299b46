"""Data: CO3D's on-disk format, the ``generate`` command and the C-view datasets.

* :mod:`sparsepose_lite.data.co3d` -- CO3D v2's layout, read (validated, cameras converted to
  OpenCV); it re-exports the schema and the file encodings.
* :mod:`sparsepose_lite.data.annotations` -- CO3D's annotation schema, made and parsed.
* :mod:`sparsepose_lite.data.encodings` -- CO3D's ``.jgz``, image, mask and depth encodings
  (re-exported by ``co3d``; neither imports torch at import time).
* :mod:`sparsepose_lite.data.generate` -- ``sparsepose-lite generate``: the synthetic world to
  disk in that format, reproducibly and resumably (:mod:`~sparsepose_lite.data.sequence_writer`
  writes one sequence).
* :mod:`sparsepose_lite.data.dataset` -- :class:`CO3DDataset` (any CO3D-format root),
  :class:`OnTheFlyDataset` (rendered in memory), sampling protocols, :func:`collate` and
  :func:`to_model_batch`.
* :mod:`sparsepose_lite.data.crops` -- the square crops around the object and their intrinsics.
* :mod:`sparsepose_lite.data.heldout` -- :func:`heldout_dataset`, the world's fixed held-out
  set that training's evaluation scores.
* :mod:`sparsepose_lite.data.windows` -- frame windows (views from w consecutive orbit
  frames; ``None``, the whole orbit) and :func:`~sparsepose_lite.data.windows.
  check_frame_window`.

Names are imported lazily so that ``import sparsepose_lite.data`` (and the CLI) stay fast.
"""

from __future__ import annotations

from .._lazy import lazy_exports

_LAZY = {
    "CO3DDataset": "dataset",
    "OnTheFlyDataset": "dataset",
    "collate": "dataset",
    "heldout_dataset": "heldout",
    "to_model_batch": "dataset",
    "sample_frame_indices": "dataset",
    "load_category": "co3d",
    "list_categories": "co3d",
}

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
