"""Do corresponding pixels of two views get nearby features? A probe for any feature map.

For pairs of views of held-out-category objects at known angles, every pixel of view a with a
ground-truth correspondence in view b (from the rendered depth and the true cameras, visible
in b by a depth test) looks up its nearest neighbour, by cosine similarity, among all pixels of
view b's feature map (bilinearly upsampled to the image grid). The probe reports the fraction
of correspondences whose neighbour lies within ``--radius`` pixels of the true one, over all
correspondences and over those on the object only, by the pair's true relative rotation.

Views are the crops the model reads (the object's mask box, 10 % margin, rendered at twice
the crop size first), from sequences drawn with a development seed that no training,
evaluation or test set uses. Chance is the share of the image within the radius
(about 13 of 4,096 pixels at 64 px and 2 px).

Feature maps: ``shipped`` (the encoder of the model's refiner, the package's checkpoint by
default), ``random`` (the same encoder architecture, randomly initialised), ``rgb`` (the image
itself, each pixel's colour minus the image's mean), and any ``--encoder FILE`` written by
``sparsepose-lite pretrain-encoder``.

    python docs/experiments/correspondence_probe.py [MODEL] [--sequences 3] [--size 64]

Quoted in ``docs/learnability.md`` section 18.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

import torch
import torch.nn.functional as F

from sparsepose_lite._checks import load_torch_file
from sparsepose_lite.cameras import crop_resize_intrinsics
from sparsepose_lite.data.crops import crop_nearest, crop_resize, square_box
from sparsepose_lite.data.dataset import stable_hash
from sparsepose_lite.model import SparsePoseConfig, load_model, shipped_checkpoint
from sparsepose_lite.model.encoders import build_encoder
from sparsepose_lite.rotations import geodesic_angle
from sparsepose_lite.world import TEST_CATEGORIES, make_sequence

#: The development seed: no training, evaluation or test set draws its sequences from it.
DEV_SEED = 31_337
#: Orbit frames apart in each pair (100 frames per orbit).
FRAME_GAPS = (2, 6, 12, 25, 37, 50)
#: Bins of the true relative rotation (degrees) the table reports.
BINS = ((0, 20), (20, 45), (45, 90), (90, 181))


def crop_views(seq, frames: list[int], size: int) -> dict[str, torch.Tensor]:
    """The model's crops of some frames, with their depth, mask and cameras."""
    with torch.no_grad():
        r = seq.render(frames, image_size=2 * size)
    out = {k: [] for k in ("rgb", "mask", "depth", "K")}
    for i in range(len(frames)):
        box = square_box(r["mask"][i, 0].float(), 0.1, 0.4)
        out["rgb"].append(crop_resize(r["rgb"][i].float(), box, size).clamp(0, 1))
        out["mask"].append(crop_nearest(r["mask"][i].float(), box, size)[0])
        out["depth"].append(crop_nearest(r["depth"][i].float(), box, size)[0])
        out["K"].append(crop_resize_intrinsics(r["K"][i].double(), box.double(), (size, size)))
    views = {k: torch.stack(v) for k, v in out.items()}
    views.update(R=r["R"].double(), t=r["t"].double())
    return views


def correspondences(v: dict, a: int, b: int, most: int, gen: torch.Generator):
    """Pixels of view ``a`` that view ``b`` sees, and where: ``(ia, uv_b, on_object)``."""
    S = v["depth"].shape[-1]
    ys, xs = torch.meshgrid(torch.arange(S), torch.arange(S), indexing="ij")
    d = v["depth"][a].double().reshape(-1)
    pix = torch.stack([xs.reshape(-1), ys.reshape(-1), torch.ones(S * S)], 1).double()
    x_cam = (torch.linalg.inv(v["K"][a]) @ pix.T).T * d[:, None]
    x_w = (x_cam - v["t"][a]) @ v["R"][a]  # R^T (x - t)
    x_b = x_w @ v["R"][b].T + v["t"][b]
    z = x_b[:, 2]
    uv = (x_b @ v["K"][b].T)[:, :2] / z.clamp_min(1e-9)[:, None]
    inside = (d > 0) & (z > 0) & (uv >= -0.5).all(1) & (uv <= S - 0.5).all(1)
    nearest = uv.round().long().clamp(0, S - 1)
    seen = v["depth"][b].double()[nearest[:, 1], nearest[:, 0]]
    visible = inside & (seen > 0) & ((seen - z).abs() < 0.03 * z)
    idx = torch.nonzero(visible)[:, 0]
    if idx.numel() > most:
        idx = idx[torch.randperm(idx.numel(), generator=gen)[:most]]
    on_object = v["mask"][a].reshape(-1)[idx] > 0.5
    return idx, uv[idx].float(), on_object


