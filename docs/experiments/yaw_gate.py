"""The yaw head's angle only where it predicts a short turn, the regression's elsewhere (log 16c).

    python docs/experiments/yaw_gate.py MODEL

MODEL has a yaw head (``yaw_bins``). For every pass measurement (initial estimates, all C
references) the head's angle is used where its own |yaw| is below a threshold, the raw regression
elsewhere; one pass and synchronised RRA@15, held-out, whole orbit, 8 x 8 x C = 3, 5, 9.
"""

import os
import sys

import numpy as np
import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.metrics import pairwise_rotation_errors
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import reference_gather, synchronise_rotations
from sparsepose_lite.model.yaw_head import apply_yaw, yaw_from_logits
from sparsepose_lite.train import heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))
model = load_model(sys.argv[1]).eval()
if model.yaw_head is None:
    sys.exit(f"{sys.argv[1]}: this model has no yaw head (yaw_bins = 0)")
thresholds = [0, 60, 75, 90, 120, 181]  # 0: the regression alone; 181: the head everywhere
scores = {(t, k): [] for t in thresholds for k in ("one pass", "synchronised")}
for C in (3, 5, 9):
    for mb in (
        to_model_batch(collate([ds[i] for i in range(s, min(len(ds), s + 8))]), "cpu")
        for ds in [heldout_dataset(C, 8, model.cfg.image_size)]
        for s in range(0, len(ds), 8)
    ):
        B = mb["mask"].shape[0]
        bi, gather = reference_gather(mb["mask"])
        with torch.no_grad():
            out = model(mb["images"][bi, gather], mb["K"][bi, gather], mb["mask"][bi, gather])
        rows = torch.arange(B * C)[:, None]
        raw = out["R_init_raw"][rows, gather].reshape(B, C, C, 3, 3)
        yaw = yaw_from_logits(out["yaw_logits"])[rows, gather].reshape(B, C, C)
        free = ~torch.eye(C, dtype=torch.bool).expand(B, C, C)
        head = apply_yaw(raw.flatten(1, 2), yaw.flatten(1, 2), free.flatten(1, 2))
        head = head.reshape(B, C, C, 3, 3)
        for t in thresholds:
            M = torch.where((yaw.abs() < np.deg2rad(t))[..., None, None], head, raw)
            for name, X in (
                ("one pass", M[:, 0]),
                ("synchronised", synchronise_rotations(M, mb["mask"])),
            ):
                for b in range(B):
                    err = pairwise_rotation_errors(X[b], mb["R"][b].float())[0]
                    scores[(t, name)].append(float((err < 15).float().mean()))
for t in thresholds:
    print(
        f"head where |yaw| < {t:3d} deg: one pass {100 * np.mean(scores[(t, 'one pass')]):5.1f} %"
        f"  synchronised {100 * np.mean(scores[(t, 'synchronised')]):5.1f} %"
    )
