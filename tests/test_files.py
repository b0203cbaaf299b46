"""sparsepose_lite.files: atomic writes, JSON, JSON lines, CSV, checksums, the resume manifest."""

import hashlib
import json
import os

import pytest
import torch

from sparsepose_lite import files


def test_atomic_writes_leave_no_temporary_file_and_replace_whole(tmp_path):
    p = tmp_path / "sub" / "a.txt"
    files.atomic_write_text(p, "first\n")
    files.atomic_write_text(p, "second\n")
    assert p.read_text() == "second\n" and os.listdir(p.parent) == ["a.txt"]
    assert (p.stat().st_mode & 0o777) == 0o644


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077], ids=oct)
def test_atomic_writes_give_the_mode_of_a_plain_open(tmp_path, umask):
    old = os.umask(umask)
    try:
        with open(tmp_path / "plain.bin", "wb") as f:
            f.write(b"x")
        files.atomic_write_bytes(tmp_path / "atomic.bin", b"x")
        files.atomic_torch_save({"w": torch.zeros(1)}, tmp_path / "atomic.pt")
    finally:
        os.umask(old)
    modes = {p.name: p.stat().st_mode & 0o777 for p in tmp_path.iterdir()}
    assert modes == dict.fromkeys(("plain.bin", "atomic.bin", "atomic.pt"), 0o666 & ~umask)


def test_a_failed_write_keeps_the_old_file(tmp_path):
    p = tmp_path / "a.json"
    files.write_json(p, {"a": 1})
    with pytest.raises(TypeError):
        files.write_json(p, {"a": object()})  # not JSON: nothing is written
    assert files.read_json(p) == {"a": 1} and os.listdir(tmp_path) == ["a.json"]


def test_torch_save_round_trip_loads_with_weights_only(tmp_path):
    state = {"w": torch.arange(6.0).reshape(2, 3), "step": 3}
    files.atomic_torch_save(state, tmp_path / "c.pt")
    back = torch.load(tmp_path / "c.pt", weights_only=True)
    assert torch.equal(back["w"], state["w"]) and back["step"] == 3
    assert os.listdir(tmp_path) == ["c.pt"]


def test_sha256_of_a_file_is_hashlibs(tmp_path):
    data = os.urandom(3 * (1 << 20) + 17)  # more than one block
    p = tmp_path / "blob"
    p.write_bytes(data)
    assert files.sha256_file(p) == hashlib.sha256(data).hexdigest()


def test_json_is_deterministic_and_errors_name_the_file(tmp_path):
    assert files.dumps_json({"b": 1, "a": [2]}) == files.dumps_json({"a": [2], "b": 1})
    indented = files.dumps_json({"b": 1, "a": 2}, indent=1).decode()
    assert indented == json.dumps({"a": 2, "b": 1}, indent=1) + "\n"
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="bad.json"):
        files.read_json(tmp_path / "bad.json")
    with pytest.raises(FileNotFoundError, match="none.json"):
        files.read_json(tmp_path / "none.json")


def test_jsonl_read_drops_a_torn_last_line_and_repairs_the_file(tmp_path):
    p = tmp_path / "r.jsonl"
    for i in range(3):
        files.append_jsonl(p, {"i": i, "x": [i] * 3})
    text = p.read_text()
    assert text.count("\n") == 3 and files.read_jsonl(p) == [
        {"i": i, "x": [i] * 3} for i in range(3)
    ]
    lines = text.splitlines(keepends=True)
    p.write_text("".join(lines[:2]) + lines[2][:7])  # an append interrupted mid-line
    assert files.read_jsonl(p) == [{"i": 0, "x": [0] * 3}, {"i": 1, "x": [1] * 3}]
    assert p.read_text() == "".join(lines[:2])  # repaired: the next append starts a fresh line
    files.append_jsonl(p, {"i": 9})
    assert [r["i"] for r in files.read_jsonl(p)] == [0, 1, 9]
    assert files.read_jsonl(tmp_path / "absent.jsonl") == []
    files.write_jsonl(tmp_path / "w.jsonl", [{"b": 1, "a": 0}])
    assert (tmp_path / "w.jsonl").read_text() == '{"a": 0, "b": 1}\n'


