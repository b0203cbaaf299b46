"""The teacher's key, ``notebooks/answers.md``, answers every exercise of every notebook.

Each notebook's exercises are the markdown paragraphs that open with ``**N.**`` after its
``## Exercises`` heading; the key has one section per notebook (``## NN ...``) with an entry
that opens the same way for each of them, and none for an exercise that no longer exists.
"""

import json
import re
from pathlib import Path

import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parents[2] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("[0-9][0-9]_*.ipynb"))
KEY = NOTEBOOK_DIR / "answers.md"
ENTRY = re.compile(r"^\*\*(\d+)\.\*\*", re.M)
SECTION = re.compile(r"^## (\d\d)\b", re.M)


def exercises(nb):
    """The numbers of a notebook's exercises, in its order.

    Args:
        nb: a notebook, as loaded from its JSON.

    Returns:
        The exercise numbers (as written) of the markdown cells from ``## Exercises`` on.
    """
    found, started = [], False
    for cell in nb["cells"]:
        if cell["cell_type"] != "markdown":
            continue
        text = "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]
        started = started or "## Exercises" in text
        if started:
            found += ENTRY.findall(text.split("## Exercises")[-1])
    return found


def key_entries(text):
    """The entries of the key, per notebook: ``{"03": ["1", "2", "3"], ...}``."""
    parts = SECTION.split(text)
    pairs = zip(parts[1::2], parts[2::2], strict=True)
    return {number: ENTRY.findall(body) for number, body in pairs}


def test_a_missing_or_extra_entry_is_found():
    nb = {
        "cells": [
            {"cell_type": "markdown", "source": "**1.** not an exercise yet"},
            {"cell_type": "markdown", "source": "## Exercises\n\n**1.** Write it."},
            {"cell_type": "code", "source": "**2.** in code"},
            {"cell_type": "markdown", "source": ["**2.** Why?\n", "and **3.** inline"]},
        ]
    }
    assert exercises(nb) == ["1", "2"]
    key = key_entries("# Key\n\n## 07 · x\n\n**1.** yes\n\n**2.** no\n\n## 08\n\n**1.** so")
    assert key == {"07": ["1", "2"], "08": ["1"]}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name[:2])
def test_every_exercise_has_an_answer(path):
    asked = exercises(json.loads(path.read_text(encoding="utf-8")))
    assert asked, f"{path.name}: no exercises found"
    answered = key_entries(KEY.read_text(encoding="utf-8")).get(path.name[:2], [])
    assert answered == asked, f"{path.name}: exercises {asked}, answers.md has {answered}"
