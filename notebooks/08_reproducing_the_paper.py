# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 08 · Reproducing the paper
#
# SparsePose's paper argues with six figures and a table: accuracy against the number of
# views, at three thresholds; the cameras drawn from above; the LSTM's number of steps; the
# ablations; the timing; and novel views rendered with the predicted cameras. This notebook
# sets each of them beside what this package measures, says what matches and what does not,
# and why, and ends by remaking the figures on the committed sample.
#
# **What you will learn**
#
# 1. What the paper reports, figure by figure, and what the package's two evaluation
#    protocols (`results/` and `results/full/`) measure in its place.
# 2. How to read each of our figures against the paper's claim, with the numbers computed
#    from whatever the results folders hold.
# 3. Why this package's model does not reach the paper's numbers, and which claims still
#    hold.
# 4. How to evaluate a few methods and draw every figure yourself (`evaluate`, then the
#    functions of `sparsepose_lite.figures`).
#
# The numbers below are read from the committed results when the notebook runs; the text
# says what they showed when it was written. Everything runs in about a minute on a CPU.

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Image, display

from sparsepose_lite import figures as fg
from sparsepose_lite.baselines import floor_methods, method_info
from sparsepose_lite.evaluation import evaluate
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.files import number, read_csv, read_json, read_jsonl
from sparsepose_lite.model import load_model, shipped_checkpoint
from sparsepose_lite.nvs.report import method_means
from sparsepose_lite.world import TEST_CATEGORIES

plt.rcParams["figure.dpi"] = 80
REPO = Path("..").resolve()  # the notebooks run from notebooks/ in the repository
PROTOCOLS = {"quick": REPO / "results", "full": REPO / "results/full"}

# %% [markdown]
# > **Departures from the paper.** Every learned number here comes from the shipped
# > checkpoint (or from methods built on it): paired input (each view stacked with the
# > reference view), the robust loss off, a 64-pixel CNN instead of DINO ViT-B/8, P = 64
# > points and T = 4 steps instead of 1,000 and 10, and the initial translation read as an
# > offset from a camera looking at the canonical centre. It was trained for about two hours
# > on a 2-core CPU, on a synthetic world instead of CO3D. Notebook 00 checks each departure
# > against the checkpoint's config; the model card says how it was trained. Two methods
# > depart further: `search` finds the initial poses from the ground each view sees instead of
# > the regression (the checkpoint's search stage, `sparsepose_lite.search`), and
# > `sparsepose-search` runs SparsePose's refiner from them.

# %% [markdown]
# ## 1. The protocols
#
# **The paper**: CO3D, 30 training and 20 test categories; for each C = 3..9, 100 test
# sequences per category, C frames drawn with RelPose's uniform protocol (spread over the
# video); ground truth from COLMAP on the dense video; the model trained for 3 days on two
# GPUs.
#
# **This package**: the synthetic world of notebook 02, 16 training and 8 held-out
# categories, the same uniform protocol on 100-frame orbits, exact ground truth. Two
# committed evaluations: the quick one (`reproduce --quick`, one sequence per held-out
# category) and the full one (`reproduce --full`, thirteen). The held-out sequences are held
# out from training only: they also served the research log's choices (there is no separate
# validation split). What they hold:

# %%
runs = {}
for name, folder in PROTOCOLS.items():
    summary = read_json(folder / "eval/summary.json")
    rows = fg.read_metrics_csv(folder / "eval/metrics.csv")
    runs[name] = {"folder": folder, "summary": summary, "rows": rows}
    views = summary["views"]
    per_c = summary["results"][summary["methods"][0]][str(views[0])]["sequences"]
    print(f"{name:5s}: {', '.join(summary['methods'])}\n       C = {views}, {per_c} per C")


def learned_method(method):
    """Whether a method is learned (needs a checkpoint); classical ones may be uninstalled."""
    try:
        return method_info(method).needs_checkpoint
    except ValueError:
        return False


full = runs["full"]
methods = full["summary"]["methods"]
ours = [m for m in methods if learned_method(m)]
classical = [m for m in methods if m not in floor_methods() and not learned_method(m)]
print("learned:", ours, " classical:", classical, " floors:", list(floor_methods()))

