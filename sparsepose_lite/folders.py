"""The commands' output folders: checked before any work, with one line naming the folder, the
problem and the fix (:func:`writable_folder`, :func:`output_folder`).

This module imports no torch: the command line checks a folder before it loads the model.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from fnmatch import fnmatch
from pathlib import Path


def writable_folder(path: str | os.PathLike, option: str = "--out") -> Path:
    """``path`` as a :class:`~pathlib.Path` if it is, or can be made, a folder this process may
    write; otherwise ``ValueError`` with one line naming the path, the problem and the fix.

    Nothing is created: the nearest existing folder on the way to ``path`` is checked.

    Args:
        path: the folder a command will write to.
        option: the command-line option that gave it, for the message.

    >>> writable_folder("results/new/run").name
    'run'
    >>> writable_folder(__file__, "--out")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: --out .../folders.py: exists and is not a folder (pick another --out)
    """
    path = Path(path)
    problem = None
    try:
        if path.exists() and not path.is_dir():
            problem = "exists and is not a folder"
        else:
            parent = path
            while not parent.exists() and parent != parent.parent:
                parent = parent.parent
            if not parent.is_dir():
                problem = f"{parent} is a file, so no folder can be made under it"
            elif not os.access(parent, os.W_OK | os.X_OK):
                problem = f"{parent} is not writable"
    except OSError as err:  # e.g. a folder on the way that this user may not enter
        problem = f"cannot be checked ({err.strerror or err})"
    if problem:
        raise ValueError(f"{option} {path}: {problem} (pick another {option})")
    return path


def output_folder(
    path: str | os.PathLike,
    writes: Sequence[str] = (),
    made_by: str | None = None,
    force: bool = False,
    option: str = "--out",
) -> Path:
    """``path`` if it is a folder a command may write its outputs to (see
    :func:`writable_folder`) and holds nothing the command did not write; otherwise
    ``ValueError``, one line naming the folder and the fix (another ``option``, or ``--force``).

    Accepted: an absent or empty folder; a folder holding ``made_by`` (an earlier run of the
    command made it: it is resumed, and the command replaces only its own files there); a
    folder whose entries all match ``writes``; any folder with ``force``. Names that start with
    a dot are not looked at. Only the folder's own entries are: a command's subfolder counts as
    one of its outputs by its name.

    Args:
        path: the output folder.
        writes: the names (``fnmatch`` patterns) of what the command writes into the folder
            that can be there without ``made_by`` (an interrupted run's). Empty for a command
            that writes ``made_by`` before anything else.
        made_by: a file only the command writes there (its settings or its record).
        force: accept any folder (files of the command's names are replaced).
        option: the command-line option that gave it, for the message.

    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "metrics.csv").write_text("mine")
    >>> output_folder(folder, made_by="evaluate.json")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: --out ...: holds metrics.csv, not written by this command (no evaluate.json); ...
    >>> output_folder(folder, writes=["*.csv"]) == folder
    True
    """
    path = writable_folder(path, option)
    if force or not path.is_dir() or (made_by and (path / made_by).is_file()):
        return path
    foreign = sorted(
        e.name
        for e in path.iterdir()
        if not e.name.startswith(".") and not any(fnmatch(e.name, w) for w in writes)
    )
    if not foreign:
        return path
    names = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
    why = f" (no {made_by})" if made_by else ""
    raise ValueError(
        f"{option} {path}: holds {names}, not written by this command{why}; pick another "
        f"{option}, or pass --force to write into it anyway"
    )
