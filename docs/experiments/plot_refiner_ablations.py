"""The refiner-ablation figure (15-frame windows).

python docs/experiments/plot_refiner_ablations.py RUNS OUTDIR
"""

import csv
import shutil
import sys
from pathlib import Path

import torch

from sparsepose_lite.figures import read_metrics_csv
from sparsepose_lite.figures.curves import find_ablations, plot_ablations
from sparsepose_lite.train import RunConfig, evaluate_model

runs, out = Path(sys.argv[1]), Path(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
torch.set_num_threads(1)


class Identity(torch.nn.Module):
    def forward(self, images, K, mask, generator=None):
        B, C = mask.shape
        R, t = torch.eye(3).expand(B, C, 3, 3), torch.zeros(B, C, 3)
        return {"R": R, "t": t, "R_init": R, "t_init": t}


floor_csv = out / "identity_floor.csv"
if not floor_csv.exists():
    rows = []
    for C in range(3, 10):
        r = evaluate_model(
            Identity(), RunConfig(eval_sequences=8, eval_views=(C,)), "cpu", frame_window=15
        )
        rows.append(
            {
                "method": "identity",
                "views": C,
                "category": "all (mean of 8)",
                "sequences": 64,
                **{k: r[k] for k in ("rra@10", "rra@15", "rra@30", "cc@0.1", "cc@0.2", "t@0.2")},
            }
        )
    with open(floor_csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
for d in runs.iterdir():
    if (d / "metrics.csv").exists():
        (out / d.name).mkdir(exist_ok=True)
        shutil.copy(d / "metrics.csv", out / d.name / "metrics.csv")
found, missing = find_ablations(out)

fig = plot_ablations(found, missing, read_metrics_csv(floor_csv))
fig.axes[0].set_title("refiner ablations, views within 15-frame windows", fontsize=10)
fig.axes[0].set_ylim(50, 100)
fig.savefig(out / "refiner_ablations_w15.png", dpi=110)
print("missing", missing)
for name, rows in found.items():
    print(name, " ".join(f"{100 * float(r['rra@15']):.1f}" for r in rows))
