"""``sparsepose-lite train``: the command line and its mapping onto :class:`RunConfig`."""

from __future__ import annotations

import argparse
import functools
import json
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from ..command_options import check_image_side
from ..files import check_resume_manifest
from ..folders import writable_folder
from ..model.config import SparsePoseConfig
from .config import RUN_PRESETS, RunConfig, get_run_preset, parse_curriculum

# ----------------------------------------------------------------------------- CLI


def configure_parser(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--stage",
        default="pose",
        choices=("pose", "view-head"),
        help="pose: the SparsePose model; view-head: the ground yaw search's view head "
        "on top of --init-from (then --set sets search fields, e.g. --set offsets=0, and the "
        "training frames' render_scales and photo, e.g. --set render_scales=[1,2,4] "
        "--set photo=0.3; default: %(default)s)",
    )
    _add_data_arguments(p)
    p.add_argument(
        "--preset",
        default="quick",
        choices=sorted(RUN_PRESETS),
        help="quick: ~10 CPU minutes; cpu: a longer CPU run; paper: the paper's table "
        "(default: %(default)s)",
    )
    p.add_argument("--out", required=True, help="run folder (checkpoints, metrics, plots)")
    p.add_argument(
        "--device", default="cpu", choices=["cpu", "cuda"], help="(default: %(default)s)"
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--steps", type=int, help="override the preset's number of steps")
    p.add_argument("--batch-size", type=int, help="sequences per step (per process)")
    p.add_argument("--lr", type=float)
    p.add_argument("--seed", type=int)
    p.add_argument(
        "--curriculum",
        metavar="STEP:WINDOW,...",
        help="frame windows by step, e.g. '0:15,1000:40,2000:0' (0 = whole orbit); "
        "W1+W2 mixes windows, one drawn per sequence, e.g. '0:6,1000:6+40+0'; "
        "'none' trains on the whole orbit from the start (the paper)",
    )
    p.add_argument("--views", metavar="LO-HI", help="range of C per sequence, e.g. 3-9")
    p.add_argument(
        "--image-size",
        type=int,
        metavar="N",
        help="input side in pixels: the crops the data makes and the model's image_size "
        "(the preset's: 64 for quick and cpu, 224 for paper)",
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="data loader processes rendering or reading data"
    )
    p.add_argument(
        "--data-subset",
        metavar="NAME",
        help="with --data: the set lists set_lists_NAME.json whose train split is trained on "
        "(default synthetic, what generate writes)",
    )
    p.add_argument(
        "--max-minutes",
        type=float,
        help="stop after this many minutes with a checkpoint (continue with --resume)",
    )
    _add_model_arguments(p)
    p.add_argument("--no-progress", action="store_true")


def _add_model_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--encoder",
        metavar="PATH",
        help="start from this pretrained encoder file (sparsepose-lite pretrain-encoder), frozen",
    )
    p.add_argument(
        "--init-from",
        metavar="MODEL",
        help="start from the weights of this model.pt (same model config but for the loss "
        "and freezing fields; fine-tuning)",
    )
    p.add_argument(
        "--train-only",
        metavar="PARTS",
        help="optimise only these parts of the model, e.g. 'refiner' or 'initializer,refiner' "
        "(the others are frozen)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override a model config field, e.g. --set n_points=64 (repeatable)",
    )
    p.add_argument(
        "--refine-start",
        metavar="init|perturbed[:DEG[:T]]",
        help="where the refiner starts: the initializer's estimate (init, the paper) or the true "
        "poses turned by |N(0, DEG)| degrees and moved by N(0, T) (default 15:0.05)",
    )


def _add_data_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--data", help="a CO3D-format root (this world's `generate` output or real CO3D)"
    )
    src.add_argument(
        "--on-the-fly",
        action="store_true",
        help="render training data from the synthetic world in memory (default)",
    )


def _parse_refine_start(text: str) -> dict[str, Any]:
    """``init``, ``perturbed``, ``perturbed:DEG`` or ``perturbed:DEG:T`` -> RunConfig fields.

    >>> _parse_refine_start("perturbed:20:0.1")
    {'refine_start': 'perturbed', 'start_rot_deg': 20.0, 'start_trans': 0.1}
    """
    kind, *nums = text.split(":")
    if kind not in ("init", "perturbed") or len(nums) > 2 or (kind == "init" and nums):
        raise ValueError(f"--refine-start {text!r}: expected init or perturbed[:DEG[:T]]")
    out: dict[str, Any] = {"refine_start": kind}
    try:
        for key, v in zip(("start_rot_deg", "start_trans"), nums, strict=False):
            out[key] = float(v)
    except ValueError:
        raise ValueError(f"--refine-start {text!r}: DEG and T must be numbers") from None
    return out


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


#: A model config field's annotation -> (what ``--set`` may give it, what the error calls it).
_FIELD_TYPES = {
    "int": ((int,), "an integer"),
    "float": ((int, float), "a number"),
    "bool": ((bool,), "true or false"),
    "str": ((str,), "a string"),
}