def test_csv_round_trip_and_append(tmp_path):
    rows = [
        {"method": "a", "views": 3, "rra@15": 1 / 3},
        {"method": "b", "views": 9, "rra@15": 0.5},
    ]
    files.write_csv(tmp_path / "m.csv", rows)
    assert (tmp_path / "m.csv").read_text().splitlines() == [
        "method,views,rra@15",
        "a,3,0.333333",  # 6 significant digits
        "b,9,0.5",
    ]
    back = files.read_csv(tmp_path / "m.csv", {"method": str, "views": int}, default=float)
    assert back == [{"method": "a", "views": 3, "rra@15": 0.333333}, rows[1]]
    assert files.read_csv(tmp_path / "m.csv")[0] == {
        "method": "a",
        "views": "3",
        "rra@15": "0.333333",
    }
    for step in (1, 2):
        files.append_csv(tmp_path / "log.csv", {"step": step, "loss": 0.25 * step})
    assert (tmp_path / "log.csv").read_text() == "step,loss\n1,0.25\n2,0.5\n"
    assert files.read_csv(tmp_path / "log.csv", default=files.number) == [
        {"step": 1, "loss": 0.25},
        {"step": 2, "loss": 0.5},
    ]


def test_the_resume_manifest_refuses_other_settings_and_names_the_differences(tmp_path):
    p = tmp_path / "run" / "settings.json"
    settings = {"seed": 0, "frames": 100, "background": "world"}
    files.check_resume_manifest(p, settings)
    stored = p.read_bytes()
    files.check_resume_manifest(p, dict(settings))  # the same settings: resume
    assert p.read_bytes() == stored and files.read_json(p) == settings
    with pytest.raises(ValueError) as err:
        files.check_resume_manifest(p, {**settings, "seed": 1, "frames": 50}, "an evaluation")
    msg = str(err.value)
    assert "holds an evaluation with other settings" in msg and "new --out" in msg
    assert "frames: 100 -> 50" in msg and "seed: 0 -> 1" in msg and "background" not in msg
    # a key only on one side is a difference too
    with pytest.raises(ValueError, match="extra: None -> 2"):
        files.check_resume_manifest(p, {**settings, "extra": 2})
    assert p.read_bytes() == stored  # a refused run changes nothing


def test_a_recorded_path_is_relative_to_its_folder_and_resumes_from_a_clone(tmp_path):
    """Paths in a manifest name what they name, wherever the tree lies: a copy elsewhere,
    and an older record with the absolute path of another machine, both resume."""
    old, new = tmp_path / "old" / "clone", tmp_path / "new" / "clone"
    for clone in (old, new):
        (clone / "data" / "test").mkdir(parents=True)
    out = old / "results" / "eval"
    assert files.recorded_path(old / "data" / "test", out) == "../../data/test"
    settings = {"data": files.recorded_path(old / "data" / "test", out), "seed": 0}
    files.check_resume_manifest(out / "run.json", settings, paths=["data"])
    assert files.read_json(out / "run.json")["data"] == "../../data/test"  # no absolute path
    # the same folder reached by another spelling (a relative path through ..)
    again = {"data": str(out / ".." / ".." / "data" / "test"), "seed": 0}
    files.check_resume_manifest(out / "run.json", again, paths=["data"])
    # an older record holding another machine's absolute path: resumed, and rewritten
    moved = new / "results" / "eval"
    files.write_json(moved / "run.json", {"data": str(old / "data" / "test"), "seed": 0})
    settings = {"data": files.recorded_path(new / "data" / "test", moved), "seed": 0}
    files.check_resume_manifest(moved / "run.json", settings, paths=["data"])
    assert files.read_json(moved / "run.json") == settings
    # another root is still another setting, and only keys named in paths move
    other = {"data": files.recorded_path(new / "data", moved), "seed": 0}
    with pytest.raises(ValueError, match=r"data: '\.\./\.\./data/test' -> '\.\./\.\./data'"):
        files.check_resume_manifest(moved / "run.json", other, paths=["data"])
    files.write_json(moved / "run.json", {"data": str(old / "data" / "test"), "seed": 0})
    with pytest.raises(ValueError, match="other settings"):
        files.check_resume_manifest(moved / "run.json", settings)
