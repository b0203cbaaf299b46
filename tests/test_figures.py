import csv
import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from sparsepose_lite import cli  # noqa: E402
from sparsepose_lite import figures as fg  # noqa: E402
from sparsepose_lite.evaluation import CSV_COLUMNS, RECORDS, evaluate  # noqa: E402
from sparsepose_lite.files import sha256_file  # noqa: E402
from sparsepose_lite.metrics import METRIC_KEYS as METRICS  # noqa: E402

from .generated import tiny_root  # noqa: E402


def _row(method, views, category, value, seconds):
    r = {"method": method, "views": views, "category": category, "sequences": 1, "failed": 0}
    r.update({k: value for k in METRICS})
    r.update(registered=1.0, seconds_per_sequence=seconds)
    return r


# hand-written: per (method, C) two categories whose mean is easy to compute by hand
ROWS = [
    _row("identity", 3, "a", 0.5, 1e-5),
    _row("identity", 3, "b", 0.25, 1e-5),
    _row("identity", 9, "a", 0.1, 1e-5),
    _row("identity", 9, "b", 0.3, 1e-5),
    _row("colmap", 3, "a", 0.0, 4.0),
    _row("colmap", 3, "b", 0.2, 6.0),
    _row("colmap", 9, "a", 0.4, 8.0),
    _row("colmap", 9, "b", 0.6, 12.0),
    _row("sparsepose", 3, "a", 0.8, 0.05),
    _row("sparsepose", 3, "b", 0.6, 0.05),
    _row("sparsepose", 9, "a", 0.9, 0.1),
    _row("sparsepose", 9, "b", 0.7, 0.1),
]
EXPECTED = {  # percent, mean over categories
    "identity": [37.5, 20.0],
    "colmap": [10.0, 50.0],
    "sparsepose": [70.0, 80.0],
}


def write_results(folder, rows=ROWS, data="unused"):
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    (folder / "evaluate.json").write_text(json.dumps({"data": str(data), "seed": 0}))
    return folder


def _lines(fig):
    return {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()}


def test_accuracy_lines_equal_the_csv_means(tmp_path):
    rows = fg.read_metrics_csv(write_results(tmp_path / "eval") / "metrics.csv")
    fig = fg.plot_accuracy_vs_views(rows, ("rra@15", "t@0.2", "cc@0.2"))
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel()
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert set(lines) == set(EXPECTED)
        for m, ys in EXPECTED.items():
            assert list(lines[m].get_xdata()) == [3, 9]
            assert lines[m].get_ydata() == pytest.approx(ys)
        assert lines["identity"].get_linestyle() == "--"  # floors dashed
        assert lines["sparsepose"].get_linestyle() == "-"
    plt.close(fig)


def test_make_figures_writes_pngs_pdfs_and_an_index(tmp_path):
    results = write_results(tmp_path / "eval")
    out = tmp_path / "figs"
    res = fg.make_figures(
        results, out, only=["rot_trans", "rot_trans_10_30", "ablations", "timing"], progress=False
    )
    for name in ("rot_trans", "rot_trans_10_30", "timing"):
        png, pdf = out / f"{name}.png", out / f"{name}.pdf"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 2000
        assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 1000
    index = (out / "README.md").read_text()
    for name in ("rot_trans", "rot_trans_10_30", "timing"):
        assert f"**{name}**" in index and fg.CAPTIONS[name] in index
    assert "lstm_steps**" not in index  # not asked for, not claimed
    # no ablation run found: no empty panel, and the index says why
    assert "ablations" not in res["written"] and not (out / "ablations.png").exists()
    assert "**ablations**" not in index
    assert "no ablation runs under" in res["skipped"]["ablations"]
    assert f"- ablations: {res['skipped']['ablations']}" in index
    assert (out / "timing.md").read_text().strip() == res["timing"]


