"""Novel-view synthesis from each method's cameras: ``sparsepose-lite nvs``, the paper's
few-view reconstruction comparison (its Table 2 and novel-view figures) at laptop scale.

Example::

    sparsepose-lite nvs --data data/generated/test --views 3,9 --sequences 3 --out results/nvs

The protocol, for each (method, C, sequence):

* **Inputs** -- the C views ``evaluate`` gives every method (:mod:`sparsepose_lite.evaluation`'s
  problems: the same frames in the same order), and the method's poses of them exactly as
  ``evaluate`` computes and scores them (``gt``: the true cameras, the upper bound;
  ``identity``: every camera at one pose, "BARF alone" in the paper).
* **Images** -- the dataset's object-centred square crops at ``--image-size`` (64) with their
  masks and crop intrinsics, composited on white (the background of CO3D's few-view
  benchmarks).
* **Fit** -- a dense voxel field of density and colour (:mod:`~.field`; why a grid, there)
  fit with BARF-style joint pose refinement and a coarse-to-fine grid (:mod:`~.fit`; the
  frames, alignments and departures from BARF, there). Unregistered cameras are left out of
  the fit; a method that registers fewer than 2 starts every camera from the identity rule.
* **Score** -- ``--heldout`` frames of the same orbit that are not inputs, rendered from the
  field at their true cameras carried into the field's frame, against their masked truth:
  PSNR and SSIM (scikit-image). LPIPS is not computed (it needs network weights).

*Departures from the paper*: NeRFormer (a generalisable renderer trained on CO3D) and BARF's
MLP are replaced by a per-scene voxel grid, and no test-time pose optimisation is done.

Outputs in ``--out``: ``nvs.json`` (the settings; a rerun with other ones is refused),
``records.jsonl`` (one line per task, appended as each finishes: a rerun skips them),
``renders/`` (the held-out renders of each task and the truth, PNG), ``nvs.csv`` (one row per
method, C and sequence: ``psnr``, ``ssim``, ``seconds``, the start's and the refined cameras'
pose accuracy) and ``nvs.png``/``.pdf``. Modules: :mod:`~.field`, :mod:`~.fit`,
:mod:`~.methods`, :mod:`~.run` (:func:`~.run.novel_views`), :mod:`~.report`, :mod:`~.cli`. Only
the command line is imported here, so the ``sparsepose-lite`` command starts without torch.
"""

from __future__ import annotations

from .cli import configure_parser, main

__all__ = ["configure_parser", "main"]
