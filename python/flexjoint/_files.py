"""The one place flexjoint writes files (every file the CLI and the package write goes through
here): atomic replacement, JSON that cannot contain NaN or infinity, and the refusal to write
over an input; and the one way it reads an input file's bytes or text (an unreadable file is a
FileError, text that is not UTF-8 a FileFormatError, both naming the file).

A write goes to a temporary file in the destination's own directory, is flushed and fsynced,
and is renamed over the destination (``os.replace``, atomic on POSIX and Windows); the
directory is fsynced too. A reader therefore sees the old file or the new one, never a
partial one, whatever the number of concurrent writers; a writer killed mid-write leaves the
old file intact (and at worst a hidden ``.NAME.*.tmp`` beside it). A symlink is followed (its
target is replaced, the link stays); a FIFO or a device is written through, never replaced."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import stat
import tempfile
from collections.abc import Callable, Iterable, Mapping

try:
    import fcntl
except ImportError:  # Windows: a lock file is created exclusively instead
    fcntl = None

from .errors import FileError, FileFormatError, InputError, NumericalError

__all__ = ["WriterLock", "atomic_write", "check_writable", "decode_utf8", "dumps_json", "read_bytes", "read_text", "refuse_overwrite", "same_file",
           "sha256_bytes", "write_json"]


def read_bytes(path, what: str) -> bytes:
    """The bytes of input file ``path``; ``what`` names it in the error (``readings``, ...)."""
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise FileError(f"cannot read {what} '{path}': {e.strerror or e}") from None


def decode_utf8(data: bytes, path) -> str:
    """``data`` (read from ``path``) as UTF-8 text, or a FileFormatError naming the file. A
    byte-order mark at the start (what spreadsheet programs write) is dropped."""
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as e:
        raise FileFormatError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None


def read_text(path, what: str) -> str:
    """The UTF-8 text of input file ``path`` (errors as :func:`read_bytes`, :func:`decode_utf8`)."""
    return decode_utf8(read_bytes(path, what), path)


def _chunks(data) -> Iterable[bytes]:
    if isinstance(data, str):
        yield data.encode("utf-8")
    elif isinstance(data, bytes | bytearray | memoryview):
        yield bytes(data)
    else:  # an iterable of str / bytes chunks
        for c in data:
            yield c.encode("utf-8") if isinstance(c, str) else bytes(c)


def _is_regular_or_absent(path: str) -> bool:
    """Whether ``path`` (a symlink already resolved) is a regular file or does not exist yet:
    the two cases :func:`atomic_write` replaces by a rename. A FIFO, a character or block
    device or a socket is written through instead (a directory is refused)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return True
    except OSError as e:
        raise FileError(f"cannot write '{path}': {e.strerror or e}") from None
    if stat.S_ISDIR(mode):
        raise FileError(f"cannot write '{path}': it is a directory")
    return stat.S_ISREG(mode)


def _write_through(path: str, shown: str, data) -> bool:
    """Write ``data`` into the existing non-regular file ``path`` (a FIFO, a device): opened for
    writing, never created, truncated or replaced, so a FIFO's reader gets the data and a full
    device gives its own error (a :class:`FileError` naming ``shown``). False, with nothing
    written, when what was opened is a regular file after all (replaced in between)."""
    try:
        fd = os.open(path, os.O_WRONLY | getattr(os, "O_NOCTTY", 0))
    except OSError as e:
        raise FileError(f"cannot write '{shown}': {e.strerror or e}") from None
    try:
        if stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        for chunk in _chunks(data):
            view = memoryview(chunk)
            while view:
                view = view[_write_fd(fd, view):]
        return True
    except OSError as e:
        raise FileError(f"cannot write '{shown}': {e.strerror or e}") from None
    finally:
        with contextlib.suppress(OSError):
            os.close(fd)


def _write_fd(fd: int, data) -> int:
    """One ``os.write`` (a seam for the tests: a full device's ENOSPC without a device)."""
    return os.write(fd, data)


