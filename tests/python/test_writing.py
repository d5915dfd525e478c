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


# ---- items 2 and 3: reproduce writes only its own files, as a set ------------------------------


def _fake_study(tag="run", fail=False):
    """A study as reproduce's modules write one (a table and STUDY.md through the Writer), in
    milliseconds: the output-directory logic is the same whatever the study computes."""
    from flexjoint.reproduce._writer import Writer, command, meta

    def study(out, *, seed=1, fast=False):
        w = Writer(out, "cube", meta("cube", out, seed, fast))
        w.table("cube_table2", "Table 2", ["a", "b"], [[1.0, tag]])
        if fail:
            raise KeyboardInterrupt("killed mid-study")
        w.finish()
        return {"seed": seed, "command": command("cube", out, seed, fast), "files": w.files, "seconds": 0.0}

    return study


@pytest.fixture
def fake_cube(monkeypatch):
    from flexjoint import reproduce

    def use(**kw):
        monkeypatch.setitem(reproduce.STUDIES, "cube", _fake_study(**kw))

    use()
    return use


def _reproduce(out, study="cube"):
    from flexjoint import cli

    return cli.main(["reproduce", study, "--out", str(out), "--fast"])


def test_reproduce_refuses_a_directory_of_the_users_files(tmp_path, fake_cube, capsys):
    mine = {"cube.json": '{"mine": true}\n', "cube.md": "my notes\n"}
    for name, text in mine.items():
        (tmp_path / name).write_text(text)
    assert _reproduce(tmp_path) == 2
    err = capsys.readouterr().err
    assert "InputError" in err and "not written by flexjoint reproduce" in err and "cube.json" in err
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == mine  # nothing written, nothing left


def test_reproduce_refuses_through_a_symlinked_directory(tmp_path, fake_cube, capsys):
    (tmp_path / "project").mkdir()
    (tmp_path / "project" / "cube.md").write_text("my notes\n")
    (tmp_path / "link").symlink_to(tmp_path / "project")
    assert _reproduce(tmp_path / "link") == 2
    assert "InputError" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path / "project")) == ["cube.md"]


def test_reproduce_new_directory_gets_its_files_and_a_manifest(tmp_path, fake_cube, capsys):
    import json

    out = tmp_path / "new" / "dir"
    assert _reproduce(out) == 0
    names = sorted(os.listdir(out))
    assert names == ["cube.json", "cube.md", "cube_table2.csv", "cube_table2.md", "flexjoint-manifest.json"]
    man = json.loads((out / "flexjoint-manifest.json").read_text())
    assert man["complete"] is True and sorted(man["files"]) == names[:-1]
    assert f"--out {out} " in (out / "cube_table2.md").read_text()  # the command names --out, not the staging
    assert str(out) in json.loads((out / "cube.json").read_text())["command"]
    assert f"wrote {out / 'cube.md'}" in capsys.readouterr().err
    # a rerun into its own directory replaces its own files; a file of the user's beside them stays
    (out / "notes.txt").write_text("mine\n")
    fake_cube(tag="second")
    assert _reproduce(out) == 0
    assert "second" in (out / "cube_table2.csv").read_text() and (out / "notes.txt").read_text() == "mine\n"


