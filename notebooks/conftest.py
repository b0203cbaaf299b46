# The .py files here are the jupytext text form of the notebooks: pytest runs the .ipynb
# (through nbval), never the .py (doctest collection would execute them a second time).
import os
from pathlib import Path

collect_ignore_glob = ["*.py"]

# The notebooks' kernels inherit this: each exercise's check then runs on the reference
# solution in tests/notebooks/solutions (sparsepose_lite.exercises).
os.environ.setdefault(
    "SPARSEPOSE_LITE_SOLUTIONS",
    str(Path(__file__).resolve().parent.parent / "tests/notebooks/solutions"),
)
