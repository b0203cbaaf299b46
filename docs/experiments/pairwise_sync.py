"""Synchronisation from two-view passes instead of C-view passes (log section 10).

    python docs/experiments/pairwise_sync.py MODEL [WINDOW]

Each ordered pair (r, i) is run alone (C = 2, view r as the reference) and measures
``M[r, i]``; the same solver then synchronises. Compared with the package's C-view passes.
"""

import sys

import torch

from sparsepose_lite.data.dataset import collate
from sparsepose_lite.metrics import aggregate_metrics, camera_metrics
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import all_reference_poses, synchronise_rotations
from sparsepose_lite.train import RunConfig, heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(2)
model = load_model(sys.argv[1]).eval()
window = int(sys.argv[2]) if len(sys.argv) > 2 and sys.argv[2] != "0" else None
cfg = RunConfig()


def pair_measurements(images, K, mask):
    B, C = mask.shape
    M = torch.eye(3).repeat(B, C, C, 1, 1)
    pairs = [(r, i) for r in range(C) for i in range(C) if r != i]
    idx = torch.tensor(pairs)  # (P, 2)
    imgs = images[:, idx].flatten(0, 1)  # (B * P, 2, 3, H, W)
    Ks = K[:, idx].flatten(0, 1)
    out = model(imgs, Ks, torch.ones(imgs.shape[:2], dtype=torch.bool))
    R = out["R"][:, 1].reshape(B, len(pairs), 3, 3)
    for p, (r, i) in enumerate(pairs):
        M[:, r, i] = R[:, p]
    return M


for C in (3, 5, 9):
    ds = heldout_dataset(C, 8, cfg.image_size, frame_window=window)
    n = len(ds)
    recs = {"one pass": [], "C-view passes": [], "two-view passes": [], "both": []}
    for start in range(0, n, 8):
        batch = collate([ds[i] for i in range(start, min(n, start + 8))])
        mb = to_model_batch(batch, "cpu")
        with torch.no_grad():
            M, T = all_reference_poses(model, mb["images"], mb["K"], mb["mask"])
            M2 = pair_measurements(mb["images"], mb["K"], mb["mask"])
        from sparsepose_lite.model.synchronise import project_to_rotation

        poses = {
            "one pass": M[:, 0],
            "C-view passes": synchronise_rotations(M, mb["mask"]),
            "two-view passes": synchronise_rotations(M2, mb["mask"]),
            "both": synchronise_rotations(project_to_rotation(M + M2), mb["mask"]),
        }
        for name, R in poses.items():
            t = T[:, 0] + M[:, 0, :, :, 2] - R[..., :, 2]
            for b in range(R.shape[0]):
                m = camera_metrics(
                    R[b].double(), t[b].double(), mb["R"][b].double(), mb["t"][b].double()
                )
                recs[name].append({"category": batch["category"][b], **m})
    print(
        f"window {window or 'whole'} C={C}: "
        + "  ".join(
            f"{k} {100 * aggregate_metrics(v)['mean']['rra@15']:.1f}" for k, v in recs.items()
        ),
        flush=True,
    )