def test_reproduce_never_replaces_an_edited_or_foreign_file_of_its_directory(tmp_path, fake_cube, capsys):
    out = tmp_path / "r"
    assert _reproduce(out) == 0
    (out / "cube.md").write_text("edited by hand\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    fake_cube(tag="second")
    assert _reproduce(out) == 2
    assert "cube.md (changed since flexjoint reproduce wrote it)" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing moved in, no staging left


def test_reproduce_out_errors_are_named(tmp_path, fake_cube, capsys):
    (tmp_path / "afile").write_text("x\n")
    for out, words in ((tmp_path / "afile", "is a file"), (tmp_path / "afile" / "sub", "cannot create"),
                       ("", "expected a directory path")):
        assert _reproduce(out) == 2
        err = capsys.readouterr().err
        assert words in err and "Traceback" not in err and ("InputError" in err or "FileError" in err), err


def test_reproduce_unwritable_directory_is_a_file_error(tmp_path, fake_cube):
    if os.geteuid() == 0:
        pytest.skip("root writes into a read-only directory")
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    try:
        r = _cli("reproduce", "cube", "--out", ro / "sub", "--fast", timeout=120)
    finally:
        ro.chmod(0o700)
    assert r.returncode == 2 and "FileError" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_reproduce_permission_denied_is_a_file_error(tmp_path, fake_cube, monkeypatch, capsys):
    """The unwritable case as root sees it too: the directory's creation, or its lock file's,
    refused with EACCES (simulated) is a FileError naming --out, not a PermissionError."""
    from flexjoint._files import os as files_os
    from flexjoint.reproduce import _outdir

    def denied(*a, **kw):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr(_outdir.os, "makedirs", denied)
    assert _reproduce(tmp_path / "new") == 2
    err = capsys.readouterr().err
    assert "FileError: --out" in err and "cannot create the directory" in err and "Traceback" not in err
    monkeypatch.undo()
    real_open = files_os.open

    def no_lock(path, *a, **kw):
        if str(path).endswith(".lock"):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))
        return real_open(path, *a, **kw)

    monkeypatch.setattr(files_os, "open", no_lock)
    assert _reproduce(tmp_path / "d") == 2
    err = capsys.readouterr().err
    assert "FileError: cannot create the lock file" in err and "Traceback" not in err
    assert os.listdir(tmp_path) == []  # the directory it had created is removed again


