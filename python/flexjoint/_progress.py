"""Progress of long work (``identify``, ``design``, ``diagnose``, ``reproduce all``): a ``progress(stage, done, total)``
callback. :func:`stderr_reporter` is the command line's: a progress bar on stderr when stderr is a
terminal (tqdm when it is installed, else one line rewritten in place), plain lines otherwise
(a stage's start and end); never anything on stdout."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TextIO

ProgressFn = Callable[[str, int, int], Any]


def resolve(progress, what: str) -> ProgressFn | None:
    """A ``progress=`` argument as a callback: None or False (nothing), True (the stderr
    reporter), or a callable ``progress(stage, done, total)``; anything else is an InputError."""
    if progress is None or progress is False:
        return None
    if progress is True:
        return stderr_reporter(what)
    if callable(progress):
        return progress
    from .errors import InputError

    raise InputError(f"progress: expected None, True or a callable progress(stage, done, total), "
                     f"got {type(progress).__name__}")


def stderr_reporter(what: str, stream: TextIO | None = None) -> ProgressFn:
    """The command line's progress on ``stream`` (stderr): a bar per stage on a terminal, else
    plain lines (``diagnose: exact refits, step 1: 3/12``) when a stage starts, at every tenth of
    it and when it ends."""
    out = sys.stderr if stream is None else stream
    tty = hasattr(out, "isatty") and out.isatty()
    if tty:
        try:
            from tqdm import tqdm
        except ImportError:
            tqdm = None
    state: dict[str, Any] = {"stage": None, "bar": None, "tenth": -1}

    def close():
        if state["bar"] is not None:
            state["bar"].close()
        elif tty and state["stage"] is not None:
            out.write("\n")
        state["bar"] = None

    def report(stage: str, done: int, total: int) -> None:
        if stage != state["stage"]:
            close()
            state["stage"] = stage
            if tty and tqdm is not None:
                cols, rows = _size(out)
                state["bar"] = tqdm(total=total, desc=f"{what}: {stage}", file=out, leave=True,
                                    ncols=None if cols > 0 else 80, nrows=None if rows > 0 else 24)
            state["tenth"] = -1
        if state["bar"] is not None:
            state["bar"].n = done
            state["bar"].refresh()
        elif tty:
            out.write(f"\r{what}: {stage}: {done}/{total}")
        else:
            tenth = 10 * done // total if total > 0 else 10
            if tenth > state["tenth"]:
                out.write(f"{what}: {stage}: {done}/{total}\n")
                state["tenth"] = tenth
        out.flush()
        if done >= total:  # the stage ended (a later stage of the same name starts afresh)
            if tty:
                close()
            state["stage"] = None

    return report


def _size(out) -> tuple[int, int]:
    """The terminal's columns and rows, 0 where it tells none (a pseudo-terminal whose size was
    never set, as ``docker run -t`` and some CI runners give): tqdm would draw a bar 0 columns
    wide there, and hide every bar on a terminal of 0 rows."""
    import os

    try:
        size = os.get_terminal_size(out.fileno())
    except (AttributeError, OSError, ValueError):
        return 0, 0
    return size.columns, size.lines
