import subprocess
import sys

from sparsepose_lite.cli import SUBCOMMANDS, build_parser, main


def test_every_subcommand_has_help():
    parser = build_parser()
    for name in SUBCOMMANDS:
        # argparse exits 0 after printing help
        try:
            parser.parse_args([name, "--help"])
        except SystemExit as e:
            assert e.code == 0


def test_info_prints_conventions(capsys):
    assert main(["info", "--conventions"]) == 0
    out = capsys.readouterr().out
    assert "x_cam = R @ x_world + t" in out and "w >= 0" in out


def test_console_script_runs():
    r = subprocess.run(
        [sys.executable, "-m", "sparsepose_lite.cli", "info"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "torch" in r.stdout
