"""``sparsepose-lite info``: versions, conventions and what this install can do."""

from __future__ import annotations

import argparse
import importlib.util

import sparsepose_lite

from .baselines import optional_libraries

# torch and model.inference (which imports torch) load inside main: --help answers without torch.

CONVENTIONS = """\
Cameras   OpenCV, world-to-camera, column vectors: x_cam = R @ x_world + t;
          pixel u ~ K @ x_cam; +x right, +y down, +z forward; centre c = -R^T t.
Rotations (..., 3, 3) matrices; quaternions (w, x, y, z), unit norm, w >= 0.
Canonical camera 0 at R = I, t = 0; scale so that camera 0 is at distance 1 from the
frame     least-squares intersection of all principal axes.
Shapes    B sequences, C cameras, P points, H, W pixels, D channels; padded batches
          carry a boolean mask (B, C)."""


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--conventions", action="store_true", help="print only the conventions")


def main(args: argparse.Namespace) -> int:

    if not args.conventions:
        import torch

        from .model.inference import SHIPPED_CHECKPOINT

        print(f"sparsepose-lite {sparsepose_lite.__version__}")
        print(f"torch {torch.__version__} (CUDA available: {torch.cuda.is_available()})")
        present = "present" if SHIPPED_CHECKPOINT.is_file() else "MISSING (reinstall the package)"
        print(f"checkpoint {SHIPPED_CHECKPOINT} ({present})")
        extras = {
            module: (method, extra) for method, (module, extra) in optional_libraries().items()
        }
        for name in ("kornia", "pycolmap", "cv2", "timm"):
            found = importlib.util.find_spec(name) is not None
            line = f"{name:<9} {'installed' if found else 'not installed'}"
            if not found and name in extras:
                method, extra = extras[name]
                line += f" (the {method} baseline: pip install 'sparsepose-lite[{extra}]')"
            print(line)
        print()
    print(CONVENTIONS)
    return 0
