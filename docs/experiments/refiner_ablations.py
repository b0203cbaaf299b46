"""The paper's ablations where the refiner matters: refiner-only fine-tunes of the shipped
checkpoint's fp32 weights (fresh refiner each), 600 steps on 15-frame windows, evaluated on
15-frame windows at C = 3..9. python refiner_ablations.py OUTDIR [SOURCE_MODEL]"""

import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import torch

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
py = ".venv/bin/python"
cli = ".venv/bin/sparsepose-lite"
SRC = (
    sys.argv[2] if len(sys.argv) > 2 else "runs/S2_lr_decay/model.pt"
)  # fp32 weights of the shipped file
robust = ["robust_loss=true", "robust_scale_init=auto"]
runs = {
    "full": robust,
    "no_resampling": robust + ["resample_points=false"],
    "mlp": robust + ["refine_recurrence=mlp"],
    "no_posenc": robust + ["refine_positional_encoding=raw"],
    "rgb": robust + ["refine_features=rgb"],
    "no_robust": ["robust_loss=false"],
    "init_only": None,
}
env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
for name, sets in runs.items():
    d = out / name
    if (d / "metrics.csv").exists():
        continue
    d.mkdir(exist_ok=True)
    t0 = time.time()
    if sets is None:
        model_path = SRC
    else:
        init = d / "init.pt"
        subprocess.run(
            [
                py,
                "docs/experiments/convert.py",
                SRC,
                str(init),
                "--fresh-refiner",
                "loss_on_all_steps=true",
                *sets,
            ],
            check=True,
            env=env,
        )
        cmd = [
            cli,
            "train",
            "--preset",
            "quick",
            "--out",
            str(d / "run"),
            "--init-from",
            str(init),
            "--set",
            "encoder_input=paired",
            "--set",
            "loss_on_all_steps=true",
            *sum((["--set", s] for s in sets), []),
            "--train-only",
            "refiner",
            "--curriculum",
            "0:15",
            "--lr",
            "1e-3",
            "--steps",
            "600",
            "--max-minutes",
            "15",
            "--no-progress",
        ]
        if (d / "run" / "checkpoint.pt").exists():
            cmd.append("--resume")
        subprocess.run(
            cmd, check=True, env=env, stdout=open(d / "train.log", "a"), stderr=subprocess.STDOUT
        )
        model_path = d / "run" / "model.pt"
    torch.set_num_threads(1)
    from sparsepose_lite.model.inference import load_model
    from sparsepose_lite.train import RunConfig, evaluate_model

    model = load_model(model_path)
    rows = []
    for C in range(3, 10):
        r = evaluate_model(
            model, RunConfig(eval_sequences=8, eval_views=(C,)), "cpu", frame_window=15
        )
        prefix = "init_" if name == "init_only" else ""
        rows.append(
            {
                "method": "sparsepose",
                "views": C,
                "category": "all (mean of 8)",
                "sequences": 64,
                **{
                    k: r[f"{prefix}{k}"]
                    for k in ("rra@10", "rra@15", "rra@30", "cc@0.1", "cc@0.2", "t@0.2")
                },
                "init_rra@15": r["init_rra@15"],
            }
        )
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(
        name,
        f"{time.time() - t0:.0f}s",
        " ".join(f"{100 * r['rra@15']:.1f}" for r in rows),
        "| init",
        " ".join(f"{100 * r['init_rra@15']:.1f}" for r in rows),
        flush=True,
    )
