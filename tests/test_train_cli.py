"""``sparsepose-lite train``'s inputs: the flags' mapping onto the run config, one input side,
the training data of a CO3D-format root, and bad input refused with one line."""

import argparse
import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from sparsepose_lite.cli import main
from sparsepose_lite.train import (
    RunConfig,
    config_from_args,
    configure_parser,
    get_run_preset,
    train,
)
from sparsepose_lite.train.data import training_dataset
from sparsepose_lite.world import TEST_CATEGORIES, TRAIN_CATEGORIES
from tests.test_train import tiny_config

SAMPLE = str(Path(__file__).parent.parent / "data" / "synthetic" / "sample")


def args_of(*argv):
    p = argparse.ArgumentParser()
    configure_parser(p)
    return config_from_args(p.parse_args(["--out", "x", *argv]))


def test_cli_steps_override_scales_the_schedule():
    base = get_run_preset("quick")
    cfg = args_of("--steps", str(2 * base.steps))
    assert cfg.lr_decay_step == 2 * base.lr_decay_step
    assert [s for s, _ in cfg.curriculum] == [2 * s for s, _ in base.curriculum]
    cfg = args_of("--steps", "100", "--curriculum", "0:6")
    assert cfg.curriculum == ((0, 6),) and cfg.lr_decay_step == round(
        base.lr_decay_step * 100 / base.steps
    )


def test_set_adds_to_the_presets_switches():
    base = get_run_preset("quick")
    assert base.model_overrides["encoder_input"] == "paired"
    cfg = args_of("--set", "robust_loss=false")
    assert cfg.model_overrides == {**base.model_overrides, "robust_loss": False}


def test_image_size_workers_and_data_subset_flags():
    assert get_run_preset("quick").num_workers == 1
    cfg = args_of("--image-size", "96", "--workers", "3", "--data-subset", "fewview_dev")
    assert (cfg.image_size, cfg.num_workers, cfg.data_subset) == (96, 3, "fewview_dev")
    assert "image_size" not in cfg.model_overrides
    assert args_of("--workers", "0").num_workers == 0
    for argv, message in (
        (("--image-size", "0"), "--image-size 0: below the smallest image side"),
        (("--workers", "-1"), "--workers -1: must be 0 or more"),
    ):
        with pytest.raises(ValueError, match=message):
            args_of(*argv)


def test_an_image_side_below_the_models_smallest_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--image-size", "8", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sparsepose-lite train: error: --image-size 8: below the smallest")
    assert len(err.splitlines()) == 1 and not out.exists()
    from sparsepose_lite.model.config import SparsePoseConfig

    with pytest.raises(ValueError, match="image_size 8: below the smallest image side"):
        SparsePoseConfig(image_size=8)  # every path to a model meets the check


def test_the_input_side_is_one_setting():
    with pytest.raises(ValueError, match="--set image_size=96: the input side is one setting, "):
        args_of("--set", "image_size=96")
    with pytest.raises(ValueError, match=r"model_overrides: image_size=96; .*--image-size"):
        RunConfig(model_overrides={"image_size": 96})


def test_a_96_px_run_feeds_the_model_96_px_crops(tmp_path, monkeypatch):
    import torch

    from sparsepose_lite.model import SparsePose

    sides, forward = [], SparsePose.forward

    def spy(self, images, *args, **kw):
        sides.append((self.cfg.image_size, *images.shape[-2:]))
        return forward(self, images, *args, **kw)

    monkeypatch.setattr(SparsePose, "forward", spy)
    cfg = tiny_config(steps=1, eval_every=100, image_size=96)
    train(cfg, tmp_path / "run", progress=False)
    # the training step and the held-out evaluation both see 96-px crops in a 96-px model
    assert len(sides) >= 2 and set(sides) == {(96, 96, 96)}, set(sides)
    saved = torch.load(tmp_path / "run" / "model.pt", weights_only=True)
    assert saved["config"]["image_size"] == 96