def atomic_write(path, data) -> None:
    """Write ``data`` (str, bytes, or an iterable of str/bytes chunks) to ``path`` atomically:
    temporary file in the same directory, fsync, rename. Raises :class:`FileError` naming the
    path when the directory or file cannot be written.

    A symlink is followed: its target is replaced atomically (the temporary file beside the
    target), the link stays a link. A path that exists and is not a regular file (a FIFO, a
    character or block device) is never replaced: the data is written through to it, as a
    shell redirection would. A directory is a :class:`FileError`."""
    shown = os.fspath(path)
    path = os.path.realpath(shown)  # a symlink's final target (the path itself otherwise)
    if not _is_regular_or_absent(path) and _write_through(path, shown, data):
        return
    directory = os.path.dirname(path)
    try:
        mode = os.stat(path).st_mode & 0o777
    except OSError:
        mode = 0o644
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=directory)
    except OSError as e:
        raise FileError(f"cannot write '{shown}': {e.strerror or e}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            for chunk in _chunks(data):
                f.write(chunk)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise FileError(f"cannot write '{shown}': {e.strerror or e}") from None
        raise
    fsync_directory(directory)


def fsync_directory(directory: str) -> None:
    """Make a rename in ``directory`` durable (POSIX; a no-op where a directory cannot be opened)."""
    with contextlib.suppress(OSError):
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def _nonfinite_path(obj, where: str = "") -> str | None:
    """JSON path of the first NaN or infinity in ``obj``, or None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (where or "(the value)")
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            p = _nonfinite_path(v, f"{where}.{k}" if where else str(k))
            if p:
                return p
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            p = _nonfinite_path(v, f"{where}[{i}]")
            if p:
                return p
    return None


def dumps_json(obj, what: str, indent: int | None = 1) -> str:
    """JSON text of ``obj`` by a writer that refuses NaN and infinity (``allow_nan=False``);
    a non-finite number is a :class:`NumericalError` naming ``what`` and the field."""
    try:
        return json.dumps(obj, indent=indent, allow_nan=False)
    except ValueError:
        field = _nonfinite_path(obj) or "(unknown field)"
        raise NumericalError(f"{what}: field {field} is not finite; refusing to write NaN or infinity") from None


def write_json(path, obj, indent: int | None = 1) -> None:
    """:func:`dumps_json` then :func:`atomic_write`."""
    atomic_write(path, dumps_json(obj, f"'{os.fspath(path)}'", indent=indent) + "\n")


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def same_file(a, b) -> bool:
    """Whether two paths name the same file (hard links and symlinks included)."""
    a, b = os.fspath(a), os.fspath(b)
    try:
        if os.path.exists(a) and os.path.exists(b):
            return os.path.samefile(a, b)
    except OSError:
        pass
    return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def refuse_overwrite(outputs: Mapping[str, str | None], inputs: Mapping[str, str | None]) -> None:
    """An :class:`InputError` when an output path is one of the inputs (or two outputs
    coincide); ``outputs`` and ``inputs`` map a flag name to a path (None: not given)."""
    outs = [(k, v) for k, v in outputs.items() if v]
    ins = [(k, v) for k, v in inputs.items() if v and os.path.exists(v)]
    for oflag, o in outs:
        for iflag, i in ins:
            if same_file(o, i):
                raise InputError(f"{oflag} '{o}' is the input {iflag} '{i}': refusing to overwrite an input "
                                 "file (choose another output path)")
    for n, (f1, p1) in enumerate(outs):
        for f2, p2 in outs[n + 1:]:
            if same_file(p1, p2):
                raise InputError(f"{f1} '{p1}' and {f2} '{p2}' are the same file: choose two output paths")


def check_writable(outputs: Mapping[str, str | None]) -> None:
    """A :class:`FileError` now, before any work, for an output path that :func:`atomic_write`
    would refuse at the end: a directory, or a path whose directory does not exist or cannot be
    written (``outputs`` maps a flag name to a path; None: not given). A long run then does not
    end in an error that throws its result away (found by a new-user test)."""
    for flag, shown in outputs.items():
        if not shown:
            continue
        path = os.path.realpath(os.fspath(shown))
        if os.path.isdir(path):
            raise FileError(f"{flag}: cannot write '{shown}': it is a directory")
        if os.path.exists(path) and not _is_regular_or_absent(path):
            continue  # a FIFO or a device: written through, as a shell redirection would
        directory = os.path.dirname(path) or "."
        if not os.path.isdir(directory):
            raise FileError(f"{flag}: cannot write '{shown}': its directory '{os.path.dirname(os.fspath(shown))}' "
                            "does not exist")
        if not os.access(directory, os.W_OK | os.X_OK):
            raise FileError(f"{flag}: cannot write '{shown}': its directory is not writable")


class WriterLock:
    """An exclusive lock held by the one process that writes an output (a study's results file,
    a reproduce directory) for as long as it writes it: the lock file ``path`` is created, locked
    (``flock``, non-blocking) and holds the process id; :meth:`release` removes it. Taking a lock
    another process holds raises ``refuse(who)`` at once (``who``: " (process N)", or ""). A
    lock left by a killed process is not held (the operating system releases it), so it never
    blocks a rerun. Without ``fcntl`` (Windows) the lock file is created exclusively, and one
    left by a killed process must be removed by hand (the message says so)."""

    def __init__(self, path: str, refuse: Callable[[str], Exception]):
        self.path, self._refuse_with, self._fd = path, refuse, None
        for _ in range(100):  # retried only when a releasing process removed the file in between
            fd = self._open()
            if self._locked_current(fd):
                break
        else:  # pragma: no cover - 100 lock files removed under us in a row
            raise FileError(f"cannot lock '{path}': the lock file keeps changing")
        self._fd = fd
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())

    def _open(self) -> int:
        flags = os.O_RDWR | os.O_CREAT | (0 if fcntl else os.O_EXCL)
        try:
            return os.open(self.path, flags, 0o644)
        except FileExistsError:  # no fcntl: an existing lock file is another process's
            raise self._refusal() from None
        except OSError as e:
            raise FileError(f"cannot create the lock file '{self.path}': {e.strerror or e}") from None

    def _locked_current(self, fd: int) -> bool:
        if fcntl is None:
            return True
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise self._refusal() from None
        try:
            current = os.stat(self.path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if not current:  # removed by the process that held it: lock the new one
            os.close(fd)
        return current

    def _refusal(self) -> Exception:
        try:
            with open(self.path, encoding="utf-8") as f:
                pid = f.read().strip()
        except (OSError, UnicodeDecodeError):
            pid = ""
        e = self._refuse_with(f" (process {pid})" if pid.isdigit() else "")
        if fcntl is None:
            e.args = (f"{e.args[0]}; if it is not running, remove '{self.path}'",)
        return e

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)  # while held: a process waiting on the old file sees it gone and retries
        with contextlib.suppress(OSError):
            os.close(self._fd)
        self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()
