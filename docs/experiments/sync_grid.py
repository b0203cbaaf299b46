"""python sync_grid.py MODEL WINDOW(0=whole) : pass 0 vs the package's synchronisation (grid)."""

import sys
import time

import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.metrics import aggregate_metrics, camera_metrics
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import all_reference_poses, synchronise_rotations
from sparsepose_lite.train import RunConfig, heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(1)
model = load_model(sys.argv[1]).eval()
window = int(sys.argv[2]) or None
views = tuple(int(c) for c in (sys.argv[3] if len(sys.argv) > 3 else "3,5,9").split(","))
cfg = RunConfig()
grid = {
    "pass0": None,
    "s20p75": (20, 75),
    "s15p60": (15, 60),
    "s30p90": (30, 90),
    "s20p0": (20, 0),
    "s10p45": (10, 45),
}
tot = {k: [] for k in grid}
for C in views:
    ds = heldout_dataset(C, 8, cfg.image_size, frame_window=window)
    n = len(ds)
    gen = torch.Generator().manual_seed(1234 + C)
    recs = {k: [] for k in grid}
    t0 = time.time()
    for start in range(0, n, 8):
        batch = collate([ds[i] for i in range(start, min(n, start + 8))])
        mb = to_model_batch(batch, "cpu")
        with torch.no_grad():
            M, T = all_reference_poses(model, mb["images"], mb["K"], mb["mask"], gen)
        for name, sp in grid.items():
            if sp is None:
                R, t = M[:, 0], T[:, 0]
            else:
                R = synchronise_rotations(M, mb["mask"], sp[0], sp[1])
                t = T[:, 0] + M[:, 0, :, :, 2] - R[..., :, 2]
            for b in range(R.shape[0]):
                m = camera_metrics(
                    R[b].double(), t[b].double(), mb["R"][b].double(), mb["t"][b].double()
                )
                recs[name].append({"category": batch["category"][b], **m})
    parts = []
    for k, v in recs.items():
        a = aggregate_metrics(v)["mean"]
        tot[k].append((a["rra@15"], a["cc@0.2"]))
        parts.append(f"{k} {100 * a['rra@15']:.1f}/{100 * a['cc@0.2']:.1f}")
    print(f"w={window} C={C} ({time.time() - t0:.0f}s): " + "  ".join(parts), flush=True)
print(
    f"w={window} mean: "
    + "  ".join(
        f"{k} {100 * sum(x for x, _ in v) / len(v):.1f}/{100 * sum(y for _, y in v) / len(v):.1f}"
        for k, v in tot.items()
    ),
    flush=True,
)
