import csv
import json

import pytest
import torch

from sparsepose_lite import cli
from sparsepose_lite import evaluate as ev
from sparsepose_lite.baselines import PoseMethod, PoseResult, base, register_method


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
    from sparsepose_lite.data.generate import generate
    from sparsepose_lite.world import TEST_CATEGORIES

    r = tmp_path_factory.mktemp("evalroot")
    generate(
        r,
        "test",
        sequences_per_category=2,
        frames=12,
        image_size=32,
        seed=0,
        categories=list(TEST_CATEGORIES[:2]),
        workers=1,
        progress=False,
    )
    return r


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
    recs = ev.read_records(out / ev.RECORDS)
    frames = {}
    for r in recs:
        frames.setdefault((r["views"], r["sequence"]), set()).add(tuple(r["frame_numbers"]))
    assert all(len(v) == 1 for v in frames.values()) and len(recs) == 16
    # each record holds the poses it was scored on: scoring them again gives its metrics
    from sparsepose_lite.data import CO3DDataset
    from sparsepose_lite.metrics import camera_metrics

    for r in recs:
        ds = CO3DDataset(root, [r["category"]], num_views=r["views"], mode="eval", seed=0)
        gt = next(ds[i] for i, q in enumerate(ds.sequences) if q.sequence_name == r["sequence"])
        assert gt["frame_numbers"].tolist() == r["frame_numbers"]
        m = camera_metrics(
            torch.tensor(r["R"]),
            torch.tensor(r["t"]),
            gt["R"],
            gt["t"],
            torch.tensor(r["cameras_registered"]),
        )
        assert all(m[k] == pytest.approx(r[k], abs=1e-6) for k in ("rra@15", "rra@30", "cc@0.2"))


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
    assert len(ev.read_records(path)) == 4 and path.read_text().endswith("\n")
    assert {r["sequences"] for r in _rows(out)} == {"2"}


def test_full_frames_are_rerendered_at_the_methods_size(root, tmp_path, probe):
    from sparsepose_lite.data.co3d import load_category

    ev.evaluate(root, [probe], [3], 1, tmp_path / "eval", progress=False)
    assert {c["shape"] for c in CALLS} == {(3, 3, 48, 48)}
    rec = ev.read_records(tmp_path / "eval" / ev.RECORDS)[0]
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
    with pytest.raises(ValueError, match="other settings"):
        ev.evaluate(root, ["identity"], [3], 1, out, seed=1, progress=False)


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
            "--out",
            str(tmp_path / "x"),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2 and ("--checkpoint" in err or "sparsepose" in err)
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
