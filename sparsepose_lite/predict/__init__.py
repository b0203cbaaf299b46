"""Poses for your own photos: ``sparsepose-lite predict`` and :func:`predict_folder`.

Example::

    sparsepose-lite predict photos/ --fov 60 --out poses/
    sparsepose-lite predict photos/ --method colmap --out poses-colmap/   # to compare

and in Python::

    from sparsepose_lite.predict import predict_folder
    poses = predict_folder("photos/", fov=60.0, out="poses/")
    poses.cameras[0].file, poses.cameras[0].K, poses.cameras[0].R, poses.cameras[0].t

What it does, in order:

1. Reads 2 to 16 photos of one object (:mod:`~.photos`: JPEG or PNG of any size, a folder's
   sorted by name; RGB, grayscale or RGBA converted to RGB; photos longer than 2048 px
   downscaled first). Photos of different sizes are allowed: each has its own ``K``.
2. Finds each photo's ``K`` (:mod:`~.intrinsics`): ``--intrinsics``, ``--focal-px`` or
   ``--fov`` for all, else its EXIF; with neither it refuses, suggesting ``--fov``.
3. Gives the method (any of ``evaluate``'s, by the registry:
   :func:`sparsepose_lite.baselines.get_method`) what it wants (:mod:`~.views`): square crops
   around the object for the learned methods (from ``--masks``, or the centred square, a
   guess), full frames for the classical ones, ``K`` following every crop and resize exactly.
4. Reports each photo's pose with its own ``K`` (:class:`~.poses.PredictedPoses`) and writes
   (:mod:`~.exports`) ``cameras.json``, a COLMAP text model, nerfstudio's ``transforms.json``
   and ``cameras.png`` (:mod:`~.picture`).

Every guess and note is one line (a warning; the command prints each as one line) and is
recorded in ``cameras.json``. Bad input is one line naming the problem and the fix (exit
code 2 from the command); nothing is written then.

Names other than the command line's are imported lazily, so that the ``sparsepose-lite``
command starts without torch.
"""

from __future__ import annotations

from .._lazy import lazy_exports
from .cli import DEFAULT_METHOD, configure_parser, main

_LAZY = {
    "EXPORTS": "exports",
    "PhotoCamera": "poses",
    "PredictedPoses": "poses",
    "predict_folder": "run",
    "write_exports": "exports",
}

__all__ = ["DEFAULT_METHOD", "configure_parser", "main", *sorted(_LAZY)]
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
