"""RRA@15 against the true angle between the two cameras of a pair, per method (log section 14).

    python docs/experiments/angle_breakdown.py EVAL_OUT FIG_OUT [--sequences 3] [--views 5,9]

Runs ``evaluate`` (resumable) on the held-out test root ``data/generated/test`` for the shipped
checkpoint (one pass and synchronised) and the classical baselines, then splits every pair's
relative-rotation error (the RRA metric, an unregistered camera counting as wrong) by the true
angle of the pair with :func:`sparsepose_lite.figures.accuracy_by_angle` (the ``angles``
figure of ``sparsepose-lite figures``). Writes ``FIG_OUT/angle_breakdown.{csv,png}``.
"""

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from sparsepose_lite.evaluate import RECORDS, evaluate, parse_views  # noqa: E402
from sparsepose_lite.figures import accuracy_by_angle, plot_accuracy_by_angle  # noqa: E402
from sparsepose_lite.figures.angles import latest_records  # noqa: E402
from sparsepose_lite.model.inference import SHIPPED_CHECKPOINT  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("eval_out")
p.add_argument("fig_out")
p.add_argument("--data", default="data/generated/test")
p.add_argument("--checkpoint", default=str(SHIPPED_CHECKPOINT))
p.add_argument("--sequences", type=int, default=3)
p.add_argument("--views", default="5,9")
p.add_argument("--methods", default="sparsepose,sparsepose-sync,opencv,colmap,random")
a = p.parse_args()
methods = a.methods.split(",")
evaluate(a.data, methods, parse_views(a.views), a.sequences, a.eval_out, checkpoint=a.checkpoint)
records = [r for r in latest_records(Path(a.eval_out) / RECORDS) if r["method"] in methods]
rows = accuracy_by_angle(records, a.data)
out = Path(a.fig_out)
out.mkdir(parents=True, exist_ok=True)
with open(out / "angle_breakdown.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows({**r, "accuracy": round(r["accuracy"], 4)} for r in rows)
fig = plot_accuracy_by_angle(rows)
fig.axes[0].set_title(
    f"held-out, C = {a.views}, {a.sequences} sequences x 8 categories", fontsize=9
)
fig.savefig(out / "angle_breakdown.png", dpi=130, bbox_inches="tight")
for m in methods:
    print(m.ljust(16), " ".join(f"{100 * r['accuracy']:5.1f}" for r in rows if r["method"] == m))
print("pairs".ljust(16), " ".join(f"{r['pairs']:5d}" for r in rows if r["method"] == methods[0]))
