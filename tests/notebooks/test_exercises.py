"""The exercise mechanism: the student's answer by default, the reference solution in tests."""

import pytest

from sparsepose_lite.exercises import SOLUTIONS_ENV, reference_solution


def test_without_the_variable_the_students_answer_is_kept(monkeypatch):
    monkeypatch.delenv(SOLUTIONS_ENV, raising=False)
    assert reference_solution("99", "x", None) is None


def test_with_it_the_reference_solution_is_used(monkeypatch, tmp_path):
    (tmp_path / "nb99.py").write_text("x = 3\ndef y(a):\n    return 2 * a\n")
    monkeypatch.setenv(SOLUTIONS_ENV, str(tmp_path))
    assert reference_solution("99", "x", None) == 3
    assert reference_solution("99", "y", None, a=5) == 10
    with pytest.raises(AttributeError, match="no reference solution named 'z'"):
        reference_solution("99", "z", None)
