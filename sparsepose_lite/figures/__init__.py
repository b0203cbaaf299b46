"""``sparsepose-lite figures``: the paper's figures from what ``evaluate`` wrote.

Example::

    sparsepose-lite figures --results results/eval --out results/figures \\
        --checkpoint runs/quick/model.pt
    sparsepose-lite figures --results results      # a `reproduce` folder: the same, shorter

Every figure is written as PNG and PDF (dpi 100) into ``--out`` (default ``RESULTS/figures``)
with a caption line in ``--out/README.md`` saying which claim of the paper it tests:

==========================  ======================================================  ==========
figure                      what it shows                                           source
==========================  ======================================================  ==========
``rot_trans``               RRA@15, t@0.2, CC@0.2 against C (paper: rot-trans-plot)  metrics.csv
``rot_trans_10_30``         RRA@10, RRA@30, CC@0.1 against C                         metrics.csv
``camera_centers``          centres from above, GT black, prediction red             re-run (*)
``ablations``               RRA@15 against C of each ablation run found (if any)     ablations/
``lstm_steps``              accuracy against the LSTM steps at inference, 0..50      re-run (*)
``timing``                  seconds per C-view sequence, ratio to ``sparsepose``     metrics.csv
``angles``                  RRA@15 of the pairs against their true angle             records (+)
==========================  ======================================================  ==========

(*) These two re-run methods on a few of the same sequences, with exactly the evaluation's
inputs (views, order, crops, seeds: :class:`sparsepose_lite.evaluation.EvaluationProblems`),
where ``records.jsonl`` holds no poses for them (it does for every method since poses were
stored; ``lstm_steps`` always re-runs the checkpoint, with other step counts); the data root is
read from ``RESULTS/evaluate.json``.
(+) From the poses and their ground truth in ``records.jsonl`` (:mod:`~.angles`; no data root
is read); methods whose records predate stored poses and ground truth are listed as missing.
When no record holds them, an ``angles.csv`` that an earlier run wrote in ``--out`` is
redrawn, and the index says so.
What the re-runs (*) computed is cached in ``--out`` (``poses.jsonl``, ``lstm_steps.csv``),
so a second run (or a reader of committed results) needs neither the data nor the checkpoint.
Without a checkpoint and without a cache, the ``lstm_steps`` figure is skipped (the index says
so) and ``camera_centers`` shows only the methods that need no checkpoint.

The floors (``identity``, ``random``) are drawn as dashed lines in every accuracy figure. A
method's line that lies on an earlier one (the initial estimate ``init`` on ``sparsepose``,
when the refiner moves little) is drawn dashed over it with hollow markers, so both show, and
a note under the figure says so (:func:`line_styles`). Without any ablation run the
``ablations`` figure is not drawn; the index says why.
Accuracies are plotted in percent: the line data of a method at C is ``100 *`` the mean over
categories of its ``metrics.csv`` rows (equal to ``summary.json``'s mean).

The package: :mod:`~.curves` (accuracy against C, ablations, LSTM steps), :mod:`~.angles`
(accuracy against the pair's angle), :mod:`~.cameras`
(camera-centre panels), :mod:`~.timing`, :mod:`~.poses` (re-running methods for the poses, and
their caches), :mod:`~.files` (PNG + PDF, ``metrics.csv``), :mod:`~.make`
(:func:`make_figures`, the index) and :mod:`~.cli` (``configure_parser``, ``main``).

>>> rows = [{"method": "identity", "views": 3, "category": "a", "rra@15": 0.5},
...         {"method": "identity", "views": 3, "category": "b", "rra@15": 0.25}]
>>> method_curves(rows, "rra@15")
{'identity': ([3], [37.5])}
"""

from .angles import (
    ANGLE_BINS,
    accuracy_by_angle,
    has_poses,
    pair_errors_by_angle,
    plot_accuracy_by_angle,
    read_angles_csv,
)
from .cameras import aligned_centers, plot_camera_centers
from .cli import configure_parser, main
from .curves import (
    ABLATIONS,
    COINCIDE_POINTS,
    METRICS_MAIN,
    METRICS_OTHER,
    add_notes,
    find_ablations,
    line_styles,
    lstm_steps_curve,
    method_curves,
    metric_label,
    plot_ablations,
    plot_accuracy_vs_views,
    plot_lstm_steps,
)
from .files import DPI, read_metrics_csv, save_figure
from .make import CACHE_KEYS, CAPTIONS, FIGURES, evenly_spread, make_figures, write_index
from .poses import (
    LSTM_STEPS,
    compute_pose_examples,
    lstm_steps_poses,
    lstm_steps_records,
    read_lstm_steps_csv,
)
from .timing import plot_timing, timing_markdown, timing_rows

__all__ = [
    "ANGLE_BINS",
    "accuracy_by_angle",
    "pair_errors_by_angle",
    "plot_accuracy_by_angle",
    "read_angles_csv",
    "ABLATIONS",
    "COINCIDE_POINTS",
    "CACHE_KEYS",
    "CAPTIONS",
    "DPI",
    "FIGURES",
    "LSTM_STEPS",
    "METRICS_MAIN",
    "METRICS_OTHER",
    "add_notes",
    "aligned_centers",
    "compute_pose_examples",
    "configure_parser",
    "evenly_spread",
    "find_ablations",
    "has_poses",
    "line_styles",
    "lstm_steps_curve",
    "lstm_steps_poses",
    "lstm_steps_records",
    "main",
    "make_figures",
    "method_curves",
    "metric_label",
    "plot_ablations",
    "plot_accuracy_vs_views",
    "plot_camera_centers",
    "plot_lstm_steps",
    "plot_timing",
    "read_lstm_steps_csv",
    "read_metrics_csv",
    "save_figure",
    "timing_markdown",
    "timing_rows",
    "write_index",
]
