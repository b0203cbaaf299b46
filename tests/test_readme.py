"""README.md's Python snippets run as written, from the repository root, and say what they do."""

import re
from pathlib import Path

import torch

import sparsepose_lite
from sparsepose_lite.rotations import is_rotation_matrix

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def python_blocks(text: str) -> list[str]:
    """The bodies of the fenced ```python blocks of a markdown text, in order.

    >>> python_blocks("a\\n```python\\nx = 1\\n```\\n```bash\\nls\\n```\\n")
    ['x = 1\\n']
    """
    return re.findall(r"^```python\n(.*?)^```$", text, flags=re.DOTALL | re.MULTILINE)


def test_python_blocks_finds_every_block():
    text = "```python\na = 1\n```\ntext\n```python\nb = 2\nc = 3\n```\n"
    assert python_blocks(text) == ["a = 1\n", "b = 2\nc = 3\n"]
    assert python_blocks("```bash\nls\n```\n") == []


def test_readme_python_snippets_run_as_written(monkeypatch):
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert blocks, "README.md has no ```python block"
    monkeypatch.chdir(ROOT)  # the snippets use paths relative to the repository root
    spaces = []
    for i, code in enumerate(blocks):
        ns: dict = {"__name__": f"readme_block_{i}"}
        exec(compile(code, f"README.md python block {i}", "exec"), ns)  # noqa: S102
        spaces.append(ns)
    # the "In Python" snippet: poses of its five views, in the canonical frame it names
    ns = next(n for n in spaces if "predict_poses" in n)
    R, t = ns["out"]["R"], ns["out"]["t"]
    C = ns["images"].shape[0]
    assert C == 5 and tuple(ns["images"].shape[1:]) == (3, 64, 64)
    assert tuple(ns["K"].shape) == (C, 3, 3)
    assert tuple(R.shape) == (C, 3, 3) and tuple(t.shape) == (C, 3)
    assert bool(is_rotation_matrix(R, atol=1e-4).all())
    assert torch.allclose(R[0], torch.eye(3), atol=1e-5)  # camera 0 = I
    assert torch.allclose(t[0], torch.zeros(3), atol=1e-5)


def test_layout_and_layering_note_name_every_subpackage():
    text = README.read_text(encoding="utf-8")
    layout = text[text.index("## Layout") :]
    layout = layout[: layout.index("```\n\n")]
    note = sparsepose_lite.__doc__
    packages = sorted(p.parent.name for p in (ROOT / "sparsepose_lite").glob("*/__init__.py"))
    assert "search" in packages and "nvs" in packages
    for name in packages:
        assert f"{name}/" in layout, f"README's layout does not name sparsepose_lite/{name}/"
        assert f"sparsepose_lite.{name}`" in note, f"the layering note does not name {name}"