def test_a_line_on_another_is_drawn_so_both_show(tmp_path):
    """init equal to sparsepose at every C: drawn under it solid, sparsepose dashed over it
    with hollow markers, and a note under the figure names the pair."""
    ours = [r for r in ROWS if r["method"] == "sparsepose"]
    init = [_row("init", r["views"], r["category"], r["rra@15"], 0.05) for r in ours]
    rows = [r for r in ROWS if r["method"] != "sparsepose"] + init + ours  # evaluate's order
    fig = fg.plot_accuracy_vs_views(rows, ("rra@15", "cc@0.2"))
    for ax in fig.axes:
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert list(lines)[-2:] == ["init", "sparsepose"]  # sparsepose drawn last, on top
        assert lines["init"].get_linestyle() == "-"
        assert lines["sparsepose"].get_linestyle() == "--"  # gaps show init beneath
        assert lines["sparsepose"].get_markerfacecolor() == "none"
        assert lines["sparsepose"].get_markersize() > lines["init"].get_markersize()
        assert lines["colmap"].get_linestyle() == "-"  # apart from every other line
        assert list(lines["sparsepose"].get_ydata()) == list(lines["init"].get_ydata())
    notes = " ".join(t.get_text() for t in fig.texts)
    assert "sparsepose (dashed, hollow markers) lies on init" in notes and "4 of 4" in notes
    plt.close(fig)
    # apart: no note, every learned line solid
    fig = fg.plot_accuracy_vs_views(ROWS, ("rra@15",))
    assert not fig.texts and _lines(fig)["sparsepose"].get_linestyle() == "-"
    assert _lines(fig)["sparsepose"].get_markerfacecolor() != "none"
    plt.close(fig)


def test_lstm_steps_legend_names_each_metric_and_floor_once():
    recs = [
        {"steps": k, "views": 3, "category": "a", **{m: v for m in METRICS}}
        for k, v in ((0, 0.2), (2, 0.3))
    ]
    fig = fg.plot_lstm_steps(recs, ROWS, trained_steps=2, metrics=("rra@15", "t@0.2"))
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[:2] == ["RRA@15", "t@0.2"] and labels[-1] == "trained with T = 2"
    assert sum("identity" in x for x in labels) == 1  # once, not once per metric
    lines = _lines(fig)
    assert lines["identity rra@15"].get_ydata()[0] == pytest.approx(37.5)  # its mean at C = 3
    assert lines["identity rra@15"].get_linestyle() == "--"
    assert ax.get_legend().get_texts()[0].get_fontsize() >= 8
    plt.close(fig)


def test_same_data_same_bytes(tmp_path):
    results = write_results(tmp_path / "eval")
    fg.make_figures(results, tmp_path / "a", only=["rot_trans"], progress=False)
    fg.make_figures(results, tmp_path / "b", only=["rot_trans"], progress=False)
    for ext in ("png", "pdf"):
        a = (tmp_path / "a" / f"rot_trans.{ext}").read_bytes()
        assert a == (tmp_path / "b" / f"rot_trans.{ext}").read_bytes()


def test_timing_table_ratio_to_ours():
    C, table = fg.timing_rows(ROWS)
    assert C == 9
    by = {r["method"]: r for r in table}
    assert by["colmap"]["seconds"] == pytest.approx(10.0)
    assert by["colmap"]["ratio"] == pytest.approx(100.0)
    assert by["sparsepose"]["ratio"] == pytest.approx(1.0)
    md = fg.timing_markdown(C, table)
    assert "| colmap | 10 | 100x |" in md
    fig = fg.plot_timing(C, table)
    bars = [p.get_width() for p in fig.axes[0].patches]
    assert bars == pytest.approx([1e-5, 10.0, 0.1])
    plt.close(fig)
    # no C = 9 evaluated: the largest C
    assert fg.timing_rows([r for r in ROWS if r["views"] == 3])[0] == 3


def test_ablations_found_and_missing_are_listed(tmp_path):
    abl = tmp_path / "ablations"
    full = [_row("sparsepose", c, "a", v, 0.1) for c, v in ((3, 0.5), (9, 0.7))]
    mlp = [_row("sparsepose", c, "a", v, 0.1) for c, v in ((3, 0.2), (9, 0.4))]
    write_results(abl / "full", full)
    write_results(abl / "mlp", mlp)
    found, missing = fg.find_ablations(abl)
    assert set(found) == {"full", "mlp"}
    assert missing == [n for n in fg.ABLATIONS if n not in ("full", "mlp")]
    fig = fg.plot_ablations(
        found, missing, fg.read_metrics_csv(write_results(tmp_path / "e") / "metrics.csv")
    )
    lines = _lines(fig)
    assert lines["full"].get_ydata() == pytest.approx([50.0, 70.0])
    assert lines["mlp"].get_ydata() == pytest.approx([20.0, 40.0])
    assert lines["identity"].get_linestyle() == "--"
    text = " ".join(t.get_text() for t in fig.axes[0].texts)
    for name in missing:
        assert fg.ABLATIONS[name][0] in text
    plt.close(fig)


