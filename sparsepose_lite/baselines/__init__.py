"""Pose methods behind one interface: the floors, OpenCV two-view geometry, COLMAP.

* :mod:`.registry` -- the one list of methods (:class:`MethodInfo`: name, checkpoint, kind,
  search stage, colour, label, description, optional library, default commands).
* :mod:`.base` -- :class:`PoseProblem`, :class:`PoseResult`, :class:`PoseMethod` and the
  registry's builders (:func:`get_method`, :func:`register_method`).
* :mod:`.floors` -- ``identity`` and ``random`` (from the camera prior).
* :mod:`.opencv` -- ``opencv``: SIFT, essential matrices, a maximum spanning tree of pairs.
* :mod:`.colmap` -- ``colmap``: pycolmap's incremental SfM with the known intrinsics fixed,
  and the dense-view control.
* :mod:`.learned` -- the learned methods (``sparsepose``, ``init``, ``sparsepose-sync``,
  ``search``, ``sparsepose-search``).

Importing this package is cheap (names are imported on first use; torch with :mod:`.base`):
cv2 and pycolmap load only when their method is asked for; :func:`usable_methods` tells which
methods this install can run (the ``opencv`` and ``colmap`` extras are optional).
"""

from __future__ import annotations

from .._lazy import lazy_exports

_LAZY = {
    "MethodInfo": "registry",
    "default_methods": "registry",
    "floor_methods": "registry",
    "method_spec": "registry",
    "optional_libraries": "registry",
    "registered_methods": "registry",
    "search_methods": "registry",
    "MethodUnavailable": "base",
    "NonFinitePoses": "base",
    "PoseMethod": "base",
    "PoseProblem": "base",
    "PoseResult": "base",
    "available_methods": "base",
    "get_method": "base",
    "method_info": "base",
    "register_method": "base",
    "usable_methods": "base",
    "without_search_methods": "base",
}

__all__ = sorted(_LAZY)
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
