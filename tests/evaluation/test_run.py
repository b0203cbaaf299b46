"""``sparsepose-lite evaluate``: the run, its records and reports, resuming, the frames each
method is given, the checkpoint of the learned methods, and the command line."""

import csv
import json

import pytest
import torch

from sparsepose_lite import cli
from sparsepose_lite import evaluation as ev
from sparsepose_lite.baselines import PoseMethod, PoseResult, base, register_method
from sparsepose_lite.files import read_jsonl, sha256_file

from ..generated import tiny_root
from ..model.conftest import nan_model_checkpoint


def _world_available() -> bool:
    try:
        import sparsepose_lite.world as w

        return hasattr(w, "make_sequence")
    except ImportError:
        return False


pytestmark = pytest.mark.skipif(
    not _world_available(), reason="sparsepose_lite.world not available"
)

CALLS: list[dict] = []


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tiny_root(tmp_path_factory.mktemp("evalroot"), sequences_per_category=2)


@pytest.fixture
def probe():
    """A method that records what it is given; full frames at 48 px (larger than stored)."""

    @register_method("probe-test", replace=True)
    class Probe(PoseMethod):
        image_size = 48
        crop = False

        def predict(self, problem):
            CALLS.append(
                {"shape": tuple(problem.images.shape), "K": problem.K.clone(), "name": problem.name}
            )
            C = problem.num_views
            return PoseResult(
                torch.eye(3).expand(C, 3, 3), torch.ones(C, 3), torch.ones(C, dtype=bool)
            )

    CALLS.clear()
    yield "probe-test"
    base._REGISTRY.pop("probe-test", None)


def _rows(out):
    with open(out / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_writes_the_csv_summary_and_tables(root, tmp_path):
    out = tmp_path / "eval"
    summary = ev.evaluate(root, ["identity", "random"], [3, 4], 2, out, progress=False)
    rows = _rows(out)
    assert tuple(rows[0]) == ev.CSV_COLUMNS
    assert len(rows) == 2 * 2 * 2  # methods x views x categories
    assert {r["sequences"] for r in rows} == {"2"}
    assert all(0.0 <= float(r["rra@15"]) <= 1.0 and float(r["registered"]) == 1.0 for r in rows)
    s = json.loads((out / "summary.json").read_text())
    assert s == json.loads(json.dumps(summary))
    mean = s["results"]["random"]["3"]["mean"]
    cats = [r for r in rows if r["method"] == "random" and r["views"] == "3"]
    assert mean["rra@30"] == pytest.approx(
        sum(float(r["rra@30"]) for r in cats) / len(cats), abs=1e-5
    )
    md = (out / "metrics.md").read_text()
    assert "| identity |" in md and "C=4" in md
    # every method saw the same frames of each sequence, in the same shuffled order
    recs = read_jsonl(out / ev.RECORDS)
    frames = {}
    for r in recs:
        frames.setdefault((r["views"], r["sequence"]), set()).add(tuple(r["frame_numbers"]))
    assert all(len(v) == 1 for v in frames.values()) and len(recs) == 16


def test_records_hold_the_poses_and_the_datasets_ground_truth(root, tmp_path):
    from sparsepose_lite.data import CO3DDataset
    from sparsepose_lite.metrics import camera_metrics

    out = tmp_path / "eval"
    ev.evaluate(root, ["identity", "random"], [3, 4], 2, out, progress=False)
    recs = read_jsonl(out / ev.RECORDS)
    assert len(recs) == 16
    datasets = {}
    for r in recs:
        if r["views"] not in datasets:
            datasets[r["views"]] = CO3DDataset(root, num_views=r["views"], mode="eval", seed=0)
        ds = datasets[r["views"]]
        gt = next(ds[i] for i, q in enumerate(ds.sequences) if q.sequence_name == r["sequence"])
        assert gt["frame_numbers"].tolist() == r["frame_numbers"]
        # the ground truth beside the prediction: the dataset's, in the order of frame_numbers
        R_gt, t_gt = torch.tensor(r["R_gt"], dtype=torch.float64), torch.tensor(r["t_gt"])
        assert R_gt.shape == (r["views"], 3, 3) and t_gt.shape == (r["views"], 3)
        assert torch.allclose(R_gt, gt["R"].double(), atol=1e-6)
        assert torch.allclose(t_gt.double(), gt["t"].double(), atol=1e-6)
        assert not torch.allclose(R_gt[0], R_gt[1], atol=1e-3)  # a test that can fail
        # the poses it was scored on: scoring them again, against either, gives its metrics
        pred = [torch.tensor(r[k]) for k in ("R", "t", "cameras_registered")]
        for truth in ((gt["R"], gt["t"]), (R_gt, t_gt)):
            m = camera_metrics(pred[0], pred[1], *truth, pred[2])
            assert all(
                m[k] == pytest.approx(r[k], abs=1e-6) for k in ("rra@15", "rra@30", "cc@0.2")
            )


def test_an_interrupted_run_resumes_without_recomputing(root, tmp_path, probe):
    out = tmp_path / "eval"
    ev.evaluate(root, [probe], [3], 2, out, progress=False)
    assert len(CALLS) == 4  # 2 categories x 2 sequences
    ev.evaluate(root, [probe], [3], 2, out, progress=False)
    assert len(CALLS) == 4  # all done: nothing recomputed
    # an interruption: one record lost and a torn line at the end
    path = out / ev.RECORDS
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:3]) + lines[3][:25])
    ev.evaluate(root, [probe], [3], 2, out, progress=False)
    assert len(CALLS) == 5  # only the lost one
    assert len(read_jsonl(path)) == 4 and path.read_text().endswith("\n")
    assert {r["sequences"] for r in _rows(out)} == {"2"}


