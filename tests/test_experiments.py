"""The research drivers kept in ``docs/experiments/`` run as their README and the model card
give them (here on fewer sequences) and print their tables."""

import re
import runpy
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).parent.parent / "docs" / "experiments"


def driver(name: str):
    """The ``main`` of ``docs/experiments/NAME.py`` (imported, not run)."""
    return runpy.run_path(str(EXPERIMENTS / f"{name}.py"), run_name="driver")["main"]


def test_every_driver_is_listed_in_the_readme():
    readme = (EXPERIMENTS / "README.md").read_text()
    assert "research-log-runs" in readme
    drivers = sorted(p.name for p in EXPERIMENTS.glob("*.py"))
    assert "window_eval.py" in drivers
    assert [d for d in drivers if f"`{d}" not in readme] == []


@pytest.mark.slow
def test_window_eval_prints_one_row_per_window(capsys):
    driver("window_eval")(["--sequences", "1", "--views", "3"])
    lines = capsys.readouterr().out.strip().splitlines()
    rows = {line.split(" | ")[0][2:]: line for line in lines[2:]}
    assert list(rows) == ["6 frames", "15 frames", "40 frames", "whole orbit"]
    pct = {w: [float(v) for v in re.findall(r"([\d.]+) %", row)] for w, row in rows.items()}
    assert all(len(v) == 12 and all(0 <= x <= 100 for x in v) for v in pct.values())
    # on 40-frame windows the model is above the identity floor (RRA@15 is the 2nd number, the
    # floor the 6th); the floor is near 0 on the whole orbit
    assert pct["40 frames"][1] > pct["40 frames"][5] + 10
    assert pct["whole orbit"][5] < 5


@pytest.mark.slow
def test_accuracy_by_angle_counts_every_ordered_pair(capsys):
    driver("accuracy_by_angle")(["--sequences", "1", "--views", "3"])
    out = capsys.readouterr().out
    first = out.split("\n\n")[0].splitlines()[1:-1]  # the bins, without header and correlation
    pairs = sum(int(line.split()[1]) for line in first)
    assert pairs == 8 * 1 * 3 * 2  # 8 test categories x 1 sequence x C (C - 1) ordered pairs
    assert "corr(true, predicted angle)" in out and "wrong way" in out