def _example(R_gt, t_gt, R, t, registered):
    return {
        "method": "m",
        "views": len(registered),
        "category": "a",
        "sequence": "a_0",
        "R": R.tolist(),
        "t": t.tolist(),
        "R_gt": R_gt.tolist(),
        "t_gt": t_gt.tolist(),
        "registered": registered,
    }


def _orbit(C):
    from sparsepose_lite.cameras import look_at

    a = torch.linspace(0, 5.0, C, dtype=torch.float64)
    eye = torch.stack([2 * a.cos(), 2 * a.sin(), 0.5 + 0 * a], -1)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand(C, 3)
    return look_at(eye, torch.zeros(C, 3, dtype=torch.float64), up)


def test_centres_of_a_similar_prediction_align_onto_the_ground_truth():
    from sparsepose_lite.cameras import camera_centers
    from sparsepose_lite.rotations import random_rotations

    R_gt, t_gt = _orbit(5)
    # the same cameras in another world frame: x' = s Q x + d, so R' = R Q^T, t' = s t - R' d
    Q = random_rotations(1, generator=torch.Generator().manual_seed(0), dtype=torch.float64)[0]
    s, d = 3.0, torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    R = R_gt @ Q.T
    t = s * t_gt - (R @ d[:, None])[..., 0]
    gt, pred = fg.aligned_centers(_example(R_gt, t_gt, R, t, [True] * 5))
    assert torch.allclose(gt, camera_centers(R_gt, t_gt))
    assert torch.allclose(pred, gt, atol=1e-8)
    # fewer than 3 registered: no alignment, a gray "failed" box in the figure
    ex = _example(R_gt, t_gt, R, t, [True, True, False, False, False])
    assert fg.aligned_centers(ex)[1] is None
    fig = fg.plot_camera_centers([ex, {**_example(R_gt, t_gt, R, t, [True] * 5), "method": "n"}])
    failed, ok = fig.axes
    assert any("failed" in t.get_text() for t in failed.texts)
    assert any(p.get_facecolor()[:3] == pytest.approx((0.6,) * 3) for p in failed.patches)
    assert not any("failed" in t.get_text() for t in ok.texts)
    plt.close(fig)


def test_lstm_steps_curve_averages_categories_then_views():
    recs = [
        {"steps": 0, "views": 3, "category": "a", "rra@15": 0.0},
        {"steps": 0, "views": 3, "category": "b", "rra@15": 1.0},
        {"steps": 0, "views": 5, "category": "a", "rra@15": 1.0},
        {"steps": 1, "views": 3, "category": "a", "rra@15": 1.0},
        {"steps": 1, "views": 5, "category": "a", "rra@15": 0.0},
    ]
    assert fg.lstm_steps_curve(recs, "rra@15") == ([0, 1], [75.0, 50.0])


# ----------------------------------------------------------------------------- with a model


def tiny_config(**kw):
    from sparsepose_lite.model import SparsePoseConfig

    from .test_reproduce import TINY  # one tiny model for the figure and reproduce tests

    base = dict(TINY, update_init_scale=0.3)
    base.update(kw)
    return SparsePoseConfig(**base)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from sparsepose_lite.model import SparsePose
    from sparsepose_lite.model.inference import save_model

    d = tmp_path_factory.mktemp("tiny")
    tiny_root(d / "root")
    torch.manual_seed(0)
    save_model(SparsePose(tiny_config()), d / "model.pt")
    return d


def test_step_k_of_a_long_run_is_a_k_step_run(tiny):
    from sparsepose_lite.model.inference import load_model, predict_poses

    model = load_model(tiny / "model.pt")
    images, K = torch.rand(4, 3, 32, 32, generator=torch.Generator().manual_seed(1)), None
    K = torch.tensor([[30.0, 0, 15.5], [0, 30.0, 15.5], [0, 0, 1]])
    short = predict_poses(model, images, K, return_steps=True, seed=3)
    model.refiner.cfg = model.refiner.cfg.replace(refine_steps=5)
    long = predict_poses(model, images, K, return_steps=True, seed=3)
    assert long["R_steps"].shape[0] == 6
    assert torch.allclose(long["R_steps"][:3], short["R_steps"], atol=1e-6)
    assert torch.allclose(long["t_steps"][:3], short["t_steps"], atol=1e-6)
    assert not torch.allclose(long["R_steps"][5], long["R_steps"][0])  # the steps do move