def test_the_plan_skips_what_is_done_with_this_checkpoint(root):
    from sparsepose_lite.evaluation.problems import EvaluationProblems
    from sparsepose_lite.evaluation.run import plan_tasks

    problems = EvaluationProblems(root, None, 0)
    selected, tasks = plan_tasks(problems, ["gt", "sparsepose"], [3], 1, {}, "new")
    assert len(selected) == len(tasks) == 2 * len(problems.categories)
    done = {selected[0]: {}, selected[1]: {"checkpoint": "old"}, selected[3]: {"checkpoint": "new"}}
    _, tasks = plan_tasks(problems, ["gt", "sparsepose"], [3], 1, done, "new")
    assert [(c.category, m) for c, m in tasks] == [(k[2], k[0]) for k in selected[1:3]]
    selected, _ = plan_tasks(problems, ["gt"], [3], 3, {}, None, per_category=False)
    assert len(selected) == 3 and len({k[2] for k in selected}) > 1  # in turn over categories
    with pytest.warns(UserWarning, match="C = 3: fewer than 9 usable sequences"):
        plan_tasks(problems, ["gt"], [3], 9, {}, None, per_category=False)


def test_full_frames_are_rerendered_at_the_methods_size(root, tmp_path, probe):
    from sparsepose_lite.data.co3d import load_category

    ev.evaluate(root, [probe], [3], 1, tmp_path / "eval", progress=False)
    assert {c["shape"] for c in CALLS} == {(3, 3, 48, 48)}
    rec = read_jsonl(tmp_path / "eval" / ev.RECORDS)[0]
    seq = [s for s in load_category(root, rec["category"]) if s.sequence_name == rec["sequence"]][0]
    K32 = seq.K[0]  # stored at 32 px: the same field of view at 48 px scales f by 1.5
    K48 = CALLS[[c["name"].startswith(rec["category"] + "/") for c in CALLS].index(True)]["K"][0]
    assert float(K48[0, 0]) == pytest.approx(1.5 * float(K32[0, 0]), rel=1e-5)
    assert float(K48[0, 2]) == pytest.approx(23.5, abs=1e-4)


