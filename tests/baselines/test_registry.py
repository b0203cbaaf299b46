"""The one list of pose methods: every caller reads it, so a method registered once shows up
in the command lines, the defaults and the figures."""

import argparse

import pytest
import torch

from sparsepose_lite.baselines import base, registry
from sparsepose_lite.baselines.registry import MethodInfo, method_spec, registered_methods
from sparsepose_lite.evaluation import cli as evaluate_cli
from sparsepose_lite.figures import curves
from sparsepose_lite.model import PipelineConfig, PosePipeline
from sparsepose_lite.model.inference import save_model
from sparsepose_lite.nvs import cli as nvs_cli
from sparsepose_lite.predict import cli as predict_cli
from sparsepose_lite.reproduce import cli as reproduce_cli
from sparsepose_lite.reproduce.plan import default_methods
from sparsepose_lite.search import SearchConfig

from ..model.conftest import tiny_config


def _help(configure, option: str) -> str:
    parser = argparse.ArgumentParser()
    configure(parser)
    action = next(a for a in parser._actions if option in a.option_strings)
    return action.help, action.default


def test_every_method_builds_or_names_its_missing_module(tmp_path):
    torch.manual_seed(0)
    save_model(PosePipeline.build(PipelineConfig(tiny_config(), SearchConfig())), tmp_path / "m.pt")
    for name in registered_methods():
        info = method_spec(name)
        try:
            method = base.get_method(name, checkpoint=str(tmp_path / "m.pt"))
        except base.MethodUnavailable as err:
            assert info.requires and f"'{info.requires[0]}'" in str(err), (name, err)
            continue
        assert isinstance(method, base.PoseMethod) and method.name == name
        assert info.learned == info.needs_checkpoint and info.kind in registry.KINDS


def test_colours_are_unique_and_a_taken_colour_is_refused(scratch_registry):
    colours = [method_spec(m).color for m in registered_methods()]
    assert None not in colours and len(set(colours)) == len(colours)
    with pytest.raises(ValueError, match="colour 'tab:red' is sparsepose's"):
        registry.register(MethodInfo("red-test", lambda: None, color="tab:red"))


def test_the_help_texts_list_exactly_the_registry():
    names = registered_methods()
    methods_help, default = _help(evaluate_cli.configure_parser, "--methods")
    listed = [part.split(" (")[0] for part in methods_help.split("of: ")[1].split("), ")]
    assert listed == names and default == registry.default_methods("evaluate")
    method_help, _ = _help(predict_cli.configure_parser, "--method")
    assert method_help.endswith(": " + ", ".join(names))
    reproduce_help, _ = _help(reproduce_cli.configure_parser, "--methods")
    assert f"default: {','.join(default_methods())};" in reproduce_help
    assert nvs_cli.DEFAULT_OPTION == ",".join(["gt", *registry.default_methods("nvs")])


def test_a_registered_method_reaches_every_caller(scratch_registry):
    @base.register_method(
        "mine-test",
        needs_checkpoint=True,
        needs_search=True,
        color="tab:cyan",
        label="Mine",
        defaults=("reproduce", "nvs"),
    )
    class Mine(base.PoseMethod):
        """A test method."""

        def __init__(self, checkpoint):
            self.checkpoint = checkpoint

        def predict(self, problem):
            raise NotImplementedError

    methods_help, _ = _help(evaluate_cli.configure_parser, "--methods")
    assert ", mine-test (A test method.) (default: " in methods_help
    assert default_methods()[-1] == "mine-test"
    assert "mine-test" not in default_methods(learned=False)
    assert registry.default_methods("nvs")[-3:] == ["mine-test", "opencv", "colmap"]
    assert "mine-test" in registry.search_methods()
    assert curves._style("mine-test", 0)["color"] == "tab:cyan"
    assert registry.method_label("mine-test") == "Mine"
    assert base.get_method("mine-test", checkpoint="w.pt").name == "mine-test"


def test_bad_entries_are_refused():
    with pytest.raises(ValueError, match="kind must be one of"):
        MethodInfo("x", lambda: None, kind="oracle")
    with pytest.raises(ValueError, match="no command"):
        MethodInfo("x", lambda: None, defaults=("train",))
    with pytest.raises(ValueError, match="no command 'train'"):
        registry.default_methods("train")
