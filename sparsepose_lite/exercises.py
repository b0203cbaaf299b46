"""The notebooks' exercises: each has a check, and a reference solution the tests run.

A notebook's exercise cell leaves the answer to the student (``answer = None``) and then asks::

    answer = reference_solution("06", "my_rra", answer)

or, when the solution needs the notebook's own objects,
``reference_solution("06", "t_by_reference", answer, R_pred=R_pred, ...)``; this returns the
student's ``answer`` unchanged, unless the environment variable
``SPARSEPOSE_LITE_SOLUTIONS`` names a folder of reference solutions (the test suite sets it to
``tests/notebooks/solutions``). Then it returns the attribute ``name`` of the module
``nb<notebook>.py`` in that folder (called with the keyword arguments when there are any), so
the notebook's own check runs on the reference solution
and a wrong check, or a wrong solution, fails the tests. The solutions are kept out of the
notebooks and out of the package.

>>> saved = os.environ.pop(SOLUTIONS_ENV, None)  # no solutions folder: the student's answer
>>> reference_solution("06", "my_rra", 42)
42
>>> if saved is not None:  # (the test suite's own setting, restored)
...     os.environ[SOLUTIONS_ENV] = saved
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
from typing import Any

__all__ = ["SOLUTIONS_ENV", "reference_solution"]

SOLUTIONS_ENV = "SPARSEPOSE_LITE_SOLUTIONS"


def reference_solution(notebook: str, name: str, answer: Any, **context: Any) -> Any:
    """The student's ``answer``, or the reference solution when the tests ask for it.

    Args:
        notebook: the notebook's number, e.g. ``"06"``.
        name: the answer's name in the notebook.
        answer: the student's answer (``None`` until attempted).
        context: the notebook's objects the solution is computed from; when given, the
            solution module's ``name`` is a function called with them.
    """
    folder = os.environ.get(SOLUTIONS_ENV)
    if not folder:
        return answer
    path = Path(folder) / f"nb{notebook}.py"
    if not path.is_file():
        raise FileNotFoundError(f"{SOLUTIONS_ENV}={folder}: no reference solutions {path.name}")
    spec = importlib.util.spec_from_file_location(f"_solutions_nb{notebook}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, name):
        raise AttributeError(f"{path}: no reference solution named {name!r}")
    solution = getattr(module, name)
    return solution(**context) if context else solution