def nearest_neighbour_error(fa: torch.Tensor, fb: torch.Tensor, ia, uv_b) -> torch.Tensor:
    """Pixel distance between each correspondence's true position in b and its feature match."""
    D, S = fa.shape[0], fa.shape[-1]
    qa = F.normalize(fa.reshape(D, -1)[:, ia], dim=0)
    kb = F.normalize(fb.reshape(D, -1), dim=0)
    best = (qa.T @ kb).argmax(1)
    match = torch.stack([best % S, best // S], 1).float()
    return (match - uv_b).norm(dim=1)


def feature_maps(images: torch.Tensor, encoders: dict) -> dict[str, torch.Tensor]:
    """Each encoder's feature map of ``images (N, 3, S, S)``, upsampled to ``(N, D, S, S)``
    (an encoder maps the views to ``(features, global)``, as the package's encoders do)."""
    S = images.shape[-1]
    maps = {"rgb": images - images.mean((2, 3), keepdim=True)}
    with torch.no_grad():
        for name, enc in encoders.items():
            feats = enc(images)[0]
            maps[name] = F.interpolate(feats, size=(S, S), mode="bilinear", align_corners=False)
    return maps


def model_encoders(model_path) -> dict:
    """``shipped``: the model's encoder as its refiner reads it (with ``encoder_input="paired"``
    each view stacked with view 0); ``random``: the same architecture, randomly initialised."""
    model = load_model(model_path)
    torch.manual_seed(0)
    nets = {"shipped": model.encoder.eval(), "random": build_encoder(model.cfg, False).eval()}
    paired = model.cfg.encoder_input == "paired"

    def reader(net):
        if not paired:
            return net
        return lambda x: net(torch.cat([x, x[:1].expand_as(x)], 1))

    return {name: reader(net) for name, net in nets.items()}


def encoder_file(path) -> Callable:
    """The encoder of a ``sparsepose-lite pretrain-encoder`` file, as the model would read it."""
    state = load_torch_file(path, what="encoder file")
    cfg = SparsePoseConfig.from_dict(state["config"])
    net = build_encoder(cfg, load_weights=False).eval()
    net.load_state_dict(state["encoder"])
    if cfg.encoder_input != "paired":
        return net
    return lambda x: net(torch.cat([x, x[:1].expand_as(x)], 1))


def probe(encoders: dict, sequences: int, size: int, radius: float, most: int) -> dict:
    """Hits and counts per (feature map, bin, subset) on the development sequences."""
    gen = torch.Generator().manual_seed(0)
    tally: dict = {}
    for cat in TEST_CATEGORIES:
        for i in range(sequences):
            seq = make_sequence(cat, stable_hash(f"{DEV_SEED}/{cat}/{i}") & 0x7FFFFFFF)
            start = int(torch.randint(0, 100, (1,), generator=gen))
            frames = [start] + [(start + g) % 100 for g in FRAME_GAPS]
            v = crop_views(seq, frames, size)
            maps = feature_maps(v["rgb"], encoders)
            for b in range(1, len(frames)):
                angle = math.degrees(float(geodesic_angle(v["R"][0], v["R"][b])))
                bin_ = next(k for k in BINS if k[0] <= angle < k[1])
                ia, uv_b, obj = correspondences(v, 0, b, most, gen)
                for name, m in maps.items():
                    err = nearest_neighbour_error(m[0], m[b], ia, uv_b)
                    for subset, keep in (("all", torch.ones_like(obj)), ("object", obj)):
                        hits = int((err[keep] <= radius).sum())
                        h, n = tally.get((name, bin_, subset), (0, 0))
                        tally[name, bin_, subset] = (h + hits, n + int(keep.sum()))
    return tally


def probe_table(encoders: dict, sequences: int, size: int, radius: float, most: int,
                bins=BINS) -> dict:  # fmt: skip
    """Run :func:`probe` and print its table (one row per feature map and subset)."""
    tally = probe(encoders, sequences, size, radius, most)
    chance = math.pi * radius**2 / size**2
    print(f"NN within {radius:g} px, % of correspondences (chance {100 * chance:.1f} %)")
    header = " ".join(f"{f'{lo}-{hi}°':>14}" for lo, hi in bins)
    print(f"{'features':10} {'subset':7} {header}")
    for name in [*encoders, "rgb"]:
        for subset in ("all", "object"):
            cells = []
            for bin_ in bins:
                h, n = tally.get((name, bin_, subset), (0, 0))
                cells.append(f"{100 * h / n:5.1f} ({n:6d})" if n else f"{'-':>14}")
            print(f"{name:10} {subset:7} " + " ".join(f"{c:>14}" for c in cells))
    return tally


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model", nargs="?", default=None, help="model.pt (default: the shipped one)")
    p.add_argument("--sequences", type=int, default=3, help="per held-out category")
    p.add_argument("--size", type=int, default=64, help="crop side, pixels")
    p.add_argument("--radius", type=float, default=2.0, help="a match within this many pixels")
    p.add_argument("--most", type=int, default=400, help="correspondences per pair at most")
    p.add_argument("--encoder", action="append", default=[], help="also a pretrain-encoder file")
    args = p.parse_args(argv)
    torch.set_num_threads(2)
    encoders = model_encoders(args.model or shipped_checkpoint())
    for path in args.encoder:
        encoders[Path(path).stem] = encoder_file(path)
    probe_table(encoders, args.sequences, args.size, args.radius, args.most)


if __name__ == "__main__":
    main()
