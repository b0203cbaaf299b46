"""``sparsepose-lite reproduce``: the paper's comparisons, figures and a report, in one command.

Example::

    sparsepose-lite reproduce --quick            # about 10 minutes on 2 CPU cores
    sparsepose-lite reproduce --full             # the whole protocol and the ablations

Steps (each resumes where an interrupted run stopped):

1. **Test set.** If ``--data`` (default ``data/generated/test``, git-ignored) lacks the
   sequences the plan needs, they are generated there (``sparsepose-lite generate --split
   test``: held-out categories, 100-frame orbits at 128 px, seed 0; an existing root keeps its
   own settings and is only completed).
2. **Evaluation** (``sparsepose-lite evaluate``) of the checkpoint (``sparsepose`` and its
   initial estimate ``init``) and the baselines (``identity``, ``random``, ``opencv``,
   ``colmap``) into ``OUT/eval``. A baseline whose library is not installed is skipped, with
   one line saying so, and the report lists it.
3. **Ablations** (``--full`` only; :mod:`~.ablations`): each switch of
   :data:`sparsepose_lite.figures.ABLATIONS` as a fine-tune from a shared trunk: the
   checkpoint's encoder and initializer, frozen, under a fresh refiner with the switch,
   trained alone for 600 steps (``--ablation-steps``) with the views of the checkpoint's run
   config and the paper's loss (the adaptive robust kernel; the plain loss in (6)). (1), the
   initial pose alone, is the checkpoint's own initial estimate. Each is evaluated like the
   checkpoint into ``OUT/ablations/NAME``. The paper trains each variant end to end; here
   only the part the variant changes is trained again.
4. **Novel views** (``--full`` only; ``sparsepose-lite nvs``, :mod:`sparsepose_lite.nvs`):
   a voxel field fit from ``gt``'s and each method's cameras (but ``random``'s) on 3
   sequences at C = 3 and 9, scored on held-out frames, into ``OUT/nvs``.
5. **Figures** (``sparsepose-lite figures``) into ``OUT/figures``.
6. **Report**: ``OUT/REPORT.md`` with the plan, the command, the machine, the tables, the
   figures, the targets checked, and the time of each step.

The quick plan: every held-out category, 1 sequence each, C in {3, 5, 7, 9}; the camera-centre
figure on 2 sequences at C = 3 and 9; the LSTM-steps curve on C = 3, 6, 9. The full plan: 13
sequences per category (8 categories: 104 sequences per C, at least 100), C = 3..9, the
six refiner runs of the ablations and the novel-view fits: hours on 2 CPU cores (measured: the
quick plan took about 4 minutes with the CPU shared; COLMAP and OpenCV take about 5 s per
9-view sequence there; a novel-view fit about a minute; an ablation's 600 refiner steps about
10 minutes on 1 thread).

The package: :mod:`~.plan` (:class:`Plan`, :func:`make_plan`), :mod:`~.run` (the steps,
:func:`reproduce`), :mod:`~.report` (``REPORT.md``) and :mod:`~.cli`.
"""

from .._lazy import lazy_exports
from .cli import configure_parser, main
from .plan import (
    DEFAULT_CHECKPOINT,
    DEFAULT_DATA,
    DEFAULT_OUT,
    GENERATE_SETTINGS,
    Plan,
    check_checkpoint,
    default_methods,
    make_plan,
)

# The steps and the report import torch: they load on first use, so that the command line's
# --help answers without torch.
_LAZY = {
    "base_run_config": "ablations",
    "check_targets": "report",
    "ensure_test_set": "run",
    "machine_info": "report",
    "reproduce": "run",
    "run_ablations": "ablations",
    "write_report": "report",
}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)

__all__ = [
    "DEFAULT_CHECKPOINT",
    "DEFAULT_DATA",
    "DEFAULT_OUT",
    "GENERATE_SETTINGS",
    "Plan",
    "base_run_config",
    "check_checkpoint",
    "check_targets",
    "configure_parser",
    "default_methods",
    "ensure_test_set",
    "machine_info",
    "main",
    "make_plan",
    "reproduce",
    "run_ablations",
    "write_report",
]
