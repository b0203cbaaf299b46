"""The training part of ``device_session.sh``: a time-boxed fine-tune, then the 10x decay, then a
float16 export small enough to come back from the device machine.

    python docs/gpu/train_on_gpu.py RUN_DIR EXPORT.pt [--init MODEL] [--image-size 128]
        [--batch-size 16] [--workers 14] [--minutes 6] [--decay-steps 600]
        [--mix 6+40+0+0] [--lr 1e-4] [--device cuda]

The recipe is section 15's W (the shipped weights, larger input, T's mix), with the larger
input and the steps a GPU affords; ``--device cpu --minutes 0.2`` is a dry run of the script.
Judge the result by the 60-90 deg bin of ``docs/experiments/accuracy_by_angle.py``.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import torch

from sparsepose_lite.model.inference import load_model, save_model
from sparsepose_lite.train import get_run_preset, train

p = argparse.ArgumentParser()
p.add_argument("run_dir")
p.add_argument("export")
p.add_argument("--init", default="sparsepose_lite/checkpoints/sparsepose-quick.pt")
p.add_argument("--image-size", type=int, default=128)
p.add_argument("--batch-size", type=int, default=16)
p.add_argument("--workers", type=int, default=14)
p.add_argument("--minutes", type=float, default=6.0)
p.add_argument("--decay-steps", type=int, default=600)
p.add_argument("--mix", default="6+40+0+0")
p.add_argument("--lr", type=float, default=1e-4)
p.add_argument("--device", default="cuda", choices=["cuda", "cpu"])
a = p.parse_args()
if a.device == "cuda" and not torch.cuda.is_available():
    sys.exit("train_on_gpu.py: no CUDA device here (use --device cpu for a dry run)")
torch.backends.cuda.matmul.allow_tf32 = torch.backends.cudnn.allow_tf32 = True

run = Path(a.run_dir)
run.mkdir(parents=True, exist_ok=True)
init = run / "init.pt"
if not init.exists():  # the same weights in a model with the new input side
    cmd = ["docs/experiments/convert.py", a.init, str(init), f"image_size={a.image_size}"]
    subprocess.run([sys.executable, *cmd], check=True)
mix = tuple(int(v) for v in a.mix.split("+"))


def stage(out: Path, init_from: str, lr: float, steps: int, minutes: float | None):
    cfg = get_run_preset(
        "quick",
        model_overrides={"encoder_input": "paired", "robust_loss": False},
        steps=steps,
        lr=lr,
        lr_decay_step=steps,
        curriculum=((0, mix),),
        image_size=a.image_size,
        batch_size=a.batch_size,
        num_workers=a.workers,
        init_from=init_from,
        eval_every=500,
        checkpoint_every=500,
    )
    t0 = time.time()
    result = train(cfg, out, device=a.device, max_minutes=minutes, progress=False)
    print(f"{out.name}: {result['step']} steps in {(time.time() - t0) / 60:.1f} min", flush=True)
    return result


main = stage(run / "main", str(init), a.lr, 1_000_000, a.minutes)
decay = stage(run / "decay", str(run / "main" / "model.pt"), a.lr / 10, a.decay_steps, None)
state = torch.load(run / "decay" / "model.pt", weights_only=True, map_location="cpu")
save_model(
    load_model(run / "decay" / "model.pt"),
    a.export,
    half=True,
    step=state["step"],
    run_config=state["run_config"],
    train_seconds=state["train_seconds"],
)
summary = {
    "device": torch.cuda.get_device_name() if a.device == "cuda" else "cpu",
    "main_steps": main["step"],
    "decay_steps": decay["step"],
    "last_eval": decay.get("last_eval"),
    "args": vars(a),
}
Path(a.export).with_suffix(".json").write_text(json.dumps(summary, indent=1, default=str))
print(json.dumps(summary, default=str))
