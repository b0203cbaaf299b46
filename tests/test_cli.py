import argparse
import os
import pickle
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

from sparsepose_lite import __version__
from sparsepose_lite.cli import SUBCOMMANDS, build_parser, main

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "data" / "synthetic" / "sample"


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``sparsepose-lite ARGS`` in a fresh process."""
    env = dict(os.environ, PYTHONWARNINGS="")
    return subprocess.run(
        [sys.executable, "-m", "sparsepose_lite.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=300,
    )


def test_every_subcommand_has_help():
    parser = build_parser()
    for name in SUBCOMMANDS:
        # argparse exits 0 after printing help
        try:
            parser.parse_args([name, "--help"])
        except SystemExit as e:
            assert e.code == 0


def _subcommand_parsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _shown(default) -> list[str]:
    """How a default may be written in a help line: ``5``, ``a b``, ``a,b``."""
    if isinstance(default, (list, tuple)):
        return [" ".join(map(str, default)), ",".join(map(str, default))]
    return [str(default)]


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_every_option_with_a_default_shows_it_in_its_help(name):
    sub = _subcommand_parsers()[name]
    formatter = sub._get_formatter()
    missing = []
    for action in sub._actions:
        default = action.default
        if default is None or default is False or default == argparse.SUPPRESS or default == []:
            continue  # nothing to show: an unset option, a switch, a list that starts empty
        text = " ".join(formatter._expand_help(action).split()) if action.help else ""
        if not any(re.search(rf"default:? {re.escape(d)}\b", text) for d in _shown(default)):
            missing.append(f"{'/'.join(action.option_strings)} (default {default!r}): {text!r}")
    assert not missing, f"{name} --help hides defaults: " + "; ".join(missing)


def test_info_prints_conventions(capsys):
    assert main(["info", "--conventions"]) == 0
    out = capsys.readouterr().out
    assert "x_cam = R @ x_world + t" in out and "w >= 0" in out


def test_console_script_runs():
    r = subprocess.run(
        [sys.executable, "-m", "sparsepose_lite.cli", "info"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "torch" in r.stdout


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"sparsepose-lite {__version__}"


def test_info_names_the_shipped_checkpoint_and_whether_it_is_there(capsys, monkeypatch, tmp_path):
    from sparsepose_lite.model import inference

    assert main(["info"]) == 0
    lines = capsys.readouterr().out.splitlines()
    path = inference.SHIPPED_CHECKPOINT
    assert f"checkpoint {path} ({'present' if path.is_file() else 'MISSING'}" in "\n".join(lines)
    monkeypatch.setattr(inference, "SHIPPED_CHECKPOINT", tmp_path / "gone.pt")
    assert main(["info"]) == 0
    assert f"checkpoint {tmp_path / 'gone.pt'} (MISSING" in capsys.readouterr().out


def test_a_bad_option_is_one_line_and_exit_2(capsys):
    assert main(["train", "--preset", "quick"]) == 2  # --out is required
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "sparsepose-lite train --help" in err[0]
    assert main(["no-such-command"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.fixture
def fake_command(monkeypatch):
    """A subcommand ``fake`` whose ``main`` raises (or warns) what the test sets."""
    module = types.ModuleType("fake_command_for_tests")
    module.configure_parser = lambda parser: None
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.setitem(SUBCOMMANDS, "fake", (module.__name__, "a test command"))
    return module


SAFE_LOADER = "a file is not what it should be; PyTorch's safe loader refused it"


@pytest.mark.parametrize(
    "error, expected",
    [
        (ValueError("K: expected shape (3, 3, 3)"), "K: expected shape (3, 3, 3)"),
        (FileNotFoundError("checkpoint not found: m.pt"), "checkpoint not found: m.pt"),
        (NotADirectoryError(20, "Not a directory", "a/b"), "a/b: Not a directory"),
        (PermissionError(13, "Permission denied", "/ro/x"), "/ro/x: Permission denied"),
        (pickle.UnpicklingError("Weights only load failed ... weights_only=False"), SAFE_LOADER),
    ],
)
def test_every_error_of_bad_input_is_one_line_and_exit_2(fake_command, capsys, error, expected):
    def raise_it(args):
        raise error

    fake_command.main = raise_it
    assert main(["fake"]) == 2
    assert capsys.readouterr().err == f"sparsepose-lite fake: error: {expected}\n"


def test_an_interrupt_exits_130(fake_command, capsys):
    def interrupt(args):
        raise KeyboardInterrupt

    fake_command.main = interrupt
    assert main(["fake"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_warnings_print_as_one_line_and_the_old_printer_comes_back(fake_command, capsys):
    import warnings

    def warn(args):
        warnings.warn("C = 9: fewer than 3 usable\n sequences", UserWarning, stacklevel=1)
        return 0

    fake_command.main = warn
    before = warnings.showwarning
    assert main(["fake"]) == 0
    assert warnings.showwarning is before
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["sparsepose-lite fake: warning: C = 9: fewer than 3 usable sequences"]


@pytest.mark.skipif(not SAMPLE.is_dir(), reason="no committed sample")
def test_a_warning_of_a_real_command_is_one_line(tmp_path):
    # the sample has 1 sequence per category: asking for 3 warns
    r = _run(
        *("evaluate", "--data", str(SAMPLE), "--methods", "identity", "--views", "3"),
        *("--sequences", "3", "--categories", "mug", "--out", str(tmp_path / "ev"), "--quiet"),
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    warning = [line for line in r.stderr.splitlines() if "fewer than 3 usable" in line]
    assert len(warning) == 1
    assert warning[0].startswith("sparsepose-lite evaluate: warning: C = 3: fewer than 3 usable")
    assert "UserWarning" not in r.stderr and "evaluate(" not in r.stderr


# ----------------------------------------------------------------------------- bad --out

COMMANDS = {
    "generate": ("generate", "--split", "test", "--sequences-per-category", "1", "--frames", "4"),
    "train": ("train", "--preset", "quick", "--steps", "1"),
    "evaluate": (
        *("evaluate", "--data", str(SAMPLE), "--methods", "identity", "--views", "3"),
        *("--sequences", "1", "--categories", "mug", "--quiet"),
    ),
}


def _bad_out(case: str, tmp_path: Path) -> Path:
    if case == "a file":
        (tmp_path / "a_file").write_text("x")
        return tmp_path / "a_file"
    if case == "under a file":
        (tmp_path / "a_file").write_text("x")
        return tmp_path / "a_file" / "run"
    ro = tmp_path / "read_only"
    ro.mkdir()
    ro.chmod(0o555)
    return ro / "run"


@pytest.mark.parametrize("case", ["a file", "under a file", "read-only folder"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_unwritable_out_is_one_line_naming_it_and_exit_2(command, case, tmp_path):
    if case == "read-only folder" and os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    out = _bad_out(case, tmp_path)
    r = _run(*COMMANDS[command], "--out", str(out), cwd=tmp_path)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(err) == 1 and err[0].startswith(f"sparsepose-lite {command}: error: "), err
    assert str(out) in err[0] and "Traceback" not in r.stderr


def test_the_out_check_names_the_problem(tmp_path):
    from sparsepose_lite.folders import writable_folder

    assert writable_folder(tmp_path / "new" / "run") == tmp_path / "new" / "run"
    assert not (tmp_path / "new").exists()  # it checks, it does not create
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValueError, match=r"^--out .*f: exists and is not a folder"):
        writable_folder(tmp_path / "f")
    with pytest.raises(ValueError, match=r"^--dir .*f/a/b: .*f is a file, so no folder"):
        writable_folder(tmp_path / "f" / "a" / "b", option="--dir")


def test_the_out_check_refuses_a_folder_it_may_not_write(tmp_path, monkeypatch):
    # as root a read-only folder is writable, so the permission is denied by hand here
    import sparsepose_lite.folders as folders

    monkeypatch.setattr(folders.os, "access", lambda path, mode: Path(path) != tmp_path)
    with pytest.raises(ValueError, match=f"^--out {tmp_path}/run: {tmp_path} is not writable"):
        folders.writable_folder(tmp_path / "run")
    (tmp_path / "ok").mkdir()
    assert folders.writable_folder(tmp_path / "ok" / "run") == tmp_path / "ok" / "run"


# ----------------------------------------------------------------------------- a folder of others

#: Each command that writes into --out, with arguments that fail at once after its --out check
#: (a missing input), so that no work starts whatever the check does.
WRITERS = {
    "evaluate": ("evaluate", "--data", "no-such-root", "--methods", "identity", "--quiet"),
    "nvs": ("nvs", "--data", "no-such-root", "--methods", "identity", "--quiet"),
    "figures": ("figures", "--results", "no-such-eval", "--quiet"),
    "predict": ("predict", "no-such-photos", "--method", "identity", "--fov", "60"),
    "reproduce": ("reproduce", "--quick", "--checkpoint", "no-such.pt", "--quiet"),
}


@pytest.mark.parametrize("command", sorted(WRITERS))
def test_an_out_holding_files_of_others_is_refused_unless_forced(command, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "metrics.csv").write_text("a user's own table\n")
    assert main([*WRITERS[command], "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err, err
    head = f"sparsepose-lite {command}: error: --out {out}: holds metrics.csv, not written by "
    assert err.startswith(head), err
    assert err.endswith("pick another --out, or pass --force to write into it anyway"), err
    assert (out / "metrics.csv").read_text() == "a user's own table\n"
    args = build_parser().parse_args([*WRITERS[command], "--out", str(out), "--force"])
    assert args.force is True


def test_the_out_check_accepts_a_new_folder_a_resume_and_the_committed_results(tmp_path):
    from sparsepose_lite.evaluation.run import CONFIG as EVALUATE
    from sparsepose_lite.figures.make import WRITES as FIGURES
    from sparsepose_lite.folders import output_folder
    from sparsepose_lite.nvs.run import CONFIG as NVS
    from sparsepose_lite.predict.exports import EXPORTS
    from sparsepose_lite.reproduce.plan import RECORD, WRITES

    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "new", tmp_path / "empty"):
        assert output_folder(folder, EXPORTS) == folder
    # the README's main job and the commands that remade the committed folders
    results = ROOT / "results"
    assert output_folder(results, WRITES, made_by=RECORD) == results  # beside results/full
    assert output_folder(results / "full", WRITES, made_by=RECORD) == results / "full"
    assert output_folder(results / "eval", made_by=EVALUATE) == results / "eval"
    assert output_folder(results / "nvs", made_by=NVS) == results / "nvs"  # beside its README
    assert output_folder(results / "figures", FIGURES) == results / "figures"
    # an interrupted reproduce (no record yet) and a second predict are theirs
    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)
    (run / ".REPORT.md.x.tmp").write_text("")  # a temporary file: not looked at
    assert output_folder(run, WRITES, made_by=RECORD) == run
    for name in EXPORTS:
        (tmp_path / "empty" / name).write_text("")
    assert output_folder(tmp_path / "empty", EXPORTS) == tmp_path / "empty"
    # a command that writes its settings first: its names alone do not make a folder its own
    (tmp_path / "other" / "renders").mkdir(parents=True)
    with pytest.raises(ValueError, match=r"holds renders, not written by this command \(no nvs"):
        output_folder(tmp_path / "other", made_by=NVS)
    (tmp_path / "other" / NVS).write_text("{}")
    assert output_folder(tmp_path / "other", made_by=NVS) == tmp_path / "other"
    names = [f"{n}.txt" for n in range(5)]
    for name in names:
        (run / name).write_text("")
    with pytest.raises(ValueError, match=r"holds 0.txt, 1.txt, 2.txt and 2 more, not written"):
        output_folder(run, WRITES, made_by=RECORD)
    assert output_folder(run, WRITES, made_by=RECORD, force=True) == run


def test_help_and_argument_errors_answer_without_importing_torch():
    code = (
        "import sys\n"
        "from sparsepose_lite.cli import main\n"
        "for argv in (['--help'], ['evaluate', '--help'], ['train', '--views', 'x']):\n"
        "    try:\n"
        "        main(argv)\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted(m for m in ('torch', 'matplotlib') if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout
    assert out.strip().splitlines()[-1] == "[]", out
