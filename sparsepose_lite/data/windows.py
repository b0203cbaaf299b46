"""Frame windows: which orbit frames a sample's C views may come from.

A frame window ``w`` means "views from ``w`` consecutive orbit frames" (short baselines, for a
curriculum or for scoring them); ``None`` means the whole orbit. A *mix* is a sequence of
windows, one of which is drawn per sample (``(6, 40, None)``: a third each). Every Python API
of the package takes exactly these; ``0`` is only how the text forms (``--curriculum``, a
run's ``config.json``) spell the whole orbit, and is refused here with the fix named.

This module imports nothing (no torch), so run configs can check their curriculum cheaply.
"""

from __future__ import annotations

from numbers import Integral
from typing import Any


def _check_one(w: Any, name: str) -> int | None:
    if w is None:
        return None
    if isinstance(w, bool) or not isinstance(w, Integral):
        raise ValueError(f"{name}: window {w!r}; expected a number of frames, or None")
    if w == 0:
        raise ValueError(
            f"{name}: 0; pass None for the whole orbit (0 spells it only in --curriculum)"
        )
    if w < 0:
        raise ValueError(f"{name}: window {w}; a window is a number of frames >= 1, or None")
    return int(w)


def check_frame_window(frame_window: Any, name: str = "frame_window") -> int | tuple | None:
    """``frame_window`` checked and normalised: ``None``, an int ``>= 1``, or a mix as a tuple.

    Args:
        frame_window: ``None`` (the whole orbit), a number of consecutive frames, or a
            non-empty list or tuple of those (a mix, one drawn per sample).
        name: the argument's name, for the message.

    Raises:
        ValueError: ``0`` (use ``None``), a negative or non-integer window, an empty mix.

    >>> check_frame_window(None), check_frame_window(6), check_frame_window([6, None])
    (None, 6, (6, None))
    >>> check_frame_window(0)
    Traceback (most recent call last):
    ...
    ValueError: frame_window: 0; pass None for the whole orbit (0 spells it only in --curriculum)
    """
    if isinstance(frame_window, (list, tuple)):
        if not frame_window:
            raise ValueError(f"{name}: an empty mix of windows")
        return tuple(_check_one(w, name) for w in frame_window)
    return _check_one(frame_window, name)
