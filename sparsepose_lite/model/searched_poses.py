"""Poses from the ground yaw search, refined by SparsePose's refiner: ``search_poses``.

The search (:mod:`sparsepose_lite.search`) reads *full frames* and returns poses in a world
frame on the ground; the refiner reads object-centred crops in the canonical frame. So:

1. the frames are resized to the search's square side (K follows exactly) and searched;
2. each frame is cropped around the object as training crops are
   (:func:`sparsepose_lite.data.crops.assemble_views`: the square box of the object's mask with a
   10 % margin), here with the mask the search's view head predicts, and the searched poses are
   put in the canonical frame of those crops' cameras;
3. the refiner starts from those poses (``SparsePose.forward(..., start=...)``) and runs its T
   steps.

This path is a **departure from the paper**, whose refiner starts from the regressed initial
estimate (``predict_poses`` without ``search``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from ..data.crops import assemble_views, resize_frames

__all__ = ["search_poses", "searched_crops"]


@torch.no_grad()
def searched_crops(model, frames: torch.Tensor, K: torch.Tensor) -> tuple[dict, dict]:
    """Steps 1 and 2 of the module docstring: the search on ``frames (C, 3, H, W)`` with
    ``K (C, 3, 3)``, and the object crops at the model's side with the searched poses in
    their canonical frame.

    Returns:
        the crops (:func:`~sparsepose_lite.data.crops.assemble_views`: ``images``, ``K``,
        ``R_canonical``, ``t_canonical``, ``boxes``, ... on the CPU) and the search's output
        (:class:`~sparsepose_lite.search.GroundYawSearch`), for a model in eval mode.
    """
    device = next(model.parameters()).device
    S = model.search.cfg.image_size
    small, K_small = resize_frames(frames.float(), K, (S, S))
    found = model.search(small.to(device), K_small.to(device))
    masks = F.interpolate(
        found["object_prob"].float().cpu(), size=frames.shape[-2:], mode="bilinear"
    )
    crops = assemble_views(
        frames.float(), masks, K.double(), found["R"].cpu(), found["t"].cpu(), model.cfg.image_size
    )
    return crops, found


@torch.no_grad()
def search_poses(
    model, frames: torch.Tensor, K: torch.Tensor, refine: bool = True, seed: int = 0
) -> dict[str, torch.Tensor]:
    """Poses of C full frames by the search, refined (module docstring).

    Args:
        model: a :class:`~sparsepose_lite.model.pipeline.PosePipeline` with a search stage.
        frames: ``(C, 3, H, W)`` full frames, float RGB in [0, 1].
        K: ``(C, 3, 3)`` their pixel intrinsics.
        refine: run the refiner from the searched poses (the model must have one).
        seed: seed of the refiner's sample points.

    Returns:
        ``R (C, 3, 3)``, ``t (C, 3)`` (canonical frame of the crops' cameras; float32) and
        ``R_steps``, ``t_steps`` (``(T+1, C, ...)``: step 0 is the search), ``boxes (C, 4)``
        (the crops, in ``frames`` pixels) and the search's ``agreement (C,)``
        (:class:`~sparsepose_lite.search.GroundYawSearch`: low where a view's ground matched
        nothing).
    """
    if getattr(model, "search", None) is None:
        raise ValueError("this model has no search stage (train one: train --stage view-head)")
    if refine and model.refiner is None:
        raise ValueError("refine=True needs a model with a refiner (init_only is set)")
    device = next(model.parameters()).device
    was_training = model.training
    model.eval()
    try:
        crops, found = searched_crops(model, frames, K)
        R0, t0 = crops["R_canonical"][None].to(device), crops["t_canonical"][None].to(device)
        if not refine:
            R_steps, t_steps = R0[None], t0[None]
        else:
            mask = torch.ones(1, len(frames), dtype=torch.bool, device=device)
            gen = torch.Generator(device=device).manual_seed(seed)
            out = model(
                crops["images"][None].to(device), crops["K"][None].to(device), mask,
                generator=gen, start=(R0, t0),
            )  # fmt: skip
            R_steps, t_steps = out["R_steps"], out["t_steps"]
    finally:
        model.train(was_training)
    return {
        "R": R_steps[-1, 0].float().cpu(),
        "t": t_steps[-1, 0].float().cpu(),
        "R_steps": R_steps[:, 0].float().cpu(),
        "t_steps": t_steps[:, 0].float().cpu(),
        "boxes": crops["boxes"],
        "agreement": found["agreement"].float().cpu(),
    }
