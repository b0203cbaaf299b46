"""``sparsepose-lite predict``'s command line: ``configure_parser`` and ``main``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..baselines.registry import default_methods, registered_methods
from ..command_options import add_force_option, apply_run_options

#: The method ``predict`` uses unless told otherwise, the one the registry marks for it
#: (:mod:`sparsepose_lite.baselines.registry`, which says why): the package's best learned
#: method that assumes nothing of the scene.
DEFAULT_METHOD = default_methods("predict")[0]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "images",
        nargs="+",
        metavar="IMAGES_OR_FOLDER",
        help="2 to 16 photos of one object (JPEG or PNG, any size), or folders of them "
        "(their .jpg, .jpeg and .png files, sorted by name); photo 0 is the reference",
    )
    parser.add_argument(
        "--method",
        default=DEFAULT_METHOD,
        help=f"any pose method of evaluate (default: {DEFAULT_METHOD}, the best learned one that "
        f"assumes nothing of the scene): {', '.join(registered_methods())}",
    )
    focal = parser.add_mutually_exclusive_group()
    focal.add_argument(
        "--fov",
        type=float,
        metavar="DEG",
        help="horizontal field of view of every photo, in degrees (default: from EXIF)",
    )
    focal.add_argument(
        "--focal-px",
        type=float,
        metavar="F",
        help="focal length of every photo, in pixels of the photo as stored",
    )
    focal.add_argument(
        "--intrinsics",
        metavar="FILE",
        help='JSON: one K (3 x 3, pixels) for all photos, or {"cameras": [{"file", "K"}, ...]} '
        "(an earlier cameras.json)",
    )
    parser.add_argument(
        "--masks",
        metavar="DIR",
        help="one mask per photo (same stem, same size; white or opaque on the object) for the "
        "learned methods' crops (default: the centred square of each photo)",
    )
    parser.add_argument(
        "--checkpoint",
        metavar="PATH",
        help="weights of a learned method (default: the shipped checkpoint)",
    )
    parser.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder: cameras.json, a COLMAP text model, transforms.json, cameras.png",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the method's randomness (default: %(default)s)"
    )
    add_force_option(parser)
    parser.add_argument("--threads", type=int, default=None, help="torch threads")


def describe(poses) -> list[str]:
    """The lines ``predict`` prints: the method and, per photo, where its camera is (and, for a
    learned method, its confidence); then one line naming the flagged photos, if any."""
    from ..cameras import camera_centers  # lazy: --help answers without torch

    C = len(poses.cameras)
    ckpt = poses.checkpoint
    if ckpt is None:
        weights = ""
    else:
        weights = " (shipped checkpoint)" if ckpt["shipped"] else f" (checkpoint {ckpt['path']})"
    flagged = poses.flagged
    head = f"{poses.method}{weights}: {int(poses.registered.sum())} of {C} photos placed"
    if poses.confidence_threshold is not None:
        head += f", {len(flagged)} flagged (confidence below {poses.confidence_threshold:g})"
    lines = [head]
    centres = camera_centers(poses.R, poses.t)
    width = max(len(c.file.name) for c in poses.cameras)
    for i, c in enumerate(poses.cameras):
        where = (
            "centre (" + ", ".join(f"{round(v, 3) + 0.0:+.3f}" for v in centres[i].tolist()) + ")"
            if c.registered
            else "not placed"
        )
        sure = "" if c.confidence is None else f"  confidence {c.confidence:.2f}"
        sure += "  flagged" if c.flagged else ""
        lines.append(f"  {i:2d} {c.file.name:<{width}}  {where}{sure}  K from {c.intrinsics_from}")
    if flagged:
        lines.append(
            "flagged, probably wrong (their poses are kept in the files): "
            + ", ".join(c.file.name for c in flagged)
        )
    return lines


def main(args: argparse.Namespace) -> int:
    # lazy: --help and argument errors answer without torch
    from .exports import EXPORTS
    from .run import predict_folder

    apply_run_options(args, plotting=True)
    poses = predict_folder(
        args.images,
        args.method,
        fov=args.fov,
        focal_px=args.focal_px,
        intrinsics=args.intrinsics,
        masks=args.masks,
        checkpoint=args.checkpoint,
        out=args.out,
        seed=args.seed,
        force=args.force,
    )
    print("\n".join(describe(poses)))
    print(f"wrote {Path(args.out) / EXPORTS[0]}, " + ", ".join(EXPORTS[1:]))
    return 0
