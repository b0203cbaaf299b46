"""Every percentage or dB figure a notebook's text quotes is one that the notebook computes.

A markdown cell may say what a code cell prints, but a rerun must not leave it behind: each
figure (``12 %``, ``1.4 dB``) has to appear in a stored output or a code cell of the same
notebook (where an assert or the printed f-string ties it to the result). Figures quoted from
the paper, which no cell can compute, are listed below with their reason.
"""

import json
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("[0-9][0-9]_*.ipynb"))
FIGURE = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)\s?(?:%|dB\b)")

# Figures quoted from the paper (or from a document outside the notebook), per notebook.
PAPER = {
    "05": {"96.5": "a training run of docs/learnability.md (section on the adaptive loss)"},
    "08": {
        "65": "the paper's SparsePose RRA@15 range, 65-80 %",
        "80": "the paper's SparsePose RRA@15 range, 65-80 %",
        "20": "the paper's classical range, 20-40 %, and its t@0.2 threshold",
        "40": "the paper's classical range, 20-40 %",
    },
}


def _text(cell):
    source = cell["source"]
    return source if isinstance(source, str) else "".join(source)


def _computed(nb):
    """The text of every code cell and every stored text output of a notebook."""
    parts = []
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        parts.append(_text(cell))
        for out in cell.get("outputs", []):
            text = out.get("text") or out.get("data", {}).get("text/plain") or ""
            parts.append(text if isinstance(text, str) else "".join(text))
    return "\n".join(parts)


def uncomputed_figures(nb, allowed=()):
    """The figures quoted in markdown that appear in no code cell or stored output.

    Args:
        nb: a notebook, as loaded from its JSON.
        allowed: numbers (as written) that may be quoted without being computed.

    Returns:
        ``(cell index, figure)`` pairs, in the notebook's order.
    """
    computed = _computed(nb)
    missing = []
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "markdown":
            continue
        for match in FIGURE.finditer(_text(cell)):
            number = match.group(1)
            if number in allowed:
                continue
            if not re.search(rf"(?<![\d.]){re.escape(number)}(?!\.?\d)", computed):
                missing.append((i, match.group(0)))
    return missing


def test_a_quoted_figure_that_no_cell_computes_is_found():
    nb = {
        "cells": [
            {"cell_type": "markdown", "source": "it scores 12.5 % and 3 dB, then 40 %"},
            {"cell_type": "code", "source": "x = 3", "outputs": [{"text": "12.5 %\n"}]},
        ]
    }
    assert uncomputed_figures(nb) == [(0, "40 %")]
    assert uncomputed_figures(nb, allowed={"40"}) == []
    nb["cells"][1]["outputs"] = [{"text": "12.55 %\n"}]  # another number, not a match
    assert uncomputed_figures(nb, allowed={"40"}) == [(0, "12.5 %")]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name[:2])
def test_every_quoted_figure_is_computed(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    missing = uncomputed_figures(nb, PAPER.get(path.name[:2], {}))
    assert not missing, f"{path.name}: markdown quotes figures no cell computes: {missing}"
