"""A refiner run on synchronised poses (log section 10, next steps).

    python docs/experiments/refine_after_sync.py BASE_MODEL REFINER_MODEL

BASE_MODEL gives the reference passes (its own refiner is ignored: the initial estimates are
used); REFINER_MODEL (same encoder and initializer, e.g. a refiner-only fine-tune) refines the
synchronised poses, optionally gated (``refine_gate_deg`` to the nearest camera).
"""

import sys
import time

import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.metrics import aggregate_metrics, camera_metrics
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import synchronise_rotations
from sparsepose_lite.train import RunConfig, heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(1)
base, ref = load_model(sys.argv[1]).eval(), load_model(sys.argv[2]).eval()
cfg = RunConfig()
variants = {"sync": None, "sync+refine": 0.0, "sync+refine gate 30": 30.0, "gate 60": 60.0}


def init_passes(images, K, mask):
    B, C = mask.shape
    Ms, Ts = torch.zeros(B, C, C, 3, 3), torch.zeros(B, C, C, 3)
    for r in range(C):
        p = list(range(C))
        p[0], p[r] = p[r], p[0]
        out = base(images[:, p], K[:, p], mask[:, p])
        Ms[:, r], Ts[:, r] = out["R_init"][:, p], out["t_init"][:, p]
    return Ms, Ts


for window in (15, 40, None):
    tot = {k: [] for k in variants}
    for C in (3, 5, 9):
        ds = heldout_dataset(C, 8, cfg.image_size, frame_window=window)
        n = len(ds)
        recs = {k: [] for k in variants}
        t0 = time.time()
        for start in range(0, n, 8):
            batch = collate([ds[i] for i in range(start, min(n, start + 8))])
            mb = to_model_batch(batch, "cpu")
            with torch.no_grad():
                M, T = init_passes(mb["images"], mb["K"], mb["mask"])
                R = synchronise_rotations(M, mb["mask"])
                t = T[:, 0] + M[:, 0, :, :, 2] - R[..., :, 2]
                fmap, _ = ref.encode(mb["images"], mb["mask"])
                source = ref.refine_source(mb["images"], mb["mask"], fmap)
                poses = {}
                for name, gate in variants.items():
                    if gate is None:
                        poses[name] = (R, t)
                        continue
                    ref.refiner.cfg = ref.cfg.replace(
                        refine_gate_deg=gate, refine_gate_to="nearest"
                    )
                    steps = ref.refiner(
                        source,
                        mb["K"],
                        tuple(mb["images"].shape[-2:]),
                        mb["mask"],
                        R,
                        t,
                        torch.Generator().manual_seed(C),
                    )
                    poses[name] = steps[-1]
            for name, (Rp, tp) in poses.items():
                for b in range(Rp.shape[0]):
                    m = camera_metrics(
                        Rp[b].double(), tp[b].double(), mb["R"][b].double(), mb["t"][b].double()
                    )
                    recs[name].append({"category": batch["category"][b], **m})
        for k, v in recs.items():
            tot[k].append(aggregate_metrics(v)["mean"]["rra@15"])
    print(
        f"window {window or 'whole'}: "
        + "  ".join(f"{k} {100 * sum(v) / len(v):.1f}" for k, v in tot.items()),
        flush=True,
    )
