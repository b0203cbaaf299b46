"""Reference solutions of notebook 07's exercises (read by ``sparsepose_lite.exercises``)."""

import numpy as np

from sparsepose_lite.metrics import camera_metrics
from sparsepose_lite.model.synchronise import synchronise_rotations


def ablation(M, batch, sync):
    """Exercise 1: the synchronisation without its prior, and without its robust weight."""
    out = {}
    for name, kw in (("no prior", {"prior_deg": 0}), ("no robust weight", {"sigma_deg": 0})):
        R = synchronise_rotations(M, batch["mask"], **kw)
        rra = [
            camera_metrics(R[b], sync["t"][b], batch["R"][b], batch["t"][b])["rra@15"]
            for b in range(len(R))
        ]
        out[name] = float(np.mean(rra))
    return out


def gain_by_C(heldout_metrics, pose_sets, image_size):
    """Exercise 2: synchronised minus one-pass RRA@15 at C = 3 and 9."""
    r = heldout_metrics(pose_sets, views=(3, 9), sequences=1, image_size=image_size, seed=11)
    return {C: r[f"sync_rra@15/C={C}"] - r[f"one_rra@15/C={C}"] for C in (3, 9)}
