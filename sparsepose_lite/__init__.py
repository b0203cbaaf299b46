"""sparsepose-lite: a readable, runnable implementation of SparsePose (Sinha et al., CVPR 2023).

Layers (imports run downward only):

* geometry (bottom): :mod:`sparsepose_lite.rotations`, :mod:`sparsepose_lite.cameras`,
  :mod:`sparsepose_lite.camera_conversions`, :mod:`sparsepose_lite.alignment`,
  :mod:`sparsepose_lite.encoding`, :mod:`sparsepose_lite.metrics` -- pure functions, no
  ``nn.Module``; beside them utility modules :mod:`sparsepose_lite.files` (atomic writes, records),
  :mod:`sparsepose_lite.folders` (the commands' output folders) and ``_checks`` (argument
  checks).
* blocks: :mod:`sparsepose_lite.world` (synthetic scenes), :mod:`sparsepose_lite.data` (CO3D
  format, datasets, crops), :mod:`sparsepose_lite.search` (the ground yaw search's networks
  and solvers), :mod:`sparsepose_lite.model` (the two-stage network, its losses, inference).
* training and scoring: :mod:`sparsepose_lite.train`, :mod:`sparsepose_lite.baselines`,
  :mod:`sparsepose_lite.evaluation`.
* applications: :mod:`sparsepose_lite.figures`, :mod:`sparsepose_lite.nvs` (novel views),
  :mod:`sparsepose_lite.predict` (your own photos), :mod:`sparsepose_lite.reproduce` (the
  main job); then :mod:`sparsepose_lite.cli` on top.
"""

import os as _os

# OpenMP threads that spin while waiting make torch's 2-thread CPU kernels 5-15x slower when
# another process shares the cores (measured: 140 vs 1390 images/s rendering at 64^2). It only
# takes effect if set before torch is first imported; a user's own setting wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