def _set_items(items: list[str] | None) -> list[tuple[str, str, str]]:
    """``--set FIELD=VALUE`` items as ``(item, field, value text)`` (``ValueError`` without =)."""
    out = []
    for item in items or []:
        field, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r}: expected FIELD=VALUE")
        out.append((item, field.strip(), value))
    return out


def _model_field_value(item: str, key: str, value: Any) -> Any:
    """``value`` for the model config field ``key`` if it has the field's type (an integer is
    a number too); otherwise ``ValueError`` naming the field and the type it expects.

    >>> _model_field_value("n_points=abc", "n_points", "abc")
    Traceback (most recent call last):
    ...
    ValueError: --set n_points=abc: n_points expects an integer, got 'abc'
    """
    annotation = {f.name: str(f.type) for f in fields(SparsePoseConfig)}.get(key)
    if annotation is None:
        raise ValueError(
            f"--set {item}: {key} is not a field of the model config "
            "(the fields are those of sparsepose_lite.model.SparsePoseConfig)"
        )
    accepted, name = _FIELD_TYPES.get(annotation, ((object,), ""))
    if annotation.startswith("tuple"):
        accepted, name = (list,), "a JSON list, e.g. [32,64]"
    if not isinstance(value, accepted) or (isinstance(value, bool) and bool not in accepted):
        raise ValueError(f"--set {item}: {key} expects {name}, got {value!r}")
    return value  # a field of several types (e.g. str | None) is checked by the config itself


def config_from_args(args: argparse.Namespace) -> RunConfig:
    over: dict[str, Any] = {}
    if args.data:
        if not Path(args.data).is_dir():
            raise FileNotFoundError(f"--data {args.data}: no such folder")
        over["data"] = str(args.data)
    for name, key in (
        ("steps", "steps"),
        ("batch_size", "batch_size"),
        ("lr", "lr"),
        ("seed", "seed"),
        ("image_size", "image_size"),
        ("workers", "num_workers"),
        ("data_subset", "data_subset"),
    ):
        if getattr(args, name, None) is not None:
            over[key] = getattr(args, name)
    if "image_size" in over:
        check_image_side(over["image_size"], f"--image-size {over['image_size']}")
    for key in ("batch_size", "steps"):
        if key in over and over[key] < 1:
            raise ValueError(f"--{key.replace('_', '-')} {over[key]}: must be at least 1")
    if over.get("num_workers", 0) < 0:
        raise ValueError(f"--workers {over['num_workers']}: must be 0 or more")
    if getattr(args, "curriculum", None):
        over["curriculum"] = parse_curriculum(args.curriculum)
    if getattr(args, "views", None):
        try:
            lo, hi = (int(v) for v in args.views.split("-"))
        except ValueError:
            raise ValueError(f"--views {args.views!r}: expected LO-HI, e.g. 3-9") from None
        if not 2 <= lo <= hi:
            raise ValueError(f"--views {args.views!r}: need 2 <= LO <= HI")
        over["views"] = (lo, hi)
    if getattr(args, "init_from", None):
        if not Path(args.init_from).is_file():
            raise FileNotFoundError(f"--init-from {args.init_from}: no such file")
        over["init_from"] = str(args.init_from)
    if getattr(args, "refine_start", None):
        over.update(_parse_refine_start(args.refine_start))
    if getattr(args, "train_only", None):
        over["train_only"] = tuple(p.strip() for p in args.train_only.split(",") if p.strip())
    mo: dict[str, Any] = {}
    if getattr(args, "encoder", None):
        if not Path(args.encoder).is_file():
            raise FileNotFoundError(f"--encoder {args.encoder}: no such file")
        mo.update(encoder_weights=str(args.encoder), freeze_encoder=True)
    for item, k, v in _set_items(args.set):
        if k == "image_size":
            raise ValueError(
                f"--set {item}: the input side is one setting, --image-size {v.strip()} "
                "(it sizes both the crops and the model)"
            )
        mo[k] = _model_field_value(item, k, _parse_value(v))
    preset = get_run_preset(args.preset)
    if mo:  # on top of the preset's own switches
        over["model_overrides"] = {**preset.model_overrides, **mo}
    cfg = get_run_preset(args.preset, **over)
    if cfg.steps != preset.steps:  # keep the decay (and the curriculum) at the same fraction
        frac = cfg.steps / preset.steps
        changes: dict[str, Any] = {"lr_decay_step": max(1, round(preset.lr_decay_step * frac))}
        if "curriculum" not in over:
            changes["curriculum"] = tuple((round(s * frac), w) for s, w in preset.curriculum)
        cfg = replace(cfg, **changes)
    return cfg


