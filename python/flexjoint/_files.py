"""The one place flexjoint writes files (every file the CLI and the package write goes through
here): atomic replacement, JSON that cannot contain NaN or infinity, and the refusal to write
over an input; and the one way it reads an input file's bytes or text (an unreadable file is a
FileError, text that is not UTF-8 a FileFormatError, both naming the file).

A write goes to a temporary file in the destination's own directory, is flushed and fsynced,
and is renamed over the destination (``os.replace``, atomic on POSIX and Windows); the
directory is fsynced too. A reader therefore sees the old file or the new one, never a
partial one, whatever the number of concurrent writers; a writer killed mid-write leaves the
old file intact (and at worst a hidden ``.NAME.*.tmp`` beside it)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping

from .errors import FileError, FileFormatError, InputError, NumericalError

__all__ = ["atomic_write", "decode_utf8", "dumps_json", "read_bytes", "read_text", "refuse_overwrite", "same_file",
           "sha256_bytes", "write_json"]


def read_bytes(path, what: str) -> bytes:
    """The bytes of input file ``path``; ``what`` names it in the error (``readings``, ...)."""
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise FileError(f"cannot read {what} '{path}': {e.strerror or e}") from None


def decode_utf8(data: bytes, path) -> str:
    """``data`` (read from ``path``) as UTF-8 text, or a FileFormatError naming the file."""
    try:
        return data.decode("utf-8")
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


def atomic_write(path, data) -> None:
    """Write ``data`` (str, bytes, or an iterable of str/bytes chunks) to ``path`` atomically:
    temporary file in the same directory, fsync, rename. Raises :class:`FileError` naming the
    path when the directory or file cannot be written."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    try:
        mode = os.stat(path).st_mode & 0o777
    except OSError:
        mode = 0o644
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=directory)
    except OSError as e:
        raise FileError(f"cannot write '{path}': {e.strerror or e}") from None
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
            raise FileError(f"cannot write '{path}': {e.strerror or e}") from None
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable (POSIX)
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
