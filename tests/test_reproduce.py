import dataclasses
import json
import re

import matplotlib
import pytest
import torch

from sparsepose_lite import cli
from sparsepose_lite import reproduce as rp
from sparsepose_lite.baselines.registry import search_methods
from sparsepose_lite.figures import FIGURES

matplotlib.use("Agg")

TINY = dict(
    image_size=32,
    cnn_channels=(8, 16, 16, 16),
    feature_dim=8,
    global_dim=16,
    init_dim=16,
    init_layers=1,
    init_heads=2,
    init_ff_dim=16,
    init_mlp_hidden=16,
    refine_steps=2,
    n_points=8,
    refine_dim=16,
    refine_layers=1,
    refine_heads=2,
    refine_ff_dim=16,
    lstm_dim=16,
    pose_mlp_hidden=16,
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One tiny reproduce run: the test set absent (generated), 1 sequence, C = 3 and 4,
    the floors and the learned method."""
    from sparsepose_lite.model import SparsePose, SparsePoseConfig
    from sparsepose_lite.model.inference import save_model
    from sparsepose_lite.world import TEST_CATEGORIES

    d = tmp_path_factory.mktemp("reproduce")
    torch.manual_seed(0)
    save_model(SparsePose(SparsePoseConfig(**TINY)), d / "tiny.pt")
    plan = rp.make_plan(
        "quick",
        checkpoint=d / "tiny.pt",
        data=d / "data" / "test",
        methods=["identity", "random", "sparsepose"],
        sequences=1,
        views=[3, 4],
        categories=[TEST_CATEGORIES[0]],
        generate={"frames": 12, "image_size": 32, "seed": 0},
        pose_views=[3],
        pose_sequences=1,
        steps_views=[3],
        steps_sequences=1,
    )
    res = rp.reproduce(plan, d / "results", command="test-run", progress=False)
    return d, plan, res


def _table(md: str, title: str) -> dict[str, list[str]]:
    """The rows of the markdown table under ``### title``: {first cell: other cells}."""
    block = md.split(f"### {title}", 1)[1].split("\n\n", 2)[1]
    rows = {}
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows.setdefault(cells[0], []).append(cells[1:])
    return rows


def test_report_has_the_tables_figures_machine_and_timing(run):
    d, plan, res = run
    out = d / "results"
    report = (out / "REPORT.md").read_text()
    assert res["report"] == out / "REPORT.md"
    assert "Made by `test-run`" in report
    for section in ("## Plan", "## Machine", "## Results", "## Targets", "## Timing", "## Figures"):
        assert section in report
    assert "cores: " in report and "torch: " in report
    # the RRA@15 table: one row per method, one column per C, the values of summary.json
    summary = json.loads((out / "eval" / "summary.json").read_text())
    assert "| method | C=3 | C=4 |" in report
    table = _table(report, "RRA@15 (%)")
    assert set(table) == {"identity", "random", "sparsepose"}
    for m, (cells,) in table.items():
        want = [f"{100 * summary['results'][m][c]['mean']['rra@15']:.1f}" for c in ("3", "4")]
        assert cells == want
    # every figure linked exists, and the timing table names our method
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    # every figure but the ablations (none were run): rot_trans, ..., angles
    assert links == [f"figures/{n}.png" for n in FIGURES if n != "ablations"]
    for link in links:
        assert (out / link).is_file() and (out / link).stat().st_size > 2000
    assert "| sparsepose |" in report.split("## Timing", 1)[1]
    assert "| total |" in report
    assert (d / "data" / "test" / "generate_test.json").is_file()  # the test set was generated
    saved = json.loads((out / "reproduce.json").read_text())
    assert saved["plan"]["views"] == [3, 4] and saved["stages"]["total"] > 0


def test_a_second_run_resumes(run):
    d, plan, _ = run
    records = (d / "results" / "eval" / "records.jsonl").read_text()
    assert len(records.splitlines()) == 3 * 2  # methods x C, one sequence
    res = rp.reproduce(plan, d / "results", command="again", progress=False)
    assert (d / "results" / "eval" / "records.jsonl").read_text() == records  # nothing redone
    assert "Made by `again`" in res["report"].read_text()
    assert "'generated': 0" in res["report"].read_text()


def test_missing_checkpoint_says_where_and_how(tmp_path, capsys):
    plan = rp.make_plan("quick", checkpoint=tmp_path / "nope.pt", data=tmp_path / "data")
    with pytest.raises(FileNotFoundError, match=r"nope\.pt.*sparsepose-lite train"):
        rp.reproduce(plan, tmp_path / "out", progress=False)
    assert not (tmp_path / "data").exists()  # failed before any work
    code = cli.main(
        [
            "reproduce",
            "--quick",
            "--checkpoint",
            str(tmp_path / "nope.pt"),
            "--data",
            str(tmp_path / "data"),
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.pt" in err[0]


def test_plans():
    quick = rp.make_plan("quick", checkpoint="m.pt")
    assert quick.sequences == 1 and quick.views == [3, 5, 7, 9] and not quick.ablations
    assert {"identity", "random", "opencv", "sparsepose", "init"} <= set(quick.methods)
    full = rp.make_plan("full", checkpoint="m.pt")
    assert full.sequences * 8 >= 100 and full.views == list(range(3, 10)) and full.ablations
    assert rp.make_plan("quick", checkpoint="m.pt", sequences=3).sequences == 3
    assert str(rp.DEFAULT_CHECKPOINT).endswith("sparsepose_lite/checkpoints/sparsepose-quick.pt")
    with pytest.raises(ValueError, match="mode"):
        rp.make_plan("slow")


def test_ablations_are_refiner_fine_tunes_on_the_checkpoint_trunk(run, tmp_path, monkeypatch):
    """The wiring of --full's ablations (training itself is tested in test_train): each switch
    of ABLATIONS but (1) once, a fresh refiner on the checkpoint's frozen trunk, one budget;
    (1) the checkpoint's own initial estimate; every one evaluated into ablations/NAME."""
    import sparsepose_lite.train as train_mod
    from sparsepose_lite.figures import ABLATIONS, find_ablations
    from sparsepose_lite.model import load_model
    from sparsepose_lite.model.inference import save_model
    from sparsepose_lite.reproduce.ablations import ABLATION_LR, PAPER_LOSS

    d, plan, _ = run
    calls = []

    def fake_train(cfg, out_dir, resume=False, progress=True, **kw):
        calls.append((cfg, out_dir, resume))
        save_model(load_model(cfg.init_from).paper, out_dir / "model.pt")
        return {"step": cfg.steps}

    monkeypatch.setattr(train_mod, "train", fake_train)
    info = rp.run_ablations(
        dataclasses.replace(plan, ablations=True, ablation_steps=7, views=[3]),
        tmp_path,
        progress=False,
    )
    trained = [n for n, (_, sw) in ABLATIONS.items() if not sw.get("init_only")]
    assert [c[1].parent.name for c in calls] == trained
    shipped = load_model(plan.checkpoint).paper
    for (cfg, _, _), name in zip(calls, trained, strict=True):
        switch = ABLATIONS[name][1]
        assert cfg.train_only == ("refiner",) and cfg.steps == 7 and cfg.lr == ABLATION_LR
        start = load_model(cfg.init_from).paper
        assert start.cfg == shipped.cfg.replace(**{**PAPER_LOSS, **switch})
        for part in ("encoder", "initializer"):  # the shared trunk, bit for bit
            mine = getattr(start, part).state_dict()
            for k, v in getattr(shipped, part).state_dict().items():
                assert k not in mine or torch.equal(mine[k], v), (name, k)
    no_robust = next(c[0] for c in calls if c[1].parent.name == "no_robust")
    assert no_robust.model_overrides["robust_loss"] is False  # (6) differs from the full model
    assert calls[0][0].model_overrides["robust_loss"] is True
    assert len({c[0].batch_size for c in calls}) == 1 and info["budget"]["steps"] == 7
    found, missing = find_ablations(tmp_path / "ablations")
    assert set(found) == set(ABLATIONS) and missing == []
    assert {r["method"] for r in found["init_only"]} == {"init"}


def test_figures_cli_on_a_reproduce_folder_reuses_its_caches(run):
    d, _, _ = run
    figs = d / "results" / "figures"
    before = (figs / "lstm_steps.csv").stat().st_mtime_ns
    assert cli.main(["figures", "--results", str(d / "results"), "--only", "lstm_steps"]) == 0
    assert (figs / "lstm_steps.csv").stat().st_mtime_ns == before  # same checkpoint: cached
    assert not (d / "results" / "eval" / "figures").exists()


def test_check_targets_reads_the_gaps():
    def summary(sp, init, colmap):
        res = {
            m: {c: {"mean": {"rra@15": v / 100}} for c, v in zip(("3", "9"), vals, strict=True)}
            for m, vals in (("sparsepose", sp), ("init", init), ("colmap", colmap))
        }
        return {"views": [3, 9], "results": res}

    timing = [{"method": "colmap", "seconds": 2.0}, {"method": "sparsepose", "seconds": 0.05}]
    lines = rp.check_targets(summary((60, 80), (40, 79.5), (20, 50)), 9, timing)
    text = "\n".join(lines)
    assert "beats colmap by at least 30 points in RRA@15 at every C: **met**" in text
    assert "beats init in RRA@15 at every C: **met, but by under 1 point" in text
    assert "(40x)" in text and "faster than colmap per 9-view sequence: **met**" in text
    lines = rp.check_targets(summary((60, 70), (60, 60), (20, 50)), 9, timing)
    text = "\n".join(lines)
    assert (
        "at least 30 points in RRA@15 at every C: **not met** (gap per C: 3: +40.0, 9: +20.0)"
        in text
    )
    assert "beats init in RRA@15 at every C: **not met**" in text


def test_search_methods_skipped_without_a_search_stage(tmp_path, capsys):
    """The defaults include the search methods; a checkpoint without a search stage drops
    them, noted in the plan, and one with it keeps them."""
    from sparsepose_lite.model import PipelineConfig, PosePipeline, SparsePose, SparsePoseConfig
    from sparsepose_lite.model.inference import save_model
    from sparsepose_lite.reproduce.run import without_absent_stages
    from sparsepose_lite.search import SearchConfig

    torch.manual_seed(0)
    save_model(SparsePose(SparsePoseConfig(**TINY)), tmp_path / "plain.pt")
    with_search = PipelineConfig(SparsePoseConfig(**TINY), SearchConfig())
    save_model(PosePipeline.build(with_search), tmp_path / "search.pt")
    plan = rp.make_plan("quick", checkpoint=tmp_path / "plain.pt")
    assert set(search_methods()) <= set(plan.methods)
    dropped = without_absent_stages(plan)
    assert not set(search_methods()) & set(dropped.methods)
    assert "sparsepose" in dropped.methods and "no search stage" in dropped.describe()
    assert "no search stage" in capsys.readouterr().out
    kept = without_absent_stages(dataclasses.replace(plan, checkpoint=str(tmp_path / "search.pt")))
    assert kept.methods == plan.methods