def test_a_killed_reproduce_leaves_the_directory_as_it_was(tmp_path, fake_cube):
    out = tmp_path / "r"
    assert _reproduce(out) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    fake_cube(tag="second", fail=True)  # dies after writing its first table
    with pytest.raises(KeyboardInterrupt):
        _reproduce(out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no mixed set, no temporary file


def test_a_failed_reproduce_into_a_new_directory_leaves_none(tmp_path, fake_cube):
    fake_cube(fail=True)
    with pytest.raises(KeyboardInterrupt):
        _reproduce(tmp_path / "new")
    assert os.listdir(tmp_path) == []


def test_a_staging_directory_left_by_sigkill_is_removed_by_the_next_run(tmp_path, fake_cube):
    out = tmp_path / "r"
    assert _reproduce(out) == 0
    stale = out / ".flexjoint-reproduce-dead.tmp"
    stale.mkdir()
    (stale / "cube.md").write_text("half a run\n")
    assert _reproduce(out) == 0
    assert not stale.exists()


def test_an_interrupted_move_is_said_and_completed(tmp_path, fake_cube, capsys, monkeypatch):
    import json

    from flexjoint.reproduce import _outdir

    out = tmp_path / "r"
    assert _reproduce(out) == 0
    real = os.replace
    moved = []

    def dies_after_two(src, dst):  # killed after moving two of the staged files into out
        if os.path.dirname(dst) == str(out) and ".flexjoint-reproduce-" in src:
            if len(moved) == 2:
                raise KeyboardInterrupt("SIGKILL")
            moved.append(dst)
        real(src, dst)

    fake_cube(tag="second")
    monkeypatch.setattr(_outdir.os, "replace", dies_after_two)
    with pytest.raises(KeyboardInterrupt):
        _reproduce(out)
    monkeypatch.setattr(_outdir.os, "replace", real)
    assert json.loads((out / "flexjoint-manifest.json").read_text())["complete"] is False  # the set says so
    capsys.readouterr()
    fake_cube(tag="third")
    assert _reproduce(out) == 0
    assert "interrupted while moving its files in" in capsys.readouterr().err
    assert all("third" in (out / n).read_text() for n in ("cube_table2.csv", "cube_table2.md"))
    assert json.loads((out / "flexjoint-manifest.json").read_text())["complete"] is True


def test_a_second_reproduce_on_the_same_directory_is_refused(tmp_path, fake_cube, capsys):
    from flexjoint._files import WriterLock
    from flexjoint.reproduce._outdir import LOCK

    out = tmp_path / "r"
    out.mkdir()
    with WriterLock(str(out / LOCK), lambda who: RuntimeError(who)):  # another run holds the directory
        assert _reproduce(out) == 2
    assert "being written by another flexjoint reproduce" in capsys.readouterr().err
    assert os.listdir(out) == []
    assert _reproduce(out) == 0  # released: the next run proceeds


def test_concurrent_reproduce_runs_never_mix_their_files(tmp_path):
    """Four real `reproduce cube --fast` processes on one directory: one writes it, the others are
    refused (or run after it); every file is one run's and the manifest matches the files."""
    import hashlib
    import json

    out = tmp_path / "r"
    procs = [subprocess.Popen([sys.executable, "-m", "flexjoint.cli", "reproduce", "coverage", "--out", str(out),
                               "--fast", "--seed", str(s)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for s in (1, 2, 3, 4)]
    results = [(p.wait(timeout=600), p.stderr.read()) for p in procs]
    assert any(rc == 0 for rc, _ in results), results
    for rc, err in results:
        assert rc == 0 or ("being written by another flexjoint reproduce" in err and "Traceback" not in err), err
    man = json.loads((out / "flexjoint-manifest.json").read_text())
    assert man["complete"] is True
    for name, digest in man["files"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name
    assert not [n for n in os.listdir(out) if n.endswith((".tmp", ".lock"))]


# ---- item 4: a study's results file: one writer, duplicates flagged, no header-only file -------

COVERAGE = """\
kind = "coverage"
output = "rows.jsonl"
seeds = {{ start = 1, count = {n} }}

[model]
source = "cube"

[simulate]
noise = {noise}
cases = 6
"""


def _spec(tmp_path, n=8, noise="0.05", name="spec.toml"):
    p = tmp_path / name
    p.write_text(COVERAGE.format(n=n, noise=noise))
    return str(p)


def test_a_second_study_on_the_same_output_is_refused(tmp_path):
    import flexjoint as fj
    from flexjoint.studies.store import Lock

    path = _spec(tmp_path, n=2)
    with Lock(str(tmp_path / "rows.jsonl")):  # another run holds the results file
        with pytest.raises(fj.StudyError, match=rf"being written by another flexjoint study \(process {os.getpid()}\)"
                           ) as e:
            fj.study(path, scheduler="sync")
        assert e.value.where == "output"
    assert not (tmp_path / "rows.jsonl").exists()
    assert fj.study(path, scheduler="sync")["computed"]  # released: the next run proceeds
    assert sorted(os.listdir(tmp_path)) == ["rows.jsonl", "spec.toml"]  # the lock file is gone


def test_concurrent_studies_write_one_row_per_task(tmp_path):
    """Eight `flexjoint study` processes on one spec at once (issue 25 saw 26 rows for 8 tasks):
    each task has exactly one row; a run that found the file locked says so by name."""
    import flexjoint as fj

    path = _spec(tmp_path, n=8)
    procs = [subprocess.Popen([sys.executable, "-m", "flexjoint.cli", "study", path, "--scheduler", "sync"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(8)]
    results = [(p.wait(timeout=600), p.stderr.read()) for p in procs]
    for rc, err in results:
        assert rc == 0 or ("StudyError" in err and "being written by another flexjoint study" in err), err
    assert any(rc == 0 for rc, _ in results)
    doc = fj.read_study(tmp_path / "rows.jsonl")
    assert len(doc["rows"]) == 8 and doc["duplicates"] == [] and doc["notes"] == []
    assert len({r["key"] for r in doc["rows"]}) == 8


def test_read_study_flags_duplicate_rows(tmp_path):
    import flexjoint as fj

    path = _spec(tmp_path, n=3)
    fj.study(path, scheduler="sync")
    out = tmp_path / "rows.jsonl"
    lines = out.read_bytes().split(b"\n")
    out.write_bytes(b"\n".join([*lines[:3], lines[1], *lines[3:]]))  # the first row again, as line 4
    doc = fj.read_study(out)
    key = doc["rows"][0]["key"]
    assert doc["duplicates"] == [key]
    assert any(f"the row of task {key} appears 2 times (lines 2, 4)" in n for n in doc["notes"])
    res = fj.study(path, scheduler="sync")  # a resume keeps the first and says so
    assert res["computed"] == [] and any("appears 2 times" in n for n in res["notes"])


def test_a_failed_study_leaves_no_header_only_file(tmp_path):
    import flexjoint as fj

    bad = _spec(tmp_path, n=2, noise="-1.0")
    with pytest.raises(fj.StudyError, match="refused for its settings"):
        fj.study(bad, scheduler="sync")
    assert not (tmp_path / "rows.jsonl").exists()  # it failed before its first row: no file
    good = _spec(tmp_path, n=2)  # the corrected spec, same output
    assert len(fj.study(good, scheduler="sync")["computed"]) == 2


def test_a_header_only_file_of_another_spec_is_replaced(tmp_path):
    """Left by a failed run of an earlier version: a header and no rows holds no results."""
    import flexjoint as fj
    from flexjoint.studies import store

    good = _spec(tmp_path, n=2)
    (tmp_path / "rows.jsonl").write_text(store.header_line({"flexjoint_study": 1, "fingerprint_sha256": "0" * 64,
                                                            "fingerprint": {"kind": "coverage"}}))
    res = fj.study(good, scheduler="sync")
    assert len(res["computed"]) == 2 and any("held a header and no rows" in n for n in res["notes"])
    assert len(fj.read_study(tmp_path / "rows.jsonl")["rows"]) == 2


@pytest.mark.parametrize("seeds, where", [("{ count = 1000000000000 }", "seeds.count"),
                                          ("{ start = 5, count = 1000001 }", "seeds.count")])
def test_a_huge_seed_range_is_a_study_error(tmp_path, seeds, where):
    import flexjoint as fj
    from flexjoint.studies import load_spec

    p = tmp_path / "s.toml"
    p.write_text(COVERAGE.format(n=1, noise="0.05").replace("seeds = { start = 1, count = 1 }", f"seeds = {seeds}"))
    with pytest.raises(fj.StudyError, match="at most 1000000 seeds") as e:
        load_spec(str(p))
    assert e.value.where == where


def test_too_many_tasks_of_a_sweep_is_a_study_error(tmp_path):
    import flexjoint as fj
    from flexjoint.studies import load_spec

    doc = {"kind": "sweep", "output": "a.jsonl", "seeds": {"count": 600_000}, "model": {"source": "cube"},
           "sweep": {"noise": [0.01, 0.02]}}
    with pytest.raises(fj.StudyError, match=r"2 sweep points x 600000 seeds = 1200000 tasks") as e:
        load_spec(doc, base=str(tmp_path))
    assert e.value.where == "seeds"


# ---- item 5: simulate --out over another readings file's covariance sidecar -------------------


def test_simulate_refuses_to_write_readings_over_a_covariance_file(tmp_path):
    r = _cli("simulate", "cube", "--cases", 3, "--out", tmp_path / "meas.csv")
    assert r.returncode == 0, r.stderr
    cov = tmp_path / "meas.cov.csv"
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert cov.name in before
    r = _cli("simulate", "cube", "--cases", 3, "--seed", 2, "--out", cov)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "InputError" in r.stderr and "is the covariance file of the readings 'meas.csv'" in r.stderr
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_write_csv_refuses_a_covariance_file_as_readings(tmp_path):
    import flexjoint as fj
    from flexjoint.errors import InputError

    cube = fj.example("cube")
    fj.write_csv(fj.simulate(cube, seed=1, cases=3), str(tmp_path / "m.csv"))
    before = (tmp_path / "m.cov.csv").read_bytes()
    with pytest.raises(InputError, match="covariance file of the readings 'm.csv'"):
        fj.write_csv(fj.simulate(cube, seed=2, cases=3), str(tmp_path / "m.cov.csv"))
    assert (tmp_path / "m.cov.csv").read_bytes() == before
    fj.read_csv(str(tmp_path / "m.csv"))  # the pair is still good
