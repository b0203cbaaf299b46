"""Training: ``sparsepose-lite train``, on a CPU by default, on GPUs through ``torchrun`` + DDP.

One run writes, under ``--out RUN``::

    config.json        the run config (model config, optimisation, data, curriculum)
    checkpoint.pt      the latest state: model, optimizer, scheduler, step, RNG states
                       (written atomically; ``--resume`` continues from it)
    model.pt           the latest model alone (what ``load_model`` and ``evaluate`` read)
    metrics.csv        held-out evaluation every ``eval_every`` steps (RRA@15, CC@0.2, ...)
    learning_curve.png held-out RRA@15 against training time
    train_log.csv      training loss every ``log_every`` steps

The loop is the paper's: Adam, lr 1e-4 decayed once by 10x, C drawn uniformly in [3, 9] per
batch, the loss on the initial estimate and on the last refinement step. Aids to learning that
are *departures* from the paper are switches of :class:`RunConfig`, each off in the ``paper``
preset: a curriculum over the baseline (``curriculum``: frames drawn from a window of the orbit
that widens with the steps) and auxiliary losses (see :mod:`sparsepose_lite.model`).

Multi-GPU / multi-node: ``torchrun --nproc_per_node N -m sparsepose_lite.cli train ...``. Each
rank draws its own sequences (the seed is offset by the rank), gradients are averaged by
DistributedDataParallel, only rank 0 writes files. On a CPU the ``gloo`` backend is used, which
is how the tests check it.

The package, bottom to top: :mod:`.config` (the run config, presets, curriculum), :mod:`.monitor`
(held-out evaluation and the learning curve), :mod:`.checkpoint` (saving and resuming the run
folder's state), :mod:`.data` (the training data of a curriculum stage and an epoch's loader),
:mod:`.setup` (processes, device, model, optimiser, resume), :mod:`.loop` (the loop) and
:mod:`.cli`. Beside them, :mod:`.pretrain` pretrains the CNN encoder
(``sparsepose-lite pretrain-encoder``), which a run can then start from, frozen.
"""

from .._lazy import lazy_exports
from .cli import config_from_args, configure_parser, main
from .config import (
    RUN_PRESETS,
    RUN_VERSION,
    RunConfig,
    frame_window_at,
    get_run_preset,
    parse_curriculum,
    widest_window,
    window_label,
)

# The loop and the monitor import torch: they load on first use, so that the command line's
# --help answers without torch.
_LAZY = {
    "NonFiniteLossError": "loop",
    "evaluate_model": "monitor",
    "plot_learning_curve": "monitor",
    "train": "loop",
}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)

__all__ = [
    "RUN_PRESETS",
    "RUN_VERSION",
    "NonFiniteLossError",
    "RunConfig",
    "config_from_args",
    "configure_parser",
    "evaluate_model",
    "frame_window_at",
    "get_run_preset",
    "main",
    "parse_curriculum",
    "plot_learning_curve",
    "train",
    "widest_window",
    "window_label",
]
