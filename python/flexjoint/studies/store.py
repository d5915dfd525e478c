"""The study's results file: JSON lines, a header line then one row per finished task.

Durability: the header is written atomically (temporary file, fsync, rename: ``_files``), so a
results file always starts with a complete header. Each row is then appended as one complete
line in a single ``write`` and flushed to the operating system at once (a killed driver loses no
row it had taken), and fsynced at most every :data:`SYNC_SECONDS` and on close (a power loss
loses at most that much work, which a rerun recomputes); only the driver process writes, never
a worker. A driver killed mid-append can leave at most the last line incomplete: on resume a last line without its newline (or one that does not parse, as a
crash may leave zeros in place of the tail) is a torn write, dropped and said so in the notes,
and the file is truncated back to the end of the last complete row before appending. A damaged
line anywhere else is a :class:`~flexjoint.FileFormatError` naming the line: that is not a torn
write, and nothing is guessed.

One writer: a run holds an exclusive lock (:class:`Lock`, ``OUTPUT.lock`` beside the file) from
before it reads the file until its last row; a second run on the same results file is a
:class:`~flexjoint.StudyError` at once. The file itself is created with its first row, so a
study that fails before any task finishes leaves no header-only file behind."""

from __future__ import annotations

import json
import os
import time

from .._files import WriterLock, atomic_write, dumps_json
from ..errors import FileError, FileFormatError, StudyError
from .spec import FORMAT


def header_line(header: dict) -> str:
    return dumps_json(header, "study header", indent=None) + "\n"


def read(path: str) -> tuple[dict, list[dict], list[str], int]:
    """``(header, rows, notes, end)`` of a results file: rows in file order, ``end`` the byte
    offset after the last complete row (where a resumed run appends). Nothing is modified."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise FileError(f"cannot read study results '{path}': {e.strerror or e}") from None
    lines = data.split(b"\n")
    tail = lines.pop()  # the bytes after the last newline: b"" unless the last write was torn
    notes, end = [], len(data) - len(tail)
    try:
        header = _parse(lines[0], path, 1) if lines else None
    except FileFormatError:
        header = None
    if not isinstance(header, dict) or header.get("flexjoint_study") != FORMAT:
        raise StudyError(f"'{path}' exists and is not a flexjoint study results file (format {FORMAT}): "
                         "refusing to write over it; choose another output or remove the file", where="output")
    rows, lines_of = [], {}
    for i, line in enumerate(lines[1:], start=2):
        try:
            row = _parse(line, path, i)
        except FileFormatError:
            if i == len(lines) and not tail:  # the last complete-looking line: a torn or zero-filled tail
                end -= len(line) + 1
                notes.append(f"{path}, line {i}: a torn last row ({len(line)} bytes) was dropped; its task is "
                             "run again")
                break
            raise
        if not (isinstance(row, dict) and isinstance(row.get("key"), str) and isinstance(row.get("result"), dict)):
            raise FileFormatError(f"{path}, line {i}: not a study row (expected an object with 'key' and 'result')")
        rows.append(row)
        lines_of.setdefault(row["key"], []).append(i)
    for key, at in lines_of.items():
        if len(at) > 1:
            notes.append(f"{path}: the row of task {key} appears {len(at)} times (lines "
                         f"{', '.join(map(str, at))}): the first one is used")
    if tail:
        notes.append(f"{path}: a torn last row ({len(tail)} bytes without a line end) was dropped; its task is run "
                     "again")
    return header, rows, notes, end


def _parse(line: bytes, path: str, i: int):
    try:
        return json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise FileFormatError(f"{path}, line {i}: not a JSON line (the results file is damaged)") from None


SYNC_SECONDS = 0.5  # the longest a flushed row waits for its fsync


def lock_path(path: str) -> str:
    return path + ".lock"


class Lock(WriterLock):
    """The exclusive lock of one results file (``OUTPUT.lock``), held by the run that writes it:
    a second run is a StudyError naming the first one's process id."""

    def __init__(self, path: str):
        super().__init__(lock_path(path), lambda who: StudyError(
            f"the results file '{path}' is being written by another flexjoint study{who}: one writer at a time "
            "(wait for it to finish, then rerun to resume)", where="output"))


class Appender:
    """Appends rows to a results file: each :meth:`add` is one complete line handed to the
    operating system when it returns, on disk (fsync) within :data:`SYNC_SECONDS`. A new file
    is created (atomically, with ``header``) by the first row, not before."""

    def __init__(self, path: str, header: dict, end: int | None):
        """``end``: the byte offset to append at (an existing file is truncated there, dropping a
        torn last row), or None to create the file with ``header`` at the first row."""
        self.path, self._header, self._f = path, header, None
        if end is not None:
            self._open(end)

    def _open(self, end: int | None) -> None:
        try:
            if end is None:
                atomic_write(self.path, header_line(self._header))
            else:
                os.truncate(self.path, end)
            self._f = open(self.path, "ab")  # noqa: SIM115 - held open for the run, closed by close()
            self._synced = time.monotonic()
        except OSError as e:
            raise FileError(f"cannot write study results '{self.path}': {e.strerror or e}") from None

    def add(self, row: dict) -> None:
        line = (dumps_json(row, f"study row {row['key']}", indent=None) + "\n").encode("utf-8")
        if self._f is None:
            self._open(None)
        try:
            self._f.write(line)
            self._f.flush()
            if time.monotonic() - self._synced >= SYNC_SECONDS:
                self._sync()
        except OSError as e:
            raise FileError(f"cannot write study results '{self.path}': {e.strerror or e}") from None

    def _sync(self) -> None:
        os.fsync(self._f.fileno())
        self._synced = time.monotonic()

    def close(self) -> None:
        if self._f is None:
            return
        try:
            self._sync()
        except OSError as e:
            raise FileError(f"cannot write study results '{self.path}': {e.strerror or e}") from None
        finally:
            self._f.close()
