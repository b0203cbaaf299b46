"""Lazy package attributes (PEP 562): a package names what it exports and the submodule each
name lives in; the submodule is imported on first use, so importing the package stays cheap
(``sparsepose_lite.data`` and ``sparsepose_lite.model`` import no torch until they are used).

Example:
    >>> __getattr__, _ = lazy_exports("json", {"JSONDecoder": "decoder"})
    >>> __getattr__("JSONDecoder")().decode("[1, 2]")
    [1, 2]
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(
    package: str, names: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's ``__getattr__`` and ``__dir__`` for ``names`` (``{name: submodule}``).

    Use as ``__getattr__, __dir__ = lazy_exports(__name__, _LAZY)`` in the package's
    ``__init__``; unknown names raise ``AttributeError`` (so ``from package import submodule``
    still imports the submodule).
    """

    def __getattr__(name: str) -> Any:
        if name in names:
            return getattr(importlib.import_module(f"{package}.{names[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(vars(importlib.import_module(package))) | set(names))

    return __getattr__, __dir__