# %% [markdown]
# ## 2. Accuracy against the number of views (the paper's main figure)
#
# **The paper**: RRA@15 and the translation accuracy t@0.2 (within 20 % of the scene's scale)
# against C. "65–80 %" of SparsePose's cameras are within the thresholds, against "20–40 %"
# for COLMAP, HLOC and Pixel-Perfect SfM, and SparsePose improves as C grows. The bands below
# mark those two ranges on our figure (full protocol).

# %%
fig = fg.plot_accuracy_vs_views(full["rows"], fg.METRICS_MAIN, "full protocol")
for ax in fig.axes[:2]:  # RRA@15 and t@0.2: the two panels of the paper's figure
    ax.axhspan(65, 80, color="tab:red", alpha=0.12, zorder=0)
    ax.axhspan(20, 40, color="tab:blue", alpha=0.12, zorder=0)
    ax.text(8.95, 72.5, "paper: SparsePose", fontsize=7, va="center", ha="right", color="tab:red")
    ax.text(3.05, 30, "paper: COLMAP-based", fontsize=7, va="center", color="tab:blue")
plt.show()

# %% [markdown]
# The same lines, as numbers: per C, the best learned method against the best classical one.

# %%
curves = {k: fg.method_curves(full["rows"], k) for k in ("rra@10", "rra@15", "rra@30")}
views = curves["rra@15"][ours[0]][0]


def best(group, metric="rra@15"):
    """Per C, the highest value of the methods in ``group`` and which one it is."""
    out = []
    for i, _ in enumerate(views):
        name = max(group, key=lambda m: curves[metric][m][1][i])
        out.append((curves[metric][name][1][i], name))
    return out


ours_best, classical_best = best(ours), best(classical) if classical else None
print(f"{'C':>3s} {'best learned':>26s} {'best classical':>24s}")
for i, C in enumerate(views):
    theirs = f"{classical_best[i][0]:5.1f} ({classical_best[i][1]})" if classical else "-"
    print(f"{C:3d} {ours_best[i][0]:10.1f} ({ours_best[i][1]:>14s}) {theirs:>24s}")
ahead = [C for i, C in enumerate(views) if classical and ours_best[i][0] > classical_best[i][0]]
grows = all(b[0] >= a[0] - 1.0 for a, b in zip(ours_best, ours_best[1:], strict=False))
print(f"learned ahead of every classical method at C = {ahead or 'none'}")
print(f"best learned RRA@15 grows with C (within a point): {grows}")
span = {m: (min(curves["rra@15"][m][1]), max(curves["rra@15"][m][1])) for m in methods}
print(
    "RRA@15 over C = 3..9:", ", ".join(f"{m} {lo:.0f}–{hi:.0f} %" for m, (lo, hi) in span.items())
)
floor_top = [max(curves["rra@15"][f][1][i] for f in floor_methods()) for i in range(len(views))]
for m in ("sparsepose", "sparsepose-sync"):  # the paper's method: above both floors ...
    assert all(v > f for v, f in zip(curves["rra@15"][m][1], floor_top, strict=True)), m
    if "opencv" in curves["rra@15"]:  # ... and below OpenCV at every C
        pairs = zip(curves["rra@15"][m][1], curves["rra@15"]["opencv"][1], strict=True)
        assert all(v < o for v, o in pairs), m
assert span["search"][0] >= 65  # the search (a departure): within the paper's 65-80 % ...
assert ahead == list(views)  # ... and ahead of every classical method at every C

# %% [markdown]
# The figure's lines are the reports' numbers (the figure is drawn from `metrics.csv`, the
# report from `summary.json`), and at every C a looser threshold can only admit more pairs:

# %%
for m in methods:
    for i, C in enumerate(views):
        mean = full["summary"]["results"][m][str(C)]["mean"]
        assert abs(curves["rra@15"][m][1][i] - 100 * mean["rra@15"]) < 1e-4  # csv: 6 digits
        assert curves["rra@10"][m][1][i] <= curves["rra@15"][m][1][i] <= curves["rra@30"][m][1][i]