def main(args: argparse.Namespace) -> int:
    # lazy, as in _main_view_head: --help and argument errors answer without torch
    from .loop import train

    writable_folder(args.out)
    if args.stage == "view-head":
        return _main_view_head(args)
    cfg = config_from_args(args)
    if args.resume and _check_resumed_settings(args, cfg.to_dict()):
        cfg = RunConfig.from_dict(json.loads((Path(args.out) / "config.json").read_text()))
    result = train(
        cfg,
        args.out,
        device=args.device,
        resume=args.resume,
        max_minutes=args.max_minutes,
        progress=not args.no_progress,
    )
    ev = result["last_eval"]
    msg = f"trained {result['step']} steps in {result['train_seconds'] / 60:.1f} min"
    if ev:
        msg += f"; held-out RRA@15 {100 * ev['rra@15']:.1f}%, CC@0.2 {100 * ev['cc@0.2']:.1f}%"
    print(msg + f"; run folder {args.out}")
    return 0


#: The options of the pose stage that ``--stage view-head`` has no use for: it trains on new
#: frames of the synthetic world every step, at its head's own size, on the CPU.
POSE_STAGE_ONLY = (
    "device", "preset", "curriculum", "image_size", "views", "data", "on_the_fly", "workers",
    "data_subset", "encoder", "train_only", "refine_start",
)  # fmt: skip


@functools.cache
def _option_defaults() -> dict[str, Any]:
    """Every option's argparse dest and its default (one parser, built once)."""
    reference = argparse.ArgumentParser()
    configure_parser(reference)
    return {a.dest: a.default for a in reference._actions if a.dest != "help"}


def given_options(args: argparse.Namespace, names: tuple[str, ...]) -> list[str]:
    """The flags among ``names`` (argparse dests) that ``args`` holds at other than their
    defaults, as typed (``--image-size``)."""
    defaults = _option_defaults()
    return ["--" + n.replace("_", "-") for n in names if getattr(args, n) != defaults[n]]


#: Options that say how to run, not what to train: ``--resume`` may change them.
RUN_ONLY = ("out", "resume", "max_minutes", "no_progress", "device", "stage")


def _check_resumed_settings(args: argparse.Namespace, settings: dict[str, Any]) -> bool:
    """With ``--resume``: whether ``args.out`` holds a ``config.json`` to continue.

    ``train --out RUN --resume`` alone continues with the saved settings. Where any setting is
    given as well, the options' settings must equal the saved ones: ``ValueError`` names each
    that differs (old -> new), so that a changed ``--lr`` is never silently ignored.

    Args:
        args: the parsed options.
        settings: the run's config from the options (``to_dict()``).
    """
    saved = Path(args.out) / "config.json"
    if not saved.is_file():
        return False
    names = tuple(n for n in _option_defaults() if n not in RUN_ONLY)
    if given_options(args, names):
        check_resume_manifest(saved, json.loads(json.dumps(settings)), "a training run")
    return True


#: The view head's training fields that ``--set`` gives (any other ``--set`` field is the
#: search's): the renders' scales and the photo effects (:class:`~sparsepose_lite.train.
#: view_head.ViewHeadConfig`).
VIEW_HEAD_SET_FIELDS = ("render_scales", "photo")


def _main_view_head(args: argparse.Namespace) -> int:
    """``train --stage view-head``: :func:`sparsepose_lite.train.view_head.train_view_head`."""
    from .view_head import ViewHeadConfig, train_view_head  # lazy: --help without torch

    unused = given_options(args, POSE_STAGE_ONLY)
    if unused:
        raise ValueError(
            f"--stage view-head does not use {', '.join(unused)} (it trains on new frames of the "
            "synthetic world at its head's size, on the CPU); leave them out"
        )
    if not args.init_from:
        raise ValueError("--stage view-head needs --init-from MODEL (e.g. the shipped checkpoint)")
    if not Path(args.init_from).is_file():
        raise FileNotFoundError(f"--init-from {args.init_from}: no such file")
    kw = {
        "steps": args.steps,
        "batch_sequences": args.batch_size,
        "lr": args.lr,
        "seed": args.seed,
    }
    kw = {k: v for k, v in kw.items() if v is not None}
    search = {}
    for _, k, v in _set_items(args.set):  # the training data's fields, else the search's
        (kw if k in VIEW_HEAD_SET_FIELDS else search)[k] = _parse_value(v)
    cfg = ViewHeadConfig(search=search, **kw)
    if args.resume and _check_resumed_settings(args, cfg.to_dict()):
        cfg = ViewHeadConfig(**json.loads((Path(args.out) / "config.json").read_text()))
    result = train_view_head(
        cfg, args.init_from, args.out, resume=args.resume, max_minutes=args.max_minutes,
        progress=not args.no_progress,
    )  # fmt: skip
    ev = ", ".join(f"{k} {v:.3g}" for k, v in result["last_eval"].items())
    minutes = result["train_seconds"] / 60
    print(
        f"trained {result['step']} steps in {minutes:.1f} min; held-out {ev}; run folder {args.out}"
    )
    return 0
