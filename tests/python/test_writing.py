"""Issue 25, writing: outputs that never replace what they should not. ``--out`` over a symlink,
a FIFO or a device (item 1); ``reproduce``'s directory: its own files only, written as a set
(items 2 and 3); a study's results file with one writer, duplicates flagged, no header-only
file left behind, a huge seed range refused (item 4); ``simulate --out`` over another readings
file's covariance sidecar (item 5).

No test here opens a real device: a device is simulated by a FIFO in tmp_path whose ``stat``
is made to say "character device", and a full device by an ``ENOSPC`` from the write seam."""

from __future__ import annotations

import errno
import os
import stat
import subprocess
import sys
import threading

import flexjoint._files as files
import pytest
from flexjoint._files import atomic_write
from flexjoint.errors import FileError


def _cli(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "flexjoint.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, check=False)


class _FifoReader:
    """Reads a FIFO to its end in a thread (daemon: a test that replaced the FIFO leaves it
    blocked on a FIFO nobody opens, which must not hang the run)."""

    def __init__(self, path):
        self.data: bytes | None = None
        self.thread = threading.Thread(target=self._read, args=(path,), daemon=True)
        self.thread.start()

    def _read(self, path):
        with open(path, "rb") as f:
            self.data = f.read()

    def result(self, timeout=30.0) -> bytes | None:
        self.thread.join(timeout)
        return self.data


# ---- item 1: --out over a symlink, a FIFO, a device --------------------------------------------


def test_a_symlink_is_followed_and_its_target_replaced_atomically(tmp_path):
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "result.json"
    target.write_text("old\n")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    atomic_write(link, "new\n")
    assert link.is_symlink() and os.readlink(link) == str(target)  # the link stays a link
    assert target.read_text() == "new\n"
    assert not [f for d in (tmp_path, tmp_path / "real") for f in os.listdir(d) if f.endswith(".tmp")]


def test_a_chain_of_symlinks_and_a_dangling_one(tmp_path):
    target = tmp_path / "t.csv"
    (tmp_path / "b").symlink_to(target)  # dangling: the write creates its target
    (tmp_path / "a").symlink_to(tmp_path / "b")
    atomic_write(tmp_path / "a", "x\n")
    assert (tmp_path / "a").is_symlink() and (tmp_path / "b").is_symlink()
    assert target.read_text() == "x\n"


def test_a_fifo_is_written_through_not_replaced(tmp_path):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    reader = _FifoReader(fifo)
    atomic_write(fifo, ["abc\n", b"def\n"])
    assert reader.result() == b"abc\ndef\n"
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert os.listdir(tmp_path) == ["out.fifo"]


def test_cli_out_to_a_fifo_reaches_its_reader(tmp_path):
    fifo = tmp_path / "model.fifo"
    os.mkfifo(fifo)
    reader = _FifoReader(fifo)
    r = _cli("export", "cube", "--out", fifo)
    assert r.returncode == 0, r.stderr
    data = reader.result()
    assert data is not None and data.startswith(b"{") and b'"format"' in data
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_cli_out_through_a_symlink(tmp_path):
    target = tmp_path / "elsewhere.json"
    target.write_text("{}\n")
    link = tmp_path / "cube.json"
    link.symlink_to(target)
    r = _cli("export", "cube", "--out", link)
    assert r.returncode == 0, r.stderr
    assert link.is_symlink() and '"format"' in target.read_text()


def _as_char_device(monkeypatch, path):
    """``os.stat`` in the writer says ``path`` (really a FIFO) is a character device."""
    real = os.stat

    def fake(p, *a, **kw):
        st = real(p, *a, **kw)
        if os.fspath(p) == os.fspath(path):
            return os.stat_result((stat.S_IFCHR | 0o666, *tuple(st)[1:]))
        return st

    monkeypatch.setattr(files.os, "stat", fake)


def test_a_character_device_is_written_through_not_replaced(tmp_path, monkeypatch):
    dev = tmp_path / "dev"
    os.mkfifo(dev)
    _as_char_device(monkeypatch, dev)
    reader = _FifoReader(dev)
    atomic_write(dev, "to the device\n")
    monkeypatch.undo()
    assert reader.result() == b"to the device\n"
    assert stat.S_ISFIFO(os.lstat(dev).st_mode)  # the node is still there, not a regular file


def test_a_full_device_gives_its_out_of_space_error(tmp_path, monkeypatch):
    dev = tmp_path / "full"
    os.mkfifo(dev)
    _as_char_device(monkeypatch, dev)

    def enospc(fd, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files, "_write_fd", enospc)
    reader = _FifoReader(dev)
    with pytest.raises(FileError, match=f"cannot write '{dev}': {os.strerror(errno.ENOSPC)}"):
        atomic_write(dev, "x" * 100)
    monkeypatch.undo()
    reader.result()
    assert stat.S_ISFIFO(os.lstat(dev).st_mode)


def test_a_directory_is_a_named_error(tmp_path):
    with pytest.raises(FileError, match="is a directory"):
        atomic_write(tmp_path, "x")
    r = _cli("export", "cube", "--out", tmp_path)
    assert r.returncode == 2 and "FileError" in r.stderr and "Traceback" not in r.stderr