# %% [markdown]
# **What it shows** (the ranges over C are printed above). The classical methods are not at
# the paper's 20–40 %: on these textured synthetic objects with exact intrinsics, OpenCV and
# COLMAP rise steeply with C, as more views give more matches. The paper's method as built
# here, the regression and its refiner (`sparsepose`, one pass; `sparsepose-sync`,
# synchronised), stays far lower: above both floors at every C, below OpenCV everywhere. Why:
# the departures above, about two hours of training on two CPU cores against the paper's three
# days on two GPUs, and, most likely, a world whose textures make feature matching easier than
# CO3D's real objects. The ground yaw search leads every classical method at every C (printed
# above) and lies within the paper's 65–80 % (its range is printed above): the paper's ranking
# holds for it, but it is not the paper's method. It reads the ground and gravity, priors of
# this world, and it does not grow with C as the others do (the `grows` line above): its joint
# inference of every view's yaw is nearly as good at C = 3 as at C = 9.
#
# **The supplementary thresholds.** The paper's appendix repeats the figure at 10° and 30°.
# Ours:

# %%
fig = fg.plot_accuracy_vs_views(full["rows"], fg.METRICS_OTHER, "full protocol, other thresholds")
plt.show()
for th in ("rra@10", "rra@15", "rra@30"):
    leaders = [name for _, name in best(ours + classical, th)]
    print(f"best method per C = {views}, {th.upper()}: {leaders}")

# %% [markdown]
# The search (or the search refined) leads at every C at all three thresholds (the leaders are
# printed above), as the paper says its method does. A classical method is either right or
# unregistered (its RRA barely moves between the thresholds); the search's errors, by
# contrast, can fall anywhere between the thresholds (its gravity and foot come from one
# 64-pixel frame), so its curves at 10°, 15° and 30° differ more.

# %% [markdown]
# ## 3. The cameras from above (the paper's qualitative figure)
#
# **The paper**: camera centres projected on the x-y plane, ground truth black, prediction
# red, first camera green, gray boxes where a method failed; SparsePose close to the truth
# where COLMAP and HLOC fail. Ours, from the full protocol's committed poses (two of its
# sequences at C = 9; `results/full/figures/camera_centers.png` has them all):

# %%
examples = read_jsonl(PROTOCOLS["full"] / "figures/poses.jsonl")
shown = sorted({e["sequence"] for e in examples if e["views"] == 9})[:2]
fig = fg.plot_camera_centers([e for e in examples if e["views"] == 9 and e["sequence"] in shown])
plt.show()
failed = {}
for e in examples:
    failed.setdefault(e["method"], []).append(sum(e["registered"]) < 3)