def test_dino_without_timm_is_one_line_naming_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "timm", None)  # importing timm now fails
    out = tmp_path / "run"
    argv = ["train", "--preset", "paper", "--out", str(out), "--set", "encoder=dino"]
    assert main(argv + ["--set", "encoder_weights=dino.pth", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "pip install 'sparsepose-lite[dino]'" in err, err
    assert not out.exists()


# ----------------------------------------------------------------------------- a CO3D root


def test_a_root_trains_on_its_train_split_only(tmp_path, capsys):
    # the committed sample holds both splits: one sequence per train category, and held-out ones
    cfg = tiny_config(data=SAMPLE, steps=10, batch_size=2, train_length=4000, eval_every=100)
    ds = training_dataset(cfg, None)
    assert {s.category for s in ds.sequences} == set(TRAIN_CATEGORIES) and len(ds) == 16
    # more steps than one pass over the root (8 batches of 2) finish: the epoch is the root's
    r = train(cfg, tmp_path / "run", progress=False, max_minutes=3)
    assert r["step"] == 10
    out = capsys.readouterr().out
    assert f"training on the 16 train-split sequences of 16 categories of {SAMPLE}" in out


def test_a_root_that_cannot_fill_a_batch_is_refused_before_writing(tmp_path):
    cfg = tiny_config(data=SAMPLE, batch_size=17)
    with pytest.raises(ValueError, match="fewer than a batch of 17; pass --batch-size 16 or less"):
        train(cfg, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()
    # nor the on-the-fly world with fewer sequences per epoch than a batch
    with pytest.raises(ValueError, match="fewer than a batch of 4"):
        train(replace(tiny_config(), train_length=3, batch_size=4), tmp_path / "b", progress=False)


def test_a_root_without_a_train_split_or_its_set_lists_is_named(tmp_path):
    test_only = tmp_path / "test_only"
    test_only.mkdir()
    for c in TEST_CATEGORIES:
        os.symlink(Path(SAMPLE, c).resolve(), test_only / c)
    with pytest.raises(ValueError, match="no train-split sequences in its set_lists_synthetic"):
        train(tiny_config(data=str(test_only)), tmp_path / "a", progress=False)
    with pytest.raises(
        FileNotFoundError, match="set_lists_fewview_dev.json not found; .*--data-subset"
    ):
        train(tiny_config(data=SAMPLE, data_subset="fewview_dev"), tmp_path / "b", progress=False)


# ----------------------------------------------------------------------------- the view head


@pytest.mark.slow
def test_the_view_head_stage_trains_and_resumes(tmp_path, monkeypatch, capsys):
    import torch

    import sparsepose_lite.search.view_head as head_module
    import sparsepose_lite.train.view_head as vh
    from sparsepose_lite.model import shipped_checkpoint

    metrics = vh.view_head_metrics
    monkeypatch.setattr(vh, "view_head_metrics", lambda head, sequences: metrics(head, 2))
    loss, steps, stop_at = head_module.view_head_loss, [], [2]

    def counted_loss(*args, **kw):
        steps.append(len(steps) + 1)
        if steps[-1] in stop_at:
            raise KeyboardInterrupt  # as Ctrl-C: the run saves its checkpoint and stops
        return loss(*args, **kw)

    monkeypatch.setattr(head_module, "view_head_loss", counted_loss)
    out = tmp_path / "run"
    argv = ["train", "--stage", "view-head", "--init-from", str(shipped_checkpoint())]
    argv += ["--out", str(out), "--steps", "3", "--batch-size", "1", "--no-progress"]
    assert main(argv) == 130
    assert torch.load(out / "checkpoint.pt", weights_only=True)["step"] == 1
    stop_at.clear()
    assert main([*argv, "--resume"]) == 0
    assert len(steps) == 4  # the resumed run made steps 2 and 3 only
    assert torch.load(out / "checkpoint.pt", weights_only=True)["step"] == 3
    assert "trained 3 steps" in capsys.readouterr().out
    assert (out / "model.pt").is_file()


def test_the_view_head_stage_refuses_the_pose_stages_options(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["train", "--stage", "view-head", "--init-from", "model.pt", "--out", str(out)]
    given = ["--device", "cuda", "--image-size", "96", "--data", SAMPLE, "--workers", "0"]
    assert main([*argv, *given, "--preset", "quick", "--steps", "5"]) == 2  # quick: the default
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("sparsepose-lite train: error: "), err
    assert "does not use --device, --image-size, --data, --workers (" in err, err
    assert not out.exists()


def _view_head_argv(tmp_path, *extra):
    (tmp_path / "model.pt").write_bytes(b"")  # only named: train_view_head is replaced
    out = str(tmp_path / "run")
    return ["train", "--stage", "view-head", "--init-from", str(tmp_path / "model.pt"),
            "--out", out, "--no-progress", *extra]  # fmt: skip


def test_set_gives_the_view_heads_frames_and_the_searchs_fields(tmp_path, monkeypatch):
    import sparsepose_lite.train.view_head as vh

    seen = []

    def fake_train(cfg, *args, **kw):
        seen.append(cfg)
        return {"step": 0, "train_seconds": 0.0, "last_eval": {}}

    monkeypatch.setattr(vh, "train_view_head", fake_train)
    argv = _view_head_argv(tmp_path, "--set", "render_scales=[1,2,4]", "--set", "photo=0.3")
    assert main([*argv, "--set", "offsets=0"]) == 0
    cfg = seen[0]
    assert cfg.render_scales == (1, 2, 4) and cfg.photo == 0.3 and cfg.search == {"offsets": 0}
    assert vh.ViewHeadConfig(**cfg.to_dict()) == cfg  # as config.json reads back


@pytest.mark.parametrize(
    "item, expected",
    [("render_scales=[0,2]", "render_scales: expected integers >= 1"),
     ("render_scales=1.5", "render_scales: expected integers >= 1"),
     ("photo=2", "photo: expected a fraction in [0, 1], got 2")],
)  # fmt: skip
def test_bad_view_head_frames_are_refused_in_one_line(item, expected, tmp_path, capsys):
    assert main(_view_head_argv(tmp_path, "--set", item)) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"sparsepose-lite train: error: {expected}"), err
    assert len(err.splitlines()) == 1 and not (tmp_path / "run").exists()


def test_a_view_head_run_resumes_only_with_its_own_frames(tmp_path, capsys):
    from sparsepose_lite.files import atomic_write_text
    from sparsepose_lite.train.view_head import ViewHeadConfig

    saved = ViewHeadConfig(render_scales=(1, 2), photo=0.5).to_dict()
    (tmp_path / "run").mkdir()
    atomic_write_text(tmp_path / "run" / "config.json", json.dumps(saved))
    argv = _view_head_argv(tmp_path, "--resume", "--set", "render_scales=[1]", "--set", "photo=0.5")
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "other settings (old -> new: render_scales: [1, 2] -> [1])" in err, err


# ----------------------------------------------------------------------------- resuming


def _tiny_presets(monkeypatch) -> None:
    """The preset's flags on a tiny model and schedule, so that a run takes seconds."""
    import sparsepose_lite.train.cli as train_cli

    monkeypatch.setattr(
        train_cli,
        "get_run_preset",
        lambda name, **kw: tiny_config(**{"steps": 1, "eval_every": 100, **kw}),
    )


def test_resume_with_other_settings_is_refused_naming_them(tmp_path, monkeypatch, capsys):
    _tiny_presets(monkeypatch)
    run = str(tmp_path / "run")
    argv = ["train", "--out", run, "--no-progress", "--lr", "0.002"]
    assert main(argv) == 0
    first = (tmp_path / "run" / "config.json").read_bytes()
    capsys.readouterr()
    for option, old, new in (
        (["--lr", "0.01"], "0.002", "0.01"),
        (["--batch-size", "3"], "2", "3"),
        (["--views", "3-5"], "[3, 4]", "[3, 5]"),
    ):
        assert main([*argv, "--resume", *option]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith("sparsepose-lite train: error: "), err
        assert "holds a training run with other settings (old -> new: " in err, err
        key = option[0][2:].replace("-", "_")
        assert f"{key}: {old} -> {new})" in err, err
        assert "use the same settings to resume, or a new --out" in err, err
    assert (tmp_path / "run" / "config.json").read_bytes() == first
    assert main([*argv, "--resume"]) == 0  # the same settings resume


def test_resume_alone_continues_with_the_saved_settings(tmp_path, monkeypatch, capsys):
    _tiny_presets(monkeypatch)
    run = str(tmp_path / "run")
    assert main(["train", "--out", run, "--no-progress", "--lr", "0.002", "--batch-size", "3"]) == 0
    first = (tmp_path / "run" / "config.json").read_bytes()
    # only how to run, none of what to train: the saved settings, not the defaults
    assert main(["train", "--out", run, "--resume", "--no-progress", "--max-minutes", "5"]) == 0
    assert (tmp_path / "run" / "config.json").read_bytes() == first


def test_more_views_than_the_model_takes_are_refused_before_the_run_folder_is_written(
    tmp_path, capsys
):
    out = tmp_path / "run"
    argv = ["train", "--out", str(out), "--views", "3-50", "--steps", "1", "--no-progress"]
    assert main(argv + ["--batch-size", "1", "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sparsepose-lite train: error: --views 3-50") and "at most 16" in err
    assert len(err.splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize(
    "item, expected",
    [
        ("n_points=abc", "n_points expects an integer, got 'abc'"),
        ("n_points=1.5", "n_points expects an integer, got 1.5"),
        ("robust_loss=3", "robust_loss expects true or false, got 3"),
        ("cnn_channels=16", "cnn_channels expects a JSON list"),
        ("no_such_field=1", "no_such_field is not a field of the model config"),
    ],
)
def test_set_names_the_field_and_the_type_it_expects(item, expected, tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path / "run"), "--set", item]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"sparsepose-lite train: error: --set {item}: {expected}")
    assert len(err.splitlines()) == 1 and not (tmp_path / "run").exists()


@pytest.mark.parametrize("stage", ["pose", "view-head"])
def test_set_without_a_value_is_refused_in_either_stage(tmp_path, capsys, stage):
    (tmp_path / "model.pt").write_bytes(b"")  # only named: the refusal comes first
    argv = ["train", "--out", str(tmp_path / "run"), "--stage", stage, "--set", "n_points"]
    assert main([*argv, "--init-from", str(tmp_path / "model.pt")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "sparsepose-lite train: error: --set 'n_points': expected FIELD=VALUE", err
