"""An install without the ``opencv`` and ``colmap`` extras: ``cv2`` and ``pycolmap`` are made
unimportable (``sys.modules[name] = None``), in this process or in a fresh one."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sparsepose_lite.baselines import (
    MethodUnavailable,
    get_method,
    method_spec,
    optional_libraries,
    usable_methods,
)

ROOT = Path(__file__).resolve().parents[2]
BLOCK = "import sys\nfor name in ('cv2', 'pycolmap'):\n    sys.modules[name] = None\n"


@pytest.fixture
def without_extras(monkeypatch):
    """cv2 and pycolmap unimportable, and the modules of their methods not yet imported."""
    for method, (library, _extra) in optional_libraries().items():
        monkeypatch.setitem(sys.modules, library, None)
        monkeypatch.delitem(sys.modules, method_spec(method).module, raising=False)


def test_each_missing_baseline_names_what_to_install(without_extras):
    usable, missing = usable_methods(["identity", "opencv", "random", "colmap", "sparsepose"])
    assert usable == ["identity", "random", "sparsepose"]
    assert missing == {
        "opencv": "method 'opencv' needs the module 'cv2', which is not installed "
        "(pip install 'sparsepose-lite[opencv]')",
        "colmap": "method 'colmap' needs the module 'pycolmap', which is not installed "
        "(pip install 'sparsepose-lite[colmap]')",
    }
    with pytest.raises(MethodUnavailable, match="sparsepose-lite\\[opencv\\]"):
        get_method("opencv")
    assert issubclass(MethodUnavailable, ValueError)  # the command line's one-line errors
    with pytest.raises(ValueError, match="unknown method 'opencvv'"):
        usable_methods(["identity", "opencvv"])  # a typo is an error, not a method to skip


def test_the_suite_collects_and_skips_the_baselines_with_a_reason():
    code = BLOCK + (
        "import pytest\n"
        "sys.exit(pytest.main(['--collect-only', '-q', '-p', 'no:cacheprovider',\n"
        "    'sparsepose_lite/baselines', 'tests/baselines/test_opencv.py',\n"
        "    'tests/baselines/test_colmap.py']))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "error" not in r.stdout.lower()
    assert "could not import 'cv2'" in r.stdout and "could not import 'pycolmap'" in r.stdout
    assert "sparsepose_lite/baselines/base.py::" in r.stdout  # the other doctests stay


@pytest.mark.slow
def test_reproduce_runs_the_methods_it_can_and_reports_the_others(without_extras, tmp_path):
    import matplotlib

    from sparsepose_lite import reproduce as rp
    from sparsepose_lite.world import TEST_CATEGORIES

    matplotlib.use("Agg")
    plan = rp.make_plan(
        "quick",
        data=tmp_path / "test",
        methods=["identity", "opencv", "colmap"],
        views=[3],
        categories=[TEST_CATEGORIES[0]],
        generate={"frames": 8, "image_size": 32, "seed": 0},
        pose_sequences=1,
    )
    res = rp.reproduce(plan, tmp_path / "out", command="test", progress=False)
    summary = json.loads((tmp_path / "out" / "eval" / "summary.json").read_text())
    assert sorted(summary["results"]) == ["identity"]
    report = res["report"].read_text()
    for method, (library, extra) in optional_libraries().items():
        assert (
            f"- skipped: method '{method}' needs the module '{library}', "
            f"which is not installed (pip install 'sparsepose-lite[{extra}]')"
        ) in report
    with pytest.raises(ValueError, match="none of the methods"):
        rp.reproduce(rp.make_plan("quick", methods=["opencv"]), tmp_path / "x", progress=False)