def test_figure_poses_are_the_evaluations_poses(tiny, tmp_path):
    """The re-run figures see exactly what evaluate gave the method: the poses that evaluate's
    own call returned equal the LSTM-steps run at the trained T (and at 0: init), and the
    camera-centre examples."""
    from sparsepose_lite.baselines import base, register_method
    from sparsepose_lite.baselines.learned import InitialEstimate, SparsePoseMethod
    from sparsepose_lite.figures.make import stored_poses

    seen = {}

    def probe(cls, name):
        @register_method(name, needs_checkpoint=True, replace=True)
        class Probe(cls):
            def predict(self, problem):
                res = super().predict(problem)
                seen[name, problem.name] = res.R.clone().double()
                return res

        return Probe

    probe(SparsePoseMethod, "sp-probe")
    probe(InitialEstimate, "init-probe")
    try:
        evaluate(
            tiny / "root",
            ["sp-probe", "init-probe"],
            [3, 4],
            1,
            tmp_path / "eval",
            checkpoint=str(tiny / "model.pt"),
            progress=False,
        )
        runs = list(
            fg.lstm_steps_poses(tiny / "model.pt", tiny / "root", [3, 4], 1, 5, progress=False)
        )
        examples = fg.compute_pose_examples(
            tiny / "root",
            ["sp-probe"],
            [3, 4],
            2,
            checkpoint=str(tiny / "model.pt"),
            progress=False,
        )
        stored = stored_poses(tmp_path / "eval", sha256_file(tiny / "model.pt"))
        not_ours = stored_poses(tmp_path / "eval", "another-checkpoint")
    finally:
        base._REGISTRY.pop("sp-probe", None)
        base._REGISTRY.pop("init-probe", None)
    assert len(runs) == 4 and len(examples) == 4  # 2 C x 2 categories
    for C, seq, _, R_steps, _ in runs:
        name = f"{seq.category}/{seq.sequence_name} C={C}"
        assert R_steps.shape[0] == 6
        assert torch.allclose(R_steps[2].double(), seen["sp-probe", name], atol=1e-5)
        assert torch.allclose(R_steps[0].double(), seen["init-probe", name], atol=1e-5)
        assert not torch.allclose(R_steps[2], R_steps[0], atol=1e-3)  # a test that can fail
    for e in examples:
        name = f"{e['category']}/{e['sequence']} C={e['views']}"
        assert torch.allclose(
            torch.tensor(e["R"], dtype=torch.float64), seen["sp-probe", name], atol=1e-6
        )
    # the figure takes the poses evaluate stored instead of running the method again
    assert len(stored) == 8 and not_ours == {}  # 2 methods x 2 C x 2 categories
    seen.clear()
    reused = fg.compute_pose_examples(
        tiny / "root", ["sp-probe"], [3, 4], 2, progress=False, stored=stored
    )
    assert seen == {}  # not run (no checkpoint given, and no method registered now)
    for a, b in zip(examples, reused, strict=True):
        assert a["sequence"] == b["sequence"] and a["registered"] == b["registered"]
        assert torch.allclose(torch.tensor(a["R"]), torch.tensor(b["R"]), atol=1e-5)


def test_lstm_steps_records(tiny):
    recs = fg.lstm_steps_records(
        tiny / "model.pt", tiny / "root", [3, 4], 1, (0, 1, 2, 5), progress=False
    )
    assert sorted({r["steps"] for r in recs}) == [0, 1, 2, 5]
    assert len(recs) == 4 * 2 * 2  # steps x C x categories
    assert all(0.0 <= r[k] <= 1.0 for r in recs for k in METRICS)


