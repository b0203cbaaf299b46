"""``evaluate`` on short arcs (``--frame-window``) and on a root with unreadable categories."""

import shutil

import pytest

from sparsepose_lite import cli
from sparsepose_lite import evaluation as ev
from sparsepose_lite.data import co3d
from sparsepose_lite.files import read_jsonl

from ..generated import tiny_root


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tiny_root(tmp_path_factory.mktemp("arcroot"), sequences_per_category=2)


def _positions(root, rec):
    seq = next(
        s for s in co3d.load_category(root, rec["category"]) if s.sequence_name == rec["sequence"]
    )
    numbers = [f.frame_number for f in seq.frames]
    return sorted(numbers.index(n) for n in rec["frame_numbers"])


def test_a_frame_window_draws_the_views_from_that_many_consecutive_frames(root, tmp_path):
    ev.evaluate(root, ["identity"], [3], 2, tmp_path / "w", progress=False, frame_window=4)
    ev.evaluate(root, ["identity"], [3], 2, tmp_path / "all", progress=False)
    arcs = [_positions(root, r) for r in read_jsonl(tmp_path / "w" / ev.RECORDS)]
    whole = [_positions(root, r) for r in read_jsonl(tmp_path / "all" / ev.RECORDS)]
    assert len(arcs) == 4 and all(p[-1] - p[0] <= 3 for p in arcs)
    assert all(p[-1] - p[0] >= 6 for p in whole)  # 12 frames, evenly spaced: never within 4


def test_a_frame_window_smaller_than_c_or_changed_on_resume_is_refused(root, tmp_path, capsys):
    args = ["evaluate", "--data", str(root), "--methods", "identity", "--quiet"]
    rc = cli.main([*args, "--views", "3,5", "--frame-window", "4", "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--frame-window 4 is smaller than C = 5" in err[0]
    out = str(tmp_path / "b")
    assert cli.main([*args, "--views", "3", "--frame-window", "6", "--out", out]) == 0
    capsys.readouterr()
    assert cli.main([*args, "--views", "3", "--out", out]) == 2


def test_an_unreadable_category_is_named_and_skipped(root, tmp_path, capsys):
    broken = tmp_path / "root"
    shutil.copytree(root, broken)
    first, second = co3d.list_categories(broken)
    image = co3d.load_category(broken, first)[0].frames[0].image_path
    (broken / image).unlink()
    with pytest.warns(UserWarning, match=f"category {first} skipped: .*image file not found"):
        ev.evaluate(broken, ["identity"], [3], 1, tmp_path / "one", progress=False)
    assert {r["category"] for r in read_jsonl(tmp_path / "one" / ev.RECORDS)} == {second}
    (broken / second / co3d.FRAME_ANNOTATIONS).write_bytes(b"not gzip")
    rc = cli.main(
        ["evaluate", "--data", str(broken), "--methods", "identity", "--views", "3",
         "--out", str(tmp_path / "none"), "--quiet"]
    )  # fmt: skip
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "error" in line]
    assert rc == 2 and len(err) == 1 and "no readable category" in err[0]
