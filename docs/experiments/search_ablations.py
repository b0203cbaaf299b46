"""The ground yaw search and its inductive biases, each measured with and without, on the world's
fixed held-out sequences (``docs/learnability.md``, section 17).

    python docs/experiments/search_ablations.py [MODEL] [--sequences 8] [--views 3,5,9]

``MODEL`` is a ``model.pt`` with a search stage (``sparsepose-lite train --stage view-head``;
default: the shipped checkpoint). Each row changes one setting of the search
(:class:`sparsepose_lite.search.stage.SearchConfig`), one of its steps (the variants below,
subclasses of :class:`~sparsepose_lite.search.stage.GroundYawSearch` holding the model's view
head) or how its scores are used, and scores the poses on full frames of the held-out
sequences (:func:`sparsepose_lite.evaluation.heldout_metrics` with ``full_frames=True``):
RRA@15, RRA@30 and CC@0.2, means over C, and the seconds per sequence. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import math
import time

import torch

from sparsepose_lite.evaluation import heldout_metrics
from sparsepose_lite.evaluation.heldout import search_pose_sets
from sparsepose_lite.model import PosePipeline, load_model, shipped_checkpoint
from sparsepose_lite.model.synchronise import synchronise_rotations
from sparsepose_lite.search import GroundYawSearch
from sparsepose_lite.search.polar import ground_frames, poses_from_yaw

PRIOR_UP = (0.0, -0.927, -0.375)
"""The up direction, in camera coordinates (x right, y down, z forward), of a camera 22 degrees
above the horizon looking down at the object with no roll, the middle of the world's orbits:
what :class:`PriorGravity` uses for every view."""


class PriorGravity(GroundYawSearch):
    """The search without gravity from the view head: every view's up direction is
    :data:`PRIOR_UP`."""

    def view_geometry(self, images: torch.Tensor, K: torch.Tensor) -> dict[str, torch.Tensor]:
        geo = super().view_geometry(images, K)
        return {**geo, "up": torch.tensor(PRIOR_UP, dtype=torch.float64).expand_as(geo["up"])}


class ImagePlane(GroundYawSearch):
    """The search without the ground plane: the same polar grid laid on a plane through each
    view's foot facing its camera (x right in the image, y up in the image)."""

    def grid_frames(self, up: torch.Tensor, foot: torch.Tensor) -> torch.Tensor:
        B = ground_frames(up)
        toward = -foot / foot.norm(dim=-1, keepdim=True)
        y = torch.linalg.cross(toward, B[..., 0], dim=-1)
        return torch.stack([B[..., 0], y, toward], -1)


#: Each row: the search stage's class and the changes to the shipped search config.
VARIANTS = {
    "search (as shipped)": (GroundYawSearch, {}),
    "no centre-offset search": (GroundYawSearch, {"offsets": 0}),
    "gravity: a fixed prior instead of the view head": (PriorGravity, {}),
    "no ground plane: the polar grid on a plane facing the camera": (ImagePlane, {}),
    "no object mask (the object's pixels kept in the warps)": (
        GroundYawSearch,
        {"object_threshold": 2.0},
    ),
}


def variant(model: PosePipeline, stage: type[GroundYawSearch], changes: dict) -> PosePipeline:
    """``model`` with the search stage ``stage`` of its search config with ``changes``, holding
    its view head's weights."""
    search = stage(model.search.cfg.replace(**changes))
    search.load_state_dict(model.search.state_dict())
    return PosePipeline(model.paper, search.eval())


def robust_averaging(model):
    """The search's pairwise scores used as point estimates (each pair's best shift) and
    combined by the package's robust rotation synchronisation, instead of joint inference."""

    def pose_sets(batch, generator):
        B, C = batch["mask"].shape
        R_out, t_out = torch.eye(3).repeat(B, C, 1, 1), torch.zeros(B, C, 3)
        for b in range(B):
            n = int(batch["mask"][b].sum())
            found = model.search(batch["images"][b, :n], batch["K"][b, :n])
            na = found["scores"].shape[-1]
            yaw = found["scores"].argmax(-1).double() * (2 * math.pi / na)  # yaw_j - yaw_i
            zero = torch.zeros(n, dtype=torch.float64)
            R0, _ = poses_from_yaw(found["up"], found["foot"], zero)
            M = torch.zeros(1, n, n, 3, 3, dtype=torch.float64)
            for i in range(n):
                for j in range(n):
                    Rj, _ = poses_from_yaw(
                        found["up"][j : j + 1],
                        found["foot"][j : j + 1],
                        yaw[i, j : j + 1] if i != j else zero[:1],
                    )
                    M[0, i, j] = Rj[0] @ R0[i].T
            Rs = (
                synchronise_rotations(M.float(), torch.ones(1, n, dtype=torch.bool))[0].double()
                @ R0[0]
            )
            R_out[b, :n], t_out[b, :n] = Rs.float(), found["foot"].float()
        return {"": (R_out, t_out)}

    return pose_sets


def only(pose_sets, key: str):
    """The pose set ``key`` of ``pose_sets`` as the one scored."""
    return lambda batch, generator: {"": pose_sets(batch, generator)[key]}


def row(name: str, pose_sets, views, sequences) -> str:
    t0 = time.perf_counter()
    m = heldout_metrics(pose_sets, views, sequences, image_size=64, full_frames=True)
    secs = (time.perf_counter() - t0) / (8 * sequences * len(views))
    cells = [f"{100 * m[k]:.1f}" for k in ("rra@15", "rra@30", "cc@0.2")]
    return f"| {name} | " + " | ".join(cells) + f" | {secs:.2f} |"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default=str(shipped_checkpoint()))
    ap.add_argument("--sequences", type=int, default=8, help="sequences per held-out category")
    ap.add_argument("--views", default="3,5,9")
    args = ap.parse_args(argv)
    views = tuple(int(v) for v in args.views.split(","))
    model = load_model(args.model)
    if model.search is None:
        raise SystemExit(f"{args.model}: no search stage (sparsepose-lite train --stage view-head)")
    print("| variant | RRA@15 | RRA@30 | CC@0.2 | s / sequence |\n|---|---:|---:|---:|---:|")
    for name, (stage, changes) in VARIANTS.items():
        sets = only(search_pose_sets(variant(model, stage, changes), refine=False), "init")
        print(row(name, sets, views, args.sequences), flush=True)
    print(row("robust averaging of the pairs' best shifts instead of joint inference",
              robust_averaging(model), views, args.sequences), flush=True)  # fmt: skip
    if model.refiner is not None:
        sets = only(search_pose_sets(model), "")
        print(
            row(
                "search, then SparsePose's refiner (sparsepose-search)", sets, views, args.sequences
            )
        )


if __name__ == "__main__":
    torch.set_num_threads(1)
    main()