def test_full_frames_are_read_from_disk_when_large_enough_or_not_renderable(root, tmp_path, probe):
    import shutil

    base._REGISTRY[probe].factory.image_size = 16  # smaller than the stored 32 px: read, resize
    try:
        ev.evaluate(root, [probe], [3], 1, tmp_path / "small", progress=False)
    finally:
        base._REGISTRY[probe].factory.image_size = 48
    assert {c["shape"] for c in CALLS} == {(3, 3, 16, 16)}
    assert float(CALLS[0]["K"][0, 0, 2]) == pytest.approx(7.5, abs=1e-4)  # (16 - 1) / 2
    # a root that generate did not write cannot be re-rendered: stored frames, with a warning
    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    (copy / "generate_test.json").unlink()
    CALLS.clear()
    with pytest.warns(UserWarning, match="cannot be re-rendered"):
        ev.evaluate(copy, [probe], [3], 1, tmp_path / "copy_eval", progress=False)
    assert {c["shape"] for c in CALLS} == {(3, 3, 32, 32)}


def test_other_settings_in_the_same_folder_are_refused(root, tmp_path):
    out = tmp_path / "eval"
    ev.evaluate(root, ["identity"], [3], 1, out, progress=False)
    with pytest.raises(ValueError, match=r"other settings \(old -> new: seed: 0 -> 1\)"):
        ev.evaluate(root, ["identity"], [3], 1, out, seed=1, progress=False)


def test_learned_methods_default_to_the_shipped_checkpoint(root, tmp_path, capsys):
    from sparsepose_lite.model import shipped_checkpoint

    shipped = shipped_checkpoint()
    out = tmp_path / "eval"
    rc = cli.main(
        ["evaluate", "--data", str(root), "--methods", "sparsepose,identity", "--views", "3"]
        + ["--sequences", "1", "--out", str(out), "--quiet"]
    )
    printed = capsys.readouterr().out
    # named by its file name in the package, wherever the package is installed
    assert rc == 0 and f"the shipped checkpoint `package:{shipped.name}`" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["checkpoint"] == {
        "path": f"package:{shipped.name}",
        "sha256": sha256_file(shipped),
        "shipped": True,
    }
    assert "the shipped checkpoint" in (out / "metrics.md").read_text()
    recs = read_jsonl(out / ev.RECORDS)
    assert {r["checkpoint"] for r in recs if r["method"] == "sparsepose"} == {sha256_file(shipped)}
    assert all("checkpoint" not in r for r in recs if r["method"] == "identity")
    # the same records from the same weights named explicitly: nothing is run again
    before = (out / ev.RECORDS).read_text()
    again = ev.evaluate(root, ["sparsepose", "identity"], [3], 1, out, shipped, progress=False)
    assert (out / ev.RECORDS).read_text() == before and again["checkpoint"]["shipped"] is False
    # no learned method: no checkpoint is read or named
    assert ev.evaluate(root, ["identity"], [3], 1, out, progress=False)["checkpoint"] is None