def test_make_figures_reruns_then_reuses_its_caches(tiny, tmp_path):
    results = tmp_path / "eval"
    evaluate(
        tiny / "root",
        ["identity", "random", "sparsepose"],
        [3, 4],
        1,
        results,
        checkpoint=str(tiny / "model.pt"),
        progress=False,
    )
    out = tmp_path / "figs"
    res = fg.make_figures(
        results,
        out,
        checkpoint=tiny / "model.pt",
        pose_views=(3,),
        pose_sequences=1,
        steps=(0, 1, 2),
        progress=False,
    )
    assert set(res["written"]) == set(fg.FIGURES) - {"ablations"}  # no ablation runs
    poses = [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]
    assert {p["method"] for p in poses} == {"identity", "sparsepose"}
    steps = list(csv.DictReader(open(out / "lstm_steps.csv")))
    assert {int(r["steps"]) for r in steps} == {0, 1, 2}
    fig_lines = _lines(fg.plot_lstm_steps(fg.read_lstm_steps_csv(out / "lstm_steps.csv")))
    assert list(fig_lines["rra@15"].get_xdata()) == [0, 1, 2]
    plt.close("all")
    # a reader without data or checkpoint: the caches make the same figures
    (results / "evaluate.json").write_text(json.dumps({"data": "/nonexistent", "seed": 0}))
    before = (out / "poses.jsonl").read_bytes()
    res2 = fg.make_figures(results, out, only=["camera_centers", "lstm_steps"], progress=False)
    assert set(res2["written"]) == {"camera_centers", "lstm_steps"}
    assert (out / "poses.jsonl").read_bytes() == before
    # the T the model was trained with came from the caches' settings, not the checkpoint
    assert json.loads((out / fg.CACHE_KEYS).read_text())["lstm_steps.csv"]["trained_steps"] == 2


def test_make_figures_reruns_only_the_evaluated_categories(tiny, tmp_path):
    from sparsepose_lite.data.co3d import list_categories

    first, *others = list_categories(tiny / "root")
    assert others  # the root holds more than the evaluated category
    results = tmp_path / "eval"
    evaluate(
        tiny / "root",
        ["identity", "sparsepose"],
        [3],
        1,
        results,
        checkpoint=str(tiny / "model.pt"),
        categories=[first],
        progress=False,
    )
    out = tmp_path / "figs"
    fg.make_figures(
        results,
        out,
        checkpoint=tiny / "model.pt",
        pose_views=(3,),
        pose_sequences=2,
        steps=(0, 2),
        only=["camera_centers", "lstm_steps"],
        progress=False,
    )
    steps = fg.read_lstm_steps_csv(out / "lstm_steps.csv")
    poses = [json.loads(x) for x in (out / "poses.jsonl").read_text().splitlines()]
    assert {r["category"] for r in steps} == {first} == {p["category"] for p in poses}
    # step 2 (the trained T) is what evaluate scored for sparsepose on that sequence
    summary = json.loads((results / "summary.json").read_text())
    at_t = [r["rra@15"] for r in steps if r["steps"] == 2]
    assert at_t == [pytest.approx(summary["results"]["sparsepose"]["3"]["mean"]["rra@15"])]


