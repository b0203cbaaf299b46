"""Window evaluation of a model under refiner gates: python gate_eval.py MODEL OUT.csv"""

import csv
import sys
import time

import torch

from sparsepose_lite.model.inference import load_model
from sparsepose_lite.train import RunConfig, evaluate_model

torch.set_num_threads(1)
path, out = sys.argv[1], sys.argv[2]
gates = [
    (0.0, "reference"),
    (20.0, "reference"),
    (35.0, "reference"),
    (60.0, "reference"),
    (20.0, "nearest"),
    (35.0, "nearest"),
    (60.0, "nearest"),
]
windows = [15, 40, None]
rows = []
model = load_model(path)
base = model.cfg
for w in windows:
    for deg, to in gates:
        cfg = base.replace(refine_gate_deg=deg, refine_gate_to=to)
        model.cfg = model.refiner.cfg = cfg
        t0 = time.time()
        m = evaluate_model(
            model, RunConfig(eval_sequences=8, eval_views=(3, 5, 9)), "cpu", frame_window=w
        )
        row = dict(
            window=w or 0,
            gate=deg,
            to=to,
            rra15=round(100 * m["rra@15"], 1),
            init_rra15=round(100 * m["init_rra@15"], 1),
            cc02=round(100 * m["cc@0.2"], 1),
            init_cc02=round(100 * m["init_cc@0.2"], 1),
            s=round(time.time() - t0),
        )
        print(row, flush=True)
        rows.append(row)
with open(out, "w", newline="") as f:
    wr = csv.DictWriter(f, fieldnames=list(rows[0]))
    wr.writeheader()
    wr.writerows(rows)
