"""Files: atomic writes, deterministic JSON, JSON lines, CSV, checksums and the resume manifest.

Every writer here follows the same rules, so that readers of the package's outputs never see
half a file and the same content always gives the same bytes:

* A whole-file write goes to a temporary file in the target folder, then ``os.replace``: a
  reader sees the old file or the new one, never half of one (:func:`atomic_write_bytes`).
* JSON keys are sorted (:func:`dumps_json`); CSV floats are written with 6 significant digits
  (:func:`write_csv`).
* A JSON-lines log grows by one complete line per ``write`` on an ``O_APPEND`` descriptor,
  followed by ``fsync`` (:func:`append_jsonl`); a line torn by an interruption is dropped, and
  the file repaired, by the next :func:`read_jsonl`.
* A command that resumes into a folder stores its settings there first and refuses to resume
  with other ones (:func:`check_resume_manifest`).

This module is at the bottom of the package: it imports nothing of it, and torch only inside
:func:`atomic_torch_save`.

>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "log.jsonl"
>>> append_jsonl(p, {"b": 1, "a": 2}); append_jsonl(p, {"a": 3})
>>> read_jsonl(p)
[{'a': 2, 'b': 1}, {'a': 3}]
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import secrets
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

# ----------------------------------------------------------------------------- atomic writes


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp file in the same folder, then ``os.replace``).

    The parent folder is created. The file gets the mode a plain ``open(path, "wb")`` would
    give it (0666 less the umask, e.g. 0644), not ``mkstemp``'s 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _open_temporary(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _open_temporary(path: Path) -> tuple[int, str]:
    """A new file beside ``path`` opened for writing, created with mode 0666 less the umask."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = str(path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"{path.parent}: no free temporary file name for {path.name}")


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """:func:`atomic_write_bytes` of ``text`` in UTF-8 (no newline translation)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    """``torch.save(obj)`` to ``path`` atomically (the bytes are built in memory first)."""
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def sha256_file(path: str | os.PathLike) -> str:
    """The SHA-256 of the file at ``path`` as 64 hex digits (read in 1 MiB blocks).

    >>> import tempfile
    >>> p = tempfile.mktemp()
    >>> atomic_write_bytes(p, b"abc")
    >>> sha256_file(p)[:16]
    'ba7816bf8f01cfea'
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ----------------------------------------------------------------------------- JSON


def dumps_json(obj: Any, indent: int | None = None) -> bytes:
    """JSON bytes with sorted keys, so the same object always gives the same bytes.

    Compact (no spaces) when ``indent`` is ``None``; otherwise indented, for files people read,
    and ending with a newline.

    >>> dumps_json({"b": [1, 2], "a": None})
    b'{"a":null,"b":[1,2]}'
    >>> print(dumps_json({"b": 1, "a": 2}, indent=1).decode(), end="")
    {
     "a": 2,
     "b": 1
    }
    """
    if indent is None:
        return json.dumps(obj, sort_keys=True, separators=(",", ":")).encode("utf8")
    return (json.dumps(obj, sort_keys=True, indent=indent) + "\n").encode("utf8")


def write_json(path: str | os.PathLike, obj: Any, indent: int | None = None) -> None:
    """Write ``obj`` as :func:`dumps_json` gives it, atomically."""
    atomic_write_bytes(path, dumps_json(obj, indent))


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file, with an error naming the file when it is missing or corrupt."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: file not found")
    try:
        return json.loads(path.read_text(encoding="utf8"))
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not a readable JSON file ({err})") from None


def recorded_path(path: str | os.PathLike, folder: str | os.PathLike) -> str:
    """How the files in ``folder`` name ``path``: relative to ``folder``, with ``/``, so that
    an output folder copied or cloned together with what it names still names the same thing.

    Absolute only where no relative path exists (another drive, on Windows).

    >>> recorded_path("/clone/data/test", "/clone/results/eval")
    '../../data/test'
    """
    path, folder = Path(os.path.abspath(path)), Path(os.path.abspath(folder))
    try:
        return Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:
        return path.as_posix()


def same_recorded_path(old: str, new: str, folder: str | os.PathLike) -> bool:
    """Whether ``old``, a path recorded in ``folder`` (:func:`recorded_path`, or an absolute
    path as older versions wrote), names what ``new`` (from :func:`recorded_path`) names.

    The same when both resolve (relative ones against ``folder``) to the same place, or when an
    absolute ``old`` ends like ``new`` below their common folder: the same place in another
    copy of the tree that holds both the output folder and the path (a clone elsewhere).

    >>> same_recorded_path("/old/clone/data/test", "../../data/test", "/new/clone/results/eval")
    True
    >>> same_recorded_path("/old/clone/data/other", "../../data/test", "/new/clone/results/eval")
    False
    """
    folder = Path(folder)
    if os.path.realpath(folder / old) == os.path.realpath(folder / new):
        return True
    tail = [part for part in Path(new).parts if part != ".."]
    return Path(old).is_absolute() and bool(tail) and list(Path(old).parts[-len(tail) :]) == tail


