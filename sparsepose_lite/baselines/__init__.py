"""Pose methods behind one interface: the floors, OpenCV two-view geometry, COLMAP.

* :mod:`.base` -- :class:`PoseProblem`, :class:`PoseResult`, :class:`PoseMethod` and the
  registry (:func:`get_method`, :func:`register_method`).
* :mod:`.floors` -- ``identity`` and ``random`` (from the camera prior).
* :mod:`.opencv` -- ``opencv``: SIFT, essential matrices, a maximum spanning tree of pairs.
* :mod:`.colmap` -- ``colmap``: pycolmap's incremental SfM with the known intrinsics fixed,
  and the dense-view control.

The learned methods (``sparsepose``, ``init``, ``sparsepose-sync``) register themselves from the
model code.
Importing this package is cheap: cv2 and pycolmap load only when their method is asked for;
:func:`usable_methods` tells which methods this install can run (the ``opencv`` and
``colmap`` extras are optional).
"""

from .base import (
    LAZY_METHODS,
    OPTIONAL_LIBRARIES,
    MethodInfo,
    MethodUnavailable,
    PoseMethod,
    PoseProblem,
    PoseResult,
    available_methods,
    get_method,
    method_info,
    register_method,
    usable_methods,
)

__all__ = [
    "LAZY_METHODS",
    "OPTIONAL_LIBRARIES",
    "MethodInfo",
    "MethodUnavailable",
    "PoseMethod",
    "PoseProblem",
    "PoseResult",
    "available_methods",
    "get_method",
    "method_info",
    "register_method",
    "usable_methods",
]
