"""sparsepose-lite: a readable, runnable implementation of SparsePose (Sinha et al., CVPR 2023).

Layers (imports run downward only):

* geometry (bottom): :mod:`sparsepose_lite.rotations`, :mod:`sparsepose_lite.cameras`,
  :mod:`sparsepose_lite.alignment`, :mod:`sparsepose_lite.encoding`,
  :mod:`sparsepose_lite.metrics` -- pure functions, no ``nn.Module``.
* :mod:`sparsepose_lite.world` (synthetic scenes), :mod:`sparsepose_lite.data` (CO3D format,
  datasets), :mod:`sparsepose_lite.model` (the two-stage network and its losses).
* training, evaluation, baselines; then figures and the command line on top.
"""

__version__ = "0.1.0"