def check_resume_manifest(
    path: str | os.PathLike,
    settings: Mapping[str, Any],
    what: str = "a run",
    indent: int | None = None,
    paths: Sequence[str] = (),
) -> None:
    """Store ``settings`` at ``path``, or check that the ones stored there are the same.

    A command that resumes into a folder calls this before any work: the first run writes its
    settings (:func:`write_json`, ``indent`` as there); a later run with other settings is
    refused. The settings named in ``paths`` are paths recorded by :func:`recorded_path`
    relative to the folder, compared by what they name (:func:`same_recorded_path`): a clone of
    the folder elsewhere, or an older record with absolute paths, resumes (and the file is
    rewritten in the new form).

    Args:
        path: the settings file, inside the folder being resumed.
        settings: JSON-able settings.
        what: what the folder holds, for the message (``"an evaluation"``).
        indent: see :func:`dumps_json`.
        paths: the keys of ``settings`` whose values are recorded paths.

    Raises:
        ValueError: ``path`` holds other settings; the message lists each differing key with
            its old and new value, and says how to go on.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "run.json"
    >>> check_resume_manifest(p, {"seed": 0, "frames": 10})
    >>> check_resume_manifest(p, {"seed": 0, "frames": 10})  # the same: resume
    >>> check_resume_manifest(p, {"seed": 1, "frames": 10})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ... holds a run with other settings (old -> new: seed: 0 -> 1); use the same ...
    """
    path = Path(path)
    settings = dict(settings)
    if not path.is_file():
        write_json(path, settings, indent)
        return
    old = read_json(path)
    if not isinstance(old, dict):
        raise ValueError(f"{path}: not a settings file (a JSON object); use a new --out")
    moved = {
        k: settings[k]
        for k in paths
        if isinstance(old.get(k), str)
        and isinstance(settings.get(k), str)
        and same_recorded_path(old[k], settings[k], path.parent)
    }
    if {**old, **moved} == settings:
        if old != settings:
            write_json(path, settings, indent)
        return
    old = {**old, **moved}
    keys = sorted(set(old) | set(settings))
    diff = ", ".join(
        f"{k}: {old.get(k)!r} -> {settings.get(k)!r}" for k in keys if old.get(k) != settings.get(k)
    )
    raise ValueError(
        f"{path.parent} holds {what} with other settings (old -> new: {diff}); "
        "use the same settings to resume, or a new --out"
    )


# ----------------------------------------------------------------------------- JSON lines


def write_jsonl(path: str | os.PathLike, records: Iterable[Mapping[str, Any]]) -> None:
    """Write ``records`` as JSON lines (sorted keys), the whole file atomically."""
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    atomic_write_text(path, text)


def read_jsonl(path: str | os.PathLike) -> list[Any]:
    """The complete lines of a JSON-lines file, parsed (``[]`` if there is no file).

    A line that does not parse -- the torn last line of an interrupted append -- is dropped,
    and the file is rewritten atomically without it, so that the next :func:`append_jsonl`
    starts on a fresh line.
    """
    path = Path(path)
    if not path.is_file():
        return []
    text = path.read_text(encoding="utf-8")
    records, good = [], []
    for line in text.split("\n"):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
        good.append(line)
    repaired = "".join(g + "\n" for g in good)
    if repaired != text:
        atomic_write_text(path, repaired)
    return records


def append_jsonl(path: str | os.PathLike, record: Mapping[str, Any]) -> None:
    """Append ``record`` as one JSON line: a single ``write`` on an ``O_APPEND`` descriptor,
    then ``fsync``, so that an interruption leaves at worst one torn last line."""
    data = (json.dumps(record, sort_keys=True) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------- CSV


def _cell(value: Any) -> Any:
    return f"{value:.6g}" if isinstance(value, float) else value


def write_csv(
    path: str | os.PathLike,
    rows: Sequence[Mapping[str, Any]],
    fieldnames: Sequence[str] | None = None,
) -> None:
    """Write ``rows`` as CSV (header first; floats with 6 significant digits), atomically.

    Args:
        path: the file.
        rows: dicts with the same keys.
        fieldnames: the columns, in order (default: the keys of the first row).
    """
    if fieldnames is None:
        if not rows:
            raise ValueError(f"{path}: no rows and no columns to write")
        fieldnames = list(rows[0])
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(fieldnames), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _cell(v) for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())


def append_csv(path: str | os.PathLike, row: Mapping[str, Any]) -> None:
    """Append ``row`` to a CSV file as it is (the header is written with the first row)."""
    new = not Path(path).exists()
    with open(path, "a", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(row), lineterminator="\n")
        if new:
            writer.writeheader()
        writer.writerow(row)


def number(text: str) -> int | float:
    """``"3"`` -> ``3``, ``"0.5"`` -> ``0.5``, ``"nan"`` -> ``nan``: a CSV cell as a number.

    >>> number("3"), number("1e-05")
    (3, 1e-05)
    """
    try:
        return int(text)
    except ValueError:
        return float(text)


def read_csv(
    path: str | os.PathLike,
    columns: Mapping[str, Callable[[str], Any]] | None = None,
    default: Callable[[str], Any] = str,
) -> list[dict[str, Any]]:
    """The rows of a CSV file as dicts, each cell converted by its column's function.

    Args:
        path: the file.
        columns: a converter per column name (e.g. ``{"views": int}``).
        default: the converter of the other columns (``str``: as written; :func:`number`).

    >>> import tempfile
    >>> p = tempfile.mktemp(suffix=".csv")
    >>> write_csv(p, [{"method": "a", "views": 3, "rra@15": 0.25}])
    >>> read_csv(p, {"method": str}, default=number)
    [{'method': 'a', 'views': 3, 'rra@15': 0.25}]
    """
    columns = dict(columns or {})
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    return [{k: columns.get(k, default)(v) for k, v in r.items()} for r in rows]


__all__ = [
    "append_csv",
    "append_jsonl",
    "atomic_torch_save",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_resume_manifest",
    "dumps_json",
    "number",
    "read_csv",
    "read_json",
    "read_jsonl",
    "sha256_file",
    "write_csv",
    "write_json",
    "write_jsonl",
]
