"""python window_eval.py MODEL : RRA@15 / CC@0.2 by window, one pass and synchronised."""

import sys
import time

import torch

from sparsepose_lite.model.inference import load_model
from sparsepose_lite.train import RunConfig, evaluate_model

torch.set_num_threads(int(sys.argv[2]) if len(sys.argv) > 2 else 1)
m = load_model(sys.argv[1])
for w in (6, 15, 40, None):
    t0 = time.time()
    r = evaluate_model(
        m,
        RunConfig(eval_sequences=8, eval_views=(3, 5, 9)),
        "cpu",
        frame_window=w,
        synchronise=True,
    )
    pct = {k: 100 * v for k, v in r.items()}
    print(
        f"window {w or 'whole'}: RRA@10 {pct['rra@10']:.1f} RRA@15 {pct['rra@15']:.1f} "
        f"RRA@30 {pct['rra@30']:.1f} CC@0.2 {pct['cc@0.2']:.1f} init {pct['init_rra@15']:.1f} "
        f"| sync RRA@15 {pct['sync_rra@15']:.1f} CC@0.2 {pct['sync_cc@0.2']:.1f} "
        f"C=9 {pct['sync_rra@15/C=9']:.1f} [{time.time() - t0:.0f}s]",
        flush=True,
    )