def test_cli_figures(tmp_path, capsys):
    results = write_results(tmp_path / "eval")
    assert cli.main(["figures", "--results", str(results), "--only", "rot_trans,timing"]) == 0
    assert (results / "figures" / "rot_trans.png").is_file()
    assert cli.main(["figures", "--results", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "metrics.csv" in err[0]
    assert cli.main(["figures", "--results", str(results), "--only", "fig9"]) == 2


# ----------------------------------------------------------------------------- angles


def _rz(deg):
    from sparsepose_lite.rotations import axis_angle_to_matrix

    return axis_angle_to_matrix(torch.tensor([0.0, 0.0, float(deg)], dtype=torch.float64).deg2rad())


def test_pair_errors_by_angle_hand_worked():
    # cameras at yaw 0, 30 and 100 degrees; camera 2 predicted at 70: pairs (0,1) (0,2) (1,2)
    R_gt = torch.stack([_rz(0), _rz(30), _rz(100)])
    R_pred = torch.stack([_rz(0), _rz(30), _rz(70)])
    true, err = fg.pair_errors_by_angle(R_pred, R_gt)
    assert true.tolist() == pytest.approx([30, 100, 70], abs=1e-6)
    assert err.tolist() == pytest.approx([0, 30, 30], abs=1e-6)
    _, err = fg.pair_errors_by_angle(R_pred, R_gt, torch.tensor([True, True, False]))
    assert err[0] == pytest.approx(0, abs=1e-6) and torch.isinf(err[1:]).all()


def test_accuracy_by_angle_from_records_alone_hand_worked():
    # cameras at yaw 0, 30 and 100 degrees (true pair angles 30, 100, 70); an unregistered
    # camera's pairs count as wrong
    R_gt = torch.stack([_rz(0), _rz(30), _rz(100)])
    R_pred = torch.stack([_rz(0), _rz(30), _rz(70)])  # pair errors 0, 30, 30

    def record(method, R, registered=(True, True, True)):
        return {
            "method": method,
            "views": 3,
            "R": R.tolist(),
            "R_gt": R_gt.tolist(),
            "cameras_registered": list(registered),
        }

    records = [
        record("m", R_pred),
        record("oracle", R_gt),
        record("oracle", R_gt, (True, True, False)),
        {"method": "old", "views": 3, "R": R_pred.tolist()},  # no R_gt: skipped
    ]
    rows = fg.accuracy_by_angle(records, bins=(0, 45, 90, 180))
    table = {(r["method"], r["angle"]): (r["pairs"], r["accuracy"]) for r in rows}
    assert table == {
        ("m", "0-45"): (1, 1.0),  # (0, 1) at 30 deg, error 0
        ("m", "45-90"): (1, 0.0),  # (1, 2) at 70 deg, error 30
        ("m", "90-180"): (1, 0.0),  # (0, 2) at 100 deg, error 30
        ("oracle", "0-45"): (2, 1.0),
        ("oracle", "45-90"): (2, 0.5),  # camera 2 unregistered in the second record
        ("oracle", "90-180"): (2, 0.5),
    }
    assert [r["lo"] for r in rows[:3]] == [0.0, 45.0, 90.0] and rows[2]["hi"] == 180.0
    assert fg.accuracy_by_angle(records, threshold=31.0, bins=(0, 180))[0]["accuracy"] == 1.0
    assert not fg.has_poses(records[-1]) and fg.has_poses(records[0])


def _oracle_records(root, views=(3, 4)):
    """Records whose poses are the ground truth (in the dataset's canonical frame)."""
    from sparsepose_lite.data.dataset import CO3DDataset

    recs = []
    for C in views:
        ds = CO3DDataset(root, num_views=C, image_size=16, mode="eval", check_files=False)
        for i, s in enumerate(ds.sequences):
            sample = ds[i]
            recs.append(
                {
                    "method": "oracle",
                    "views": C,
                    "category": s.category,
                    "sequence": s.sequence_name,
                    "frame_numbers": sample["frame_numbers"].tolist(),
                    "R": sample["R_canonical"].tolist(),
                    "R_gt": sample["R"].tolist(),
                    "cameras_registered": [True] * C,
                }
            )
    return recs


def test_accuracy_by_angle_oracle_identity_and_swapped_cameras(tiny):
    oracle = _oracle_records(tiny / "root")
    rows = fg.accuracy_by_angle(oracle, bins=(0, 15, 180))
    assert {r["angle"] for r in rows} == {"0-15", "15-180"}
    assert sum(r["pairs"] for r in rows) == 2 * (3 + 6)  # 2 sequences x (3 + 6 pairs)
    # the poses in another world frame (canonical) against the world ground truth: all right
    assert all(r["accuracy"] == 1.0 for r in rows if r["pairs"])
    # the identity guess errs by exactly the true angle: right below 15 degrees, wrong above
    ident = [
        {**r, "method": "identity", "R": torch.eye(3).expand(r["views"], 3, 3).tolist()}
        for r in oracle
    ]
    rows = {r["angle"]: r for r in fg.accuracy_by_angle(ident, bins=(0, 15, 180))}
    assert rows["15-180"]["pairs"] > 0 and rows["15-180"]["accuracy"] == 0.0
    assert rows["0-15"]["pairs"] == 0 or rows["0-15"]["accuracy"] == 1.0
    # a ground truth whose cameras are in another order than the poses' is caught as errors
    swapped = [{**r, "R_gt": [r["R_gt"][1], r["R_gt"][0], *r["R_gt"][2:]]} for r in oracle]
    rows = fg.accuracy_by_angle(swapped, bins=(0, 180))
    assert rows[0]["accuracy"] < 1.0


def test_angles_from_the_records_equal_angles_from_the_roots_annotations(tiny, tmp_path):
    """The table from the ground truth stored in the records is the one the figure made when
    it looked the frames up in the root's annotations."""
    from sparsepose_lite.data.co3d import load_category
    from sparsepose_lite.files import read_jsonl

    evaluate(tiny / "root", ["identity", "random"], [3, 4], 1, tmp_path / "eval", progress=False)
    records = read_jsonl(tmp_path / "eval" / RECORDS)
    looked_up = []
    for r in records:
        seq = next(
            s
            for s in load_category(tiny / "root", r["category"], check_files=False)
            if s.sequence_name == r["sequence"]
        )
        position = {f.frame_number: i for i, f in enumerate(seq.frames)}
        R_gt = seq.R[[position[n] for n in r["frame_numbers"]]]
        looked_up.append({**r, "R_gt": R_gt.tolist()})
    ours, annotations = fg.accuracy_by_angle(records), fg.accuracy_by_angle(looked_up)
    assert [(r["method"], r["angle"], r["pairs"]) for r in ours] == [
        (r["method"], r["angle"], r["pairs"]) for r in annotations
    ]
    for a, b in zip(ours, annotations, strict=True):
        assert a["accuracy"] == pytest.approx(b["accuracy"], nan_ok=True)
    assert sum(r["pairs"] for r in ours if r["method"] == "random") == 2 * (3 + 6)


def test_make_figures_angles_from_stored_poses(tiny, tmp_path):
    ev = tmp_path / "eval"
    evaluate(tiny / "root", ["identity", "random"], [3, 4], 1, ev, progress=False)
    # one method's records as an older evaluate wrote them: without the ground truth
    lines = (ev / RECORDS).read_text().splitlines()
    stripped = []
    for line in lines:
        r = json.loads(line)
        if r["method"] == "random":
            r.pop("R_gt")
        stripped.append(json.dumps(r))
    (ev / RECORDS).write_text("\n".join(stripped) + "\n")
    # the data root is not read: the records alone make the figure
    (ev / "evaluate.json").write_text(json.dumps({"data": "/nonexistent", "seed": 0}))
    res = fg.make_figures(ev, tmp_path / "figs", only=["angles"], progress=False)
    assert (tmp_path / "figs" / "angles.png").stat().st_size > 2000
    table = list(csv.DictReader(open(tmp_path / "figs" / "angles.csv")))
    assert {r["method"] for r in table} == {"identity"}
    assert sum(int(r["pairs"]) for r in table) == 2 * (3 + 6)
    assert "random" in res["skipped"]["angles (partial)"]
    assert "**angles**" in (tmp_path / "figs" / "README.md").read_text()
    # records without any ground truth (an older evaluate's): the table computed before is
    # redrawn, and the index says so; without a table the figure is skipped
    old = [{k: v for k, v in json.loads(x).items() if k != "R_gt"} for x in lines]
    (ev / RECORDS).write_text("\n".join(json.dumps(r) for r in old) + "\n")
    before = (tmp_path / "figs" / "angles.csv").read_bytes()
    res = fg.make_figures(ev, tmp_path / "figs", only=["angles"], progress=False)
    assert "angles" in res["written"] and "angles (from its table)" in res["skipped"]
    assert (tmp_path / "figs" / "angles.csv").read_bytes() == before
    back = fg.read_angles_csv(tmp_path / "figs" / "angles.csv")
    assert [(r["method"], r["angle"], r["pairs"]) for r in back] == [
        (r["method"], r["angle"], int(r["pairs"])) for r in table
    ]
    assert [r["accuracy"] for r in back] == pytest.approx(
        [float(r["accuracy"]) for r in table], nan_ok=True
    )
    res = fg.make_figures(ev, tmp_path / "other", only=["angles"], progress=False)
    assert res["written"] == {} and "ground truth" in res["skipped"]["angles"]


def test_a_floor_registered_later_is_drawn_as_a_floor():
    from sparsepose_lite.baselines import registry

    curve = ([3, 5, 9], [10.0, 20.0, 30.0])
    assert fg.line_styles([{"a": curve, "floor-test": curve}])[1]  # not a floor: a note
    registry.register(registry.MethodInfo("floor-test", lambda: None, kind="floor"))
    try:
        assert "floor-test" in registry.floor_methods()
        assert fg.line_styles([{"a": curve, "floor-test": curve}])[1] == []  # floors: no note
    finally:
        registry._REGISTRY.pop("floor-test", None)