print("failed (gray boxes), of", len(examples) // len(failed), "examples per method:")
print({m: int(np.sum(f)) for m, f in failed.items()})

# %% [markdown]
# Matches: the learned methods never fail to return cameras, where COLMAP often registers
# fewer than three. Does not match for the regression: where it returns cameras far from the
# truth, a classical method that registers is usually close to it.

# %% [markdown]
# ## 4. The LSTM's number of steps (the paper's appendix)
#
# **The paper**: from 0 to 50 steps at inference; 10 steps (its training setting) perform
# about as well as 50, which is slightly better. Ours, from the full protocol's cache:

# %%
steps_csv = PROTOCOLS["full"] / "figures/lstm_steps.csv"
records = fg.read_lstm_steps_csv(steps_csv)
keys = read_json(PROTOCOLS["full"] / "figures" / fg.CACHE_KEYS).get("lstm_steps.csv", {})
fig = fg.plot_lstm_steps(records, full["rows"], keys.get("trained_steps"))
plt.show()
xs, ys = fg.lstm_steps_curve(records, "rra@15")
print(f"RRA@15 after 0 steps {ys[0]:.1f} %, best {max(ys):.1f} %, after {xs[-1]} {ys[-1]:.1f} %")

# %% [markdown]
# Does not match: the curve is flat. The refiner moves the poses by a fraction of a degree
# (notebook 07), so no number of steps changes the score by more than a point or two. The
# model card measures the cause: trained with the rest of the model on the whole orbit, the
# refiner learned to stay put; trained alone on overlapping views it does learn (notebook 04,
# section 7, measures the companion refiner that was), but that version hurts wide baselines.

# %% [markdown]
# ## 5. The ablations
#
# **The paper**: six variants, each missing one part: (1) only the initial pose, (2) no
# resampling of the points, (3) an MLP instead of the LSTM, (4) no positional encoding, (5)
# RGB instead of features, (6) no robust kernel. The full model is best, and (1) alone scores
# about as well as classical SfM.
#
# **Here, on the full protocol** (`docs/ablations_full/`): each variant is a fresh refiner
# built with the ablation's switch on the shipped model's frozen encoder and initializer,
# trained alone for 600 steps with the paper's loss, and scored on the full protocol's test
# sequences; (1) is the shipped model's initial estimate (`init`). This is the ablation step
# of `reproduce --full`, run on its own (`results/full` was made without it). A departure:
# the paper trains each variant end to end, which costs hours per variant on a CPU.

# %%
abl = REPO / "docs/ablations_full"
found_full, missing_full = fg.find_ablations(abl)
assert not missing_full  # all seven evaluated
fig = fg.plot_ablations(
    found_full, missing_full, full["rows"], title="refiner ablations, full protocol"
)
plt.show()
mean_full = {}
for n, r in found_full.items():
    curve = next(iter(fg.method_curves(r, "rra@15").values()))  # init for (1), else sparsepose
    mean_full[fg.ABLATIONS[n][0]] = float(np.mean(curve[1]))
start = mean_full["(1) only initial pose"]
for label, v in sorted(mean_full.items(), key=lambda kv: -kv[1]):
    print(f"{label:30s} mean RRA@15 {v:5.2f} % ({v - start:+.2f} against (1))")
spread = max(abs(v - start) for v in mean_full.values())
print(f"the farthest variant from the initial estimate: {spread:.2f} points")
assert spread < 1.0  # no variant moves the whole-orbit cameras

# %% [markdown]
# Does not match, and cannot: on the whole orbit no variant is a point away from the initial
# estimate it starts from (printed above), the full model included. From the initializer's
# whole-orbit starts, most of them tens of degrees off, the refiner learns nothing in 600
# steps, whatever its parts, so the table cannot rank them.
#
# Where the refiner does learn, the package measured the same ablations on views from **15
# consecutive frames**, each a fresh refiner trained alone for 600 steps on top of the
# shipped model's initial estimate (`docs/ablations_w15/`):

# %%
w15 = REPO / "docs/ablations_w15"
found, missing = fg.find_ablations(w15)
floor_w15 = fg.read_metrics_csv(w15 / "identity_floor.csv")
fig = fg.plot_ablations(
    found, missing, floor_w15, title="refiner ablations, trained and scored on 15-frame windows"
)
plt.show()
mean_w15 = {
    fg.ABLATIONS[n][0]: float(np.mean(fg.method_curves(r, "rra@15")["sparsepose"][1]))
    for n, r in found.items()
}
for label, v in sorted(mean_w15.items(), key=lambda kv: -kv[1]):
    print(f"{label:30s} mean RRA@15 {v:5.1f} % ({v - mean_w15['full model']:+.1f})")
easier = [k for k in mean_w15 if k.startswith(("(2)", "(4)", "(6)"))]
assert all(1.5 < mean_w15[k] - mean_w15["full model"] < 4.5 for k in easier)  # about three
assert 0 < mean_w15["full model"] - mean_w15["(1) only initial pose"] < 1.0  # barely beats it

# %% [markdown]
# Does not match: at this budget the ranking is nearly the reverse of the paper's. The full
# refiner barely beats the initial estimate, and the variants without resampling, without the
# positional encoding or without the robust kernel gain about three points. Each removes
# something that makes the refiner's problem harder to *start* on; the paper's design may pay
# off over its 500,000 steps, not over 600. The differences are at the edge of what 64
# sequences per C resolve (`docs/learnability.md`, on the paper's ablations).

# %% [markdown]
# ## 6. Timing (the paper's appendix table)
#
# **The paper**, seconds per 9-view sequence on one NVIDIA A6000, on sequences every method
# registered: HLOC 38, COLMAP with SIFT 18, Pixel-Perfect SfM 55, RelPose 48, SRT 2.7,
# MetaPose 2.6, SparsePose 3.6: five times faster than COLMAP. Ours, on the 2-core CPU,
# every sequence of the full protocol:

# %%
C_t, table = fg.timing_rows(full["rows"])
print(fg.timing_markdown(C_t, table))
by = {r["method"]: r["seconds"] for r in table}
if "colmap" in by and "sparsepose" in by:
    print(
        f"\nCOLMAP / sparsepose: {by['colmap'] / by['sparsepose']:.0f}x (the paper: 18 / 3.6 = 5x)"
    )
    assert by["colmap"] / by["sparsepose"] > 18 / 3.6  # faster than COLMAP, by more
if "sparsepose-sync" in by and "sparsepose" in by:
    sync_cost = by["sparsepose-sync"] / by["sparsepose"]
    print(f"synchronised / one pass: {sync_cost:.1f}x (C = {C_t} passes as one batch)")
    assert 1 < sync_cost < C_t  # cheaper than C separate passes

# %% [markdown]
# Matches, and more: the learned method is much faster than COLMAP. The gap is wider than the
# paper's because this model is small (64 pixels, 64 points, 4 steps, a 4-million-parameter
# network) while COLMAP's cost is set by the images it matches (512² here). Synchronising C
# passes costs several times one pass (printed above; the C passes run as one batch, so less
# than C times), still far below COLMAP.

# %% [markdown]
# ## 7. Accuracy by the angle between two cameras (not in the paper)
#
# The paper's argument is that a learned prior holds at the wide baselines where feature
# matching fails. Splitting RRA@15 by the true angle of each pair of cameras tests that
# directly. The full protocol's table (`results/full/figures/angles.csv`):

# %%
angles_csv = PROTOCOLS["full"] / "figures/angles.csv"
if angles_csv.is_file():
    table = fg.read_angles_csv(angles_csv)
    fig = fg.plot_accuracy_by_angle(table)
    plt.show()
    wide = {r["method"]: r["accuracy"] for r in table if r["lo"] == 150}
    print("RRA@15 of the pairs 150-180° apart:", {m: round(100 * v, 1) for m, v in wide.items()})
    past60 = {}
    for r in table:
        if r["lo"] >= 60:
            past60.setdefault(r["method"], []).append(100 * r["accuracy"])
    print("past 60°:", ", ".join(f"{m} {min(v):.0f}–{max(v):.0f} %" for m, v in past60.items()))
    by_bin = {}  # per angle bin: each method's accuracy
    for r in table:
        by_bin.setdefault(r["lo"], {})[r["method"]] = r["accuracy"]
    for lo, a in by_bin.items():
        theirs = [a[m] for m in classical if m in a]
        if lo >= 20 and theirs:  # the search above every classical method, bin by bin
            assert a["search"] > max(theirs), lo
        if lo >= 60 and theirs:  # and the regression below every one of them
            assert a["sparsepose"] < min(theirs), lo
else:
    print("no angles table in results/full/figures")

# %% [markdown]
# For the regression, this does not match: past 60° the classical methods keep more of the
# pairs than the regression does, in every bin (the ranges are printed above). It is right on
# close pairs and loses the wide ones, the opposite of the paper's argument; notebook 07 shows
# what goes wrong there (the axis of the relative rotation is right, its angle is not). The
# search keeps more of the pairs past 60° than any classical method, and more at every angle
# past 20°: a prior (here, the ground
# and gravity) does hold where matching fails, as the paper argues, but it is a built-in
# prior about this world, not one learned from images.

# %% [markdown]
# ## 8. Novel views from the predicted cameras (the paper's reconstruction figures)
#
# **The paper**: NeRFormer renders, refined with BARF, from each method's cameras; PSNR and
# LPIPS against C, SparsePose best, and a "BARF only" start from identity cameras failing.
#
# **Here**: `sparsepose-lite nvs` (`sparsepose_lite.nvs`) fits a small radiance field, a
# dense voxel grid of density and colour, to the 64 x 64 object crops of the C input views
# (composited on white by their masks), jointly refining the cameras as BARF does, from each
# method's cameras put into the truth's world by a similarity (the input cameras are refined
# during the fit: `sparsepose_lite.nvs.fit`). It renders 4 held-out frames
# of the same orbit from their true cameras (carried into the field's frame by aligning the
# refined inputs to the truth again) and scores them. `gt` starts from the true cameras: the
# upper bound. `identity` starts every camera at one pose: "BARF alone". The committed run,
# `results/nvs` (its README has the command), covers 3 held-out sequences at C = 3 and 9.
#
# > **Departures.** A per-scene voxel grid fit in about half a minute on a CPU replaces
# > NeRFormer; the grid's coarse-to-fine growth replaces BARF's frequency annealing. The C
# > input cameras are refined with the grid, as in BARF, but the 4 held-out cameras are not:
# > there is no test-time pose optimisation, they are carried into the field's frame by the
# > alignment and rendered as they are. There is no LPIPS (it needs network weights).

# %%
NVS = REPO / "results/nvs"
nvs_rows = read_csv(NVS / "nvs.csv", {"method": str, "category": str, "sequence": str}, number)
nvs_psnr, nvs_ssim = method_means(nvs_rows, "psnr"), method_means(nvs_rows, "ssim")
nvs_views = sorted({r["views"] for r in nvs_rows})
print(f"{'start':16s}" + "".join(f"  PSNR C={C}  SSIM C={C}" for C in nvs_views))
for m in nvs_psnr:
    cells = "".join(f"  {nvs_psnr[m][C]:10.1f}  {nvs_ssim[m][C]:10.2f}" for C in nvs_views)
    print(f"{m:16s}{cells}")
display(Image(filename=str(NVS / "nvs.png"), width=760))

# %% [markdown]
# What the numbers say (the differences the claims rest on are checked and printed below):
#
# * **Better cameras give better views.** The true cameras give a recognisable object, and
#   more of them a better one (C = 3 to 9). COLMAP, where it registers every camera (the
#   couch), is as good as the truth. *Matches the paper's claim.*
# * **SparsePose best.** *Does not match.* The regression's starts score below `identity`:
#   their cameras are wrong by tens of degrees (the accuracy of section 2), too far for pose
#   refinement to pull in, and a grid fit to inconsistent cameras renders fragments, which
#   score lower than the empty white image that `identity`'s collapsed field renders. The
#   search's starts give recognisable renders on some sequences: above `identity` at C = 9,
#   but not at C = 3, and far below the truth at both: a few-view fit needs cameras within a
#   few degrees.

# %%
best_C = max(nvs_views)
assert max(nvs_psnr, key=lambda m: nvs_psnr[m][best_C]) == "gt"
assert nvs_psnr["gt"][best_C] > nvs_psnr["gt"][min(nvs_views)]
learned = [m for m in nvs_psnr if learned_method(m)]
gap = nvs_psnr["gt"][best_C] - max(nvs_psnr[m][best_C] for m in learned)
print(f"C = {best_C}: the truth leads; the best learned start is {gap:.1f} dB below it")
for m in ("search", "sparsepose-search"):
    if m in nvs_psnr and "identity" in nvs_psnr:
        above = {C: nvs_psnr[m][C] - nvs_psnr["identity"][C] for C in nvs_views}
        print(f"{m} minus identity:", ", ".join(f"C = {C} {d:+.1f} dB" for C, d in above.items()))
        assert above[min(nvs_views)] < 0 < above[best_C]  # above BARF alone at C = 9 only
if "init" in nvs_psnr:  # the regression's starts: below BARF alone
    assert all(nvs_psnr["init"][C] < nvs_psnr["identity"][C] for C in nvs_views)

# %% [markdown]
# ## 9. What matches, what does not, and why
#
# Figure by figure, the paper's claim, and what the full protocol shows (the numbers behind
# each line are printed after the list):
#
# * **Accuracy against C.** The paper: SparsePose 65–80 %, SfM 20–40 %. Here: the regression
#   far below both, the search within the paper's range, OpenCV and COLMAP rising steeply with
#   C. *Does not match* for the paper's method; the search, a departure, leads at every C.
# * **Accuracy grows with C.** Here for OpenCV, COLMAP and the regression, more slowly for
#   the regression; not for the search, nearly flat from C = 3. *Partly.*
# * **Other thresholds.** The paper: the same ranking. Here: the search leads at 10°, 15° and
#   30° at every C. *Matches* (for the departure).
# * **Cameras from above.** The paper: learned cameras close to the truth where SfM fails.
#   Here: the learned methods never fail but are often far; SfM fails often, and is close
#   when it does not. *Partly.*
# * **LSTM steps.** The paper: 10 steps about as good as 50, both better than 0. Here: flat,
#   the refiner adds nothing. *Does not match.*
# * **Ablations.** The paper: the full model best. Here, on the full protocol, every variant
#   where the initial estimate is, the full model too; on 15-frame windows at a small
#   budget, the full refiner among the weakest. *Does not match.*
# * **Timing.** The paper: five times faster than COLMAP. Here: faster by a larger factor.
#   *Matches* that the learned method is faster; the factor is this small model's.
# * **Novel views.** The paper: SparsePose's cameras give the best reconstructions, BARF
#   alone fails. Here: the true cameras give recognisable views and COLMAP's do where it
#   registers every camera; the regression's are too far off, below BARF alone, and the
#   search's are above it at C = 9 only. *Partly.*
#
# Why, in one sentence each:
#
# * **Budget.** Two CPU hours against three GPU days: the regression has learned short and
#   medium baselines (notebook 07, section 2, measures it on 6-, 15- and 40-frame arcs), not
#   the whole orbit; the search reads the wide ones from the ground instead.
# * **Design.** The departures above were made to learn anything at that budget; DINO features
#   at 224 pixels, the paper's encoder, are what the wide baselines most likely need
#   (`docs/gpu.md` shows how to train with them).
# * **The world.** The synthetic objects wear distinct photo textures, exact intrinsics are
#   given, and images are rendered without noise or blur: easier for SIFT than CO3D's videos,
#   so the classical methods score higher than in the paper.

# %%
learned_or_classical = [m for m in span if m not in floor_methods()]
print("accuracy against C, RRA@15 over C = 3..9:")
print("  " + ", ".join(f"{m} {span[m][0]:.0f}–{span[m][1]:.0f} %" for m in learned_or_classical))
if "colmap" in by and "sparsepose" in by:
    print(f"timing: COLMAP / sparsepose {by['colmap'] / by['sparsepose']:.0f}x (the paper: 5x)")
if "search" in nvs_psnr:
    d = {C: nvs_psnr["search"][C] - nvs_psnr["identity"][C] for C in nvs_views}
    print(
        "novel views, search minus identity:",
        ", ".join(f"C = {C} {v:+.1f} dB" for C, v in d.items()),
    )

# %% [markdown]
# ## 10. A small rerun: evaluate, then draw every figure
#
# The figures above are drawn by the same functions that `sparsepose-lite figures` calls. To
# make them yourself, evaluate a few methods with `sparsepose_lite.evaluation.evaluate`, then
# call `make_figures` on the result. Here on the committed sample: the 8 held-out categories,
# one 9-frame sequence each, C = 3, 5, 7, 9, the floors and the learned methods (the classical
# baselines take several seconds per sequence; `sparsepose-lite reproduce --quick` runs them).

# %%
work = Path(tempfile.mkdtemp())
summary = evaluate(
    REPO / "data/synthetic/sample",
    ["identity", "random", "init", "sparsepose", "sparsepose-sync"],
    [3, 5, 7, 9],
    1,
    work / "eval",
    categories=list(TEST_CATEGORIES),
    progress=False,
)
T = load_model(shipped_checkpoint()).cfg.refine_steps
made = fg.make_figures(
    work / "eval",
    work / "figures",
    checkpoint=shipped_checkpoint(),
    pose_views=(9,),
    steps_views=(3, 9),
    steps=(0, 1, 2, T, 10),
    progress=False,
)
print("written:", list(made["written"]))
print("not made:", {k: v.replace(str(work), "<work>") for k, v in made["skipped"].items()})
for name in ("rot_trans", "angles"):
    display(Image(filename=str(work / "figures" / f"{name}.png"), width=720))

# %% [markdown]
# What the files say, checked: every line of `rot_trans` is the evaluation's own mean, every
# pair of cameras is counted once in `angles`, and the LSTM-steps re-run reproduces the
# evaluated methods: after 0 steps it is `init`, after the trained T it is `sparsepose`.

# %%
rows = fg.read_metrics_csv(work / "eval/metrics.csv")
small = fg.method_curves(rows, "rra@15")
for m, (vs, vals) in small.items():
    for C, v in zip(vs, vals, strict=True):
        assert abs(v - 100 * summary["results"][m][str(C)]["mean"]["rra@15"]) < 1e-4
pairs = sum(
    r["pairs"] for r in fg.read_angles_csv(work / "figures/angles.csv") if r["method"] == "init"
)
assert pairs == len(TEST_CATEGORIES) * sum(C * (C - 1) // 2 for C in (3, 5, 7, 9))
steps = fg.read_lstm_steps_csv(work / "figures/lstm_steps.csv")
for k, method in ((0, "init"), (T, "sparsepose")):
    for C in (3, 9):
        at_k = [r for r in steps if r["steps"] == k and r["views"] == C]
        mean = float(np.mean([r["rra@15"] for r in at_k]))  # one sequence per category
        assert abs(mean - summary["results"][method][str(C)]["mean"]["rra@15"]) < 1e-5, (k, C)
print(f"rot_trans = the report; {pairs} pairs in angles; LSTM step 0 = init, step {T} = sparsepose")

# %% [markdown]
# ## Summary
#
# * The paper's figures are regenerated by `sparsepose-lite figures` from any evaluation;
#   this notebook sets each beside the paper's numbers.
# * What holds: the learned methods always return cameras, their accuracy grows with C, and
#   they are far faster than COLMAP. With the ground yaw search (a departure), the learned
#   cameras beat the classical ones up to C = 8, at the wide baselines too.
# * Novel views (`sparsepose-lite nvs`): better cameras give better few-view reconstructions,
#   the true ones best; the learned cameras are too far off to come close.
# * What does not: the paper's accuracy (65–80 %), and its ranking for the paper's own
#   method. Here the classical methods, on easy synthetic textures, beat the CPU-trained
#   regression; the refiner adds nothing; the ablations cannot rank its parts on the whole
#   orbit and rank them the other way on short arcs at a small budget;
#   and the regression loses the wide baselines the paper is about.
# * Why: two CPU hours of training against three GPU days, departures chosen to learn at all
#   at that budget, and a world that is likely easier for feature matching than CO3D.
#
# ## Exercises
#
# Each exercise has a check cell: fill in (replace `None`), rerun the cell.
#
# **1.** The quick protocol (`results/`) evaluates one sequence per category, the full one
# thirteen. For each C the two share, store in `quick_minus_full` the quick protocol's
# RRA@15 (%) of `sparsepose` minus the full protocol's, `{C: difference}`. How far apart are
# they, and what does that say about one sequence per category?

# %%
quick_minus_full = None  # your result here
quick_minus_full = reference_solution("08", "quick_minus_full", quick_minus_full, runs=runs)


def check_exercise_1(values):
    # from the metrics.csv rows: the mean over categories, per C
    quick = dict(zip(*fg.method_curves(runs["quick"]["rows"], "rra@15")["sparsepose"], strict=True))
    whole = dict(zip(*fg.method_curves(runs["full"]["rows"], "rra@15")["sparsepose"], strict=True))
    shared = sorted(set(quick) & set(whole))
    assert sorted(int(c) for c in values) == shared
    for C in shared:
        assert abs(float(values[C]) - (quick[C] - whole[C])) < 1e-4, C
    print("exercise 1: correct")


if quick_minus_full is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(quick_minus_full)

# %% [markdown]
# **2.** The paper times 9-view sequences. Does the speed-up over COLMAP depend on C? Store
# in `speedup` COLMAP's seconds per sequence divided by `sparsepose`'s, on the full protocol,
# at C = 3 and C = 9: `{3: ..., 9: ...}`. Which part of each method's work grows with C?

# %%
speedup = None  # your result here
speedup = reference_solution("08", "speedup", speedup, rows=full["rows"])


def check_exercise_2(values):
    # from summary.json's per-C means instead of metrics.csv's rows
    res = full["summary"]["results"]
    for C in (3, 9):
        ratio = (
            res["colmap"][str(C)]["mean"]["seconds"] / res["sparsepose"][str(C)]["mean"]["seconds"]
        )
        assert abs(float(values[C]) / ratio - 1) < 1e-3, C  # metrics.csv keeps 6 digits
    print("exercise 2: correct")


if speedup is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(speedup)

# %% [markdown]
# **3.** Did the novel-view fit's pose refinement improve the cameras it started from? From
# `nvs_rows` (section 8), store in `refinement_gain` the mean over sequences, at C = 9, of
# each method's RRA@15 after refinement minus before (`rra@15_refined` minus `rra@15`), in
# percentage points: `{method: gain}`. Which starts were close enough to be pulled in?

# %%
refinement_gain = None  # your result here
refinement_gain = reference_solution("08", "refinement_gain", refinement_gain, rows=nvs_rows)


def check_exercise_3(values):
    # from records.jsonl, the records nvs.csv was written from
    records = [r for r in read_jsonl(NVS / "records.jsonl") if r["views"] == 9]
    assert sorted(values) == sorted({r["method"] for r in records})
    for m, gain in values.items():
        mine = [100 * (r["rra@15_refined"] - r["rra@15"]) for r in records if r["method"] == m]
        assert abs(float(gain) - float(np.mean(mine))) < 1e-3, m
    print("exercise 3: correct")


if refinement_gain is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(refinement_gain)