def test_a_root_of_training_categories_is_not_called_held_out(tmp_path, capsys):
    from sparsepose_lite.world import TRAIN_CATEGORIES

    train_root = tiny_root(tmp_path / "train", split="train", n_categories=1)
    out = tmp_path / "eval"
    args = ["--data", str(train_root), "--methods", "identity", "--views", "3", "--sequences", "1"]
    assert cli.main(["evaluate", *args, "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    want = f"1 category: {TRAIN_CATEGORIES[0]}; the synthetic world's training categories"
    assert summary["holds"].startswith(want) and want in printed
    for text in (printed, (out / "metrics.md").read_text()):
        assert "test" not in text.replace(str(tmp_path), "") and "held-out categories" not in text


def test_command_line(root, tmp_path, capsys):
    out = tmp_path / "eval"
    rc = cli.main(
        [
            "evaluate",
            "--data",
            str(root),
            "--methods",
            "identity,random",
            "--views",
            "3,5",
            "--sequences",
            "1",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0 and "RRA@15" in capsys.readouterr().out
    assert len(_rows(out)) == 2 * 2 * 2
    rc = cli.main(
        [
            "evaluate",
            "--data",
            str(root),
            "--methods",
            "sparsepose",
            "--checkpoint",
            str(tmp_path / "nope.pt"),
            "--out",
            str(tmp_path / "x"),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "checkpoint not found" in err[0] and "nope.pt" in err[0]
    rc = cli.main(
        ["evaluate", "--data", str(root), "--views", "1-3", "--out", str(tmp_path / "y"), "--quiet"]
    )
    assert rc == 2 and "at least 2" in capsys.readouterr().err


def test_parse_views_and_methods():
    assert ev.parse_views("3-9") == list(range(3, 10))
    assert ev.parse_views("9,3,5") == [3, 5, 9]
    for bad in ("x", "5-3", "", "1"):
        with pytest.raises(ValueError):
            ev.parse_views(bad)
    assert ev.parse_methods(["identity,random", "colmap", "random"]) == [
        "identity",
        "random",
        "colmap",
    ]


def test_more_views_than_the_model_takes_are_refused_naming_its_limit(root, tmp_path, capsys):
    out = tmp_path / "eval"
    rc = cli.main(
        ["evaluate", "--data", str(root), "--methods", "sparsepose", "--views", "20"]
        + ["--sequences", "1", "--out", str(out), "--quiet"]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("sparsepose-lite evaluate: error: --views: C=20 is more than")
    assert "(max_views 16); ask for at most 16 views" in err and not out.exists()


def test_non_finite_poses_are_reported_as_failed_not_as_zero(root, tmp_path, capsys):
    nan_checkpoint = nan_model_checkpoint(tmp_path / "nan.pt")
    out = tmp_path / "eval"
    rc = cli.main(
        ["evaluate", "--data", str(root), "--methods", "sparsepose,identity", "--views", "3"]
        + ["--sequences", "1", "--checkpoint", str(nan_checkpoint), "--out", str(out), "--quiet"]
    )
    captured = capsys.readouterr()
    warned = [line for line in captured.err.splitlines() if "warning" in line]
    assert rc == 0 and len(warned) == 1, captured.err
    assert warned[0].startswith("sparsepose-lite evaluate: warning: sparsepose failed on 2 of 2")
    assert "non-finite poses" in warned[0]
    recs = {r["method"]: r for r in read_jsonl(out / ev.RECORDS)}
    assert recs["sparsepose"]["failed"] == "non-finite poses" and "failed" not in recs["identity"]
    assert recs["sparsepose"]["cameras_registered"] == [False] * 3
    rows = {r["method"]: r for r in _rows(out)}
    assert rows["sparsepose"]["failed"] == "1" and rows["identity"]["failed"] == "0"
    result = json.loads((out / "summary.json").read_text())["results"]
    assert result["sparsepose"]["3"]["failed"] == 2 and result["identity"]["3"]["failed"] == 0
    md = (out / "metrics.md").read_text()
    assert "| sparsepose | failed |" in md and "| sparsepose | 3 | 2 | 2 | failed |" in md
    assert "| identity | failed |" not in md and "| sparsepose | failed |" in captured.out


def test_a_checkpoint_file_of_other_objects_is_refused_in_one_line(root, tmp_path, capsys):
    torch.save([1, 2], tmp_path / "list.pt")
    rc = cli.main(
        ["evaluate", "--data", str(root), "--methods", "sparsepose", "--views", "3"]
        + ["--sequences", "1", "--checkpoint", str(tmp_path / "list.pt")]
        + ["--out", str(tmp_path / "eval"), "--quiet"]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith("sparsepose-lite evaluate: error: ") and "not a sparsepose-lite" in err
