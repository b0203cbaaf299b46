"""Probes on the frozen model's N_init tokens: is there a more precise relative yaw in them than
the regression reads out, and does a yaw-bin read-out help synchronisation? (log section 16b)

    python docs/experiments/yaw_probe.py MODEL [TRAIN_SEQUENCES]

1. Tokens ``g_i`` (a forward hook on ``T_init``) and the true signed yaw of every view against
   view 0, for ``TRAIN_SEQUENCES`` (default 8000) train-category sequences, C = 5 and 9, whole
   orbit (uniform protocol, seeds 782 / 786).
2. Two probes of the same size on them (2 hidden layers of 256, AdamW 1e-3, 40 epochs):
   regression of (cos, sin) and a 72-bin classifier on the package's soft labels
   (:mod:`sparsepose_lite.model.yaw_head`). Held-out: the fraction within 15 deg by |yaw|.
3. The classifier's angle put into every pass measurement ``M[r, i]`` (about its own axis,
   :func:`apply_yaw`) before :func:`synchronise_rotations`; RRA@15 of one pass and synchronised,
   8 x 8 held-out sequences, C = 3, 5, 9.
"""

import os
import sys
import time

import numpy as np
import torch
from torch import nn

from sparsepose_lite.data.dataset import OnTheFlyDataset, collate
from sparsepose_lite.metrics import pairwise_rotation_errors
from sparsepose_lite.model.inference import load_model
from sparsepose_lite.model.synchronise import reference_gather, synchronise_rotations
from sparsepose_lite.model.yaw_head import apply_yaw, signed_yaw, yaw_from_logits, yaw_soft_labels
from sparsepose_lite.train import heldout_dataset
from sparsepose_lite.train.monitor import to_model_batch

torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))
torch.manual_seed(0)
model = load_model(sys.argv[1]).eval()
n_train = int(sys.argv[2]) if len(sys.argv) > 2 else 8000
store = {}
model.initializer.transformer.register_forward_hook(lambda m, i, o: store.__setitem__("g", o))
NB, EDGES = 72, [0, 20, 40, 60, 90, 120, 150, 181]


def batches(ds):
    for s in range(0, len(ds), 8):
        yield to_model_batch(collate([ds[i] for i in range(s, min(len(ds), s + 8))]), "cpu")


def tokens_and_yaw(ds):
    G, Y, Y_model = [], [], []
    for mb in batches(ds):
        with torch.no_grad():
            out = model(mb["images"], mb["K"], mb["mask"])
        G.append(store["g"][:, 1:].flatten(0, 1))
        Y.append(signed_yaw(mb["R"].float()[:, 1:]).flatten())  # canonical: R_0 = I
        Y_model.append(signed_yaw(out["R_init"][:, 1:]).flatten())
    return torch.cat(G), torch.cat(Y), torch.cat(Y_model)


t0 = time.time()
train_sets = [
    OnTheFlyDataset(
        split="train",
        num_views=C,
        length=n_train // 2,
        mode="eval",
        protocol="uniform",
        seed=777 + C,
    )
    for C in (5, 9)
]
parts = [tokens_and_yaw(ds) for ds in train_sets]
G_tr, Y_tr = torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts])
parts = [tokens_and_yaw(heldout_dataset(C, 8, model.cfg.image_size)) for C in (3, 5, 9)]
G_te, Y_te, Ym_te = (torch.cat([p[k] for p in parts]) for k in range(3))
print(f"tokens: {len(Y_tr)} train pairs, {len(Y_te)} held-out pairs [{time.time() - t0:.0f}s]")


def fit(kind):
    torch.manual_seed(0)
    net = nn.Sequential(
        nn.Linear(G_tr.shape[1], 256),
        nn.GELU(),
        nn.Linear(256, 256),
        nn.GELU(),
        nn.Linear(256, NB if kind == "bins" else 2),
    )
    opt = torch.optim.AdamW(net.parameters(), 1e-3, weight_decay=1e-2)
    soft = yaw_soft_labels(Y_tr, NB, 7.5)
    target = torch.stack([Y_tr.cos(), Y_tr.sin()], -1)
    for _ in range(40):
        perm = torch.randperm(len(Y_tr))
        for i in range(0, len(perm), 512):
            j = perm[i : i + 512]
            o = net(G_tr[j])
            if kind == "bins":
                loss = -(soft[j] * torch.log_softmax(o, -1)).sum(-1).mean()
            else:
                loss = ((o - target[j]) ** 2).sum(-1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    net.eval()
    if kind == "bins":
        return net, lambda G: yaw_from_logits(net(G))
    return net, lambda G: torch.atan2(net(G)[..., 1], net(G)[..., 0])


def by_bin(pred, true):
    err = torch.rad2deg((pred - true + np.pi) % (2 * np.pi) - np.pi).abs()
    a = torch.rad2deg(true).abs()
    cells = [
        100 * (err[(a >= lo) & (a < hi)] < 15).float().mean()
        for lo, hi in zip(EDGES[:-1], EDGES[1:], strict=True)
    ]
    return (
        " ".join(f"{float(c):5.1f}" for c in cells)
        + f" | all {100 * float((err < 15).float().mean()):5.1f}"
    )


print("|yaw| bins (deg):      " + " ".join(f"{lo:>5}" for lo in EDGES[:-1]))
print(f"{'the model itself':<22}", by_bin(Ym_te, Y_te))
decoders = {}
with torch.no_grad():
    for kind in ("regress", "bins"):
        with torch.enable_grad():
            net, decode = fit(kind)
        decoders[kind] = decode
        print(f"{'probe: ' + kind:<22}", by_bin(decode(G_te), Y_te))

# 3. the classifier's angle in every pass measurement, then synchronisation
with torch.no_grad():
    for C in (3, 5, 9):
        gen = torch.Generator().manual_seed(1234 + C)
        scores = {
            "one pass": [],
            "synchronised": [],
            "probe, one pass": [],
            "probe, synchronised": [],
        }
        for mb in batches(heldout_dataset(C, 8, model.cfg.image_size)):
            B = mb["mask"].shape[0]
            bi, gather = reference_gather(mb["mask"])
            out = model(
                mb["images"][bi, gather],
                mb["K"][bi, gather],
                mb["mask"][bi, gather],
                generator=gen,  # the refiner's sample points, seeded
            )
            rows = torch.arange(B * C)[:, None]
            M = out["R"][rows, gather].reshape(B, C, C, 3, 3)
            g = store["g"][rows, gather].reshape(B, C, C, -1)
            free = ~torch.eye(C, dtype=torch.bool).expand(B, C, C)
            Mp = apply_yaw(M.flatten(1, 2), decoders["bins"](g).flatten(1, 2), free.flatten(1, 2))
            Mp = Mp.reshape(B, C, C, 3, 3)
            R_gt = mb["R"].float()
            for name, R in (
                ("one pass", M[:, 0]),
                ("synchronised", synchronise_rotations(M, mb["mask"])),
                ("probe, one pass", Mp[:, 0]),
                ("probe, synchronised", synchronise_rotations(Mp, mb["mask"])),
            ):
                for b in range(B):  # all views are real here (C fixed per set)
                    scores[name].append(pairwise_rotation_errors(R[b], R_gt[b])[0] < 15)
        print(
            f"C={C}: "
            + "  ".join(
                f"{k} {100 * float(torch.cat(v).float().mean()):5.1f}" for k, v in scores.items()
            )
        )
