import pytest

from sparsepose_lite.model.config import (
    ABLATIONS,
    PRESETS,
    SparsePoseConfig,
    config_differences,
    get_preset,
)
from sparsepose_lite.train import get_run_preset


def test_round_trip_and_replace():
    cfg = get_preset("cpu")
    assert SparsePoseConfig.from_dict(cfg.to_dict()) == cfg
    # lists (as JSON would give) become tuples again
    d = cfg.to_dict()
    d["cnn_channels"] = list(d["cnn_channels"])
    assert SparsePoseConfig.from_dict(d) == cfg
    other = cfg.replace(n_points=64)
    assert config_differences(cfg, other) == {"n_points": (128, 64)}


def test_paper_preset_is_the_papers_table():
    m, t = get_preset("paper"), get_run_preset("paper")
    assert (m.encoder, m.dino_arch, m.freeze_encoder) == ("dino", "vit_base_patch8_224", True)
    assert (m.init_heads, m.refine_heads) == (8, 2)
    assert (m.init_ff_dim, m.refine_ff_dim) == (2048, 2048)
    assert (m.init_mlp_layers, m.pose_mlp_layers, m.init_mlp_hidden, m.pose_mlp_hidden) == (
        3,
        3,
        512,
        512,
    )
    assert (m.refine_steps, m.n_points, m.point_dim) == (10, 1000, 32)
    assert (t.steps, t.lr, t.lr_decay_step, t.lr_decay_factor) == (500_000, 1e-4, 250_000, 10.0)
    assert (t.views, t.batch_size, t.image_size, t.curriculum) == ((3, 9), 1, 224, ())
    assert t.model_preset == "paper"


def test_presets_valid_and_unknown_names():
    assert set(PRESETS) == {"cpu", "quick", "paper"}
    with pytest.raises(ValueError, match="unknown preset"):
        get_preset("huge")
    with pytest.raises(ValueError, match="refine_recurrence"):
        SparsePoseConfig(refine_recurrence="gru")
    with pytest.raises(ValueError, match="unknown SparsePoseConfig fields"):
        SparsePoseConfig.from_dict({"n_points": 3, "bogus": 1})
    with pytest.raises(ValueError, match="divisible"):
        SparsePoseConfig(init_dim=30, init_heads=8)


def test_ablations_are_the_papers_six_in_order_each_a_real_change():
    assert list(ABLATIONS)[0] == "full" and ABLATIONS["full"][1] == {}
    labels = [label for label, _ in list(ABLATIONS.values())[1:]]
    assert [label[:3] for label in labels] == [f"({i})" for i in range(1, 7)]
    base = get_preset("cpu")
    for name, (_, changes) in ABLATIONS.items():
        # every switch is a field, set away from the full model's value
        expected = {k: (getattr(base, k), v) for k, v in changes.items()}
        assert config_differences(base, base.replace(**changes)) == expected, name


@pytest.mark.parametrize(
    "retired", ["yaw_bins", "refine_gate_deg", "init_tokens", "detach_between_steps"]
)
def test_retired_switches_are_unknown_fields(retired):
    d = get_preset("cpu").to_dict()
    assert retired not in d
    with pytest.raises(ValueError, match=retired):
        SparsePoseConfig.from_dict({**d, retired: 0})
