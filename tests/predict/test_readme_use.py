"""README.md's ``predict`` commands run as written, on the committed sample."""

import importlib.util
import json
import re
import subprocess
import sys

from .conftest import ROOT


def predict_block() -> str:
    blocks = re.findall(r"^```bash\n(.*?)^```$", (ROOT / "README.md").read_text(), re.S | re.M)
    return next(b for b in blocks if "sparsepose-lite predict" in b)


def test_the_readme_predict_commands_run_on_the_sample(tmp_path):
    script = predict_block().replace("/tmp/", f"{tmp_path}/")
    script = script.replace("sparsepose-lite ", f"{sys.executable} -m sparsepose_lite.cli ")
    if importlib.util.find_spec("pycolmap") is None:  # the comparison needs the colmap extra
        script = "\n".join(line for line in script.splitlines() if "colmap" not in line)
    done = subprocess.run(
        ["bash", "-euc", script], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    cams = json.loads((tmp_path / "robot-poses" / "cameras.json").read_text())
    assert [c["file"] for c in cams["cameras"]] == [
        f"../robot/frame{n:06d}.jpg" for n in (1, 3, 5, 7, 9)
    ]
    assert all(c["intrinsics_from"] == "--fov 50" for c in cams["cameras"])
