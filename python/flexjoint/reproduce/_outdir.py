"""``reproduce``'s output directory: only its own files, written as a set.

A run writes nothing into ``--out`` until it has finished: it writes every file into a staging
directory inside it (``.flexjoint-reproduce-*.tmp``), then, holding the directory's lock
(``.flexjoint-reproduce.lock``: a second run on the same directory is refused at once), checks
that no file it is about to replace is one it did not write, and moves them in. What it wrote is
recorded in ``flexjoint-manifest.json`` (each file's SHA-256), written before the move with
``"complete": false`` and again, last, with ``"complete": true``; a run killed in between leaves
the manifest saying so, and the next run says so and completes the set.

The directory must be new, empty, or one an earlier ``reproduce`` wrote (it has the manifest). A
file of the same name that the manifest does not list, or that was changed since it was
written, is never replaced: an :class:`InputError` naming it, before anything is moved. A
staging directory left by a killed run is removed by the next run."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile

from .._files import WriterLock, atomic_write, dumps_json, fsync_directory, sha256_bytes
from ..errors import FileError, InputError

MANIFEST = "flexjoint-manifest.json"
LOCK = ".flexjoint-reproduce.lock"
STAGING = ".flexjoint-reproduce-"  # + random + ".tmp"
FORMAT = 1


def _manifest(out: str) -> dict | None:
    path = os.path.join(out, MANIFEST)
    if not os.path.lexists(path):
        return None
    try:
        with open(path, "rb") as f:
            doc = json.loads(f.read().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        doc = None
    if not (isinstance(doc, dict) and doc.get("flexjoint_reproduce") == FORMAT and isinstance(doc.get("files"), dict)):
        raise InputError(f"--out '{out}': {MANIFEST} there is not a flexjoint reproduce manifest: refusing to write "
                         "into the directory (choose a new or empty --out)")
    return doc


def _ours(name: str) -> bool:
    return name in (MANIFEST, LOCK) or (name.startswith(STAGING) and name.endswith(".tmp"))


def _directory(out) -> tuple[str, bool]:
    """``out`` checked and created (and whether it was created now): a named error for an empty
    path, a file, a path under a file or a directory that cannot be created."""
    if not isinstance(out, str | os.PathLike):
        raise InputError(f"--out {out!r}: expected a directory path")
    out = os.fspath(out)
    if not out.strip():
        raise InputError("--out '': expected a directory path")
    if os.path.lexists(out) and not os.path.isdir(out):
        raise InputError(f"--out '{out}' is a file, not a directory: choose a new or empty directory")
    created = not os.path.lexists(out)
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise FileError(f"--out '{out}': cannot create the directory: {e.strerror or e}") from None
    return out, created


class OutputSet:
    """The context of one run writing into ``out``: :attr:`staging` is where it writes; on a
    clean exit :meth:`commit` moves the files in (else the staging directory is removed)."""

    def __init__(self, out):
        self.out, self._created = _directory(out)
        self._committed = False
        try:
            self.lock = WriterLock(os.path.join(self.out, LOCK), lambda who: InputError(
                f"--out '{self.out}' is being written by another flexjoint reproduce{who}: one run per directory at "
                "a time (wait for it, or choose another --out)"))
        except BaseException:
            if self._created:
                with contextlib.suppress(OSError):
                    os.rmdir(self.out)
            raise
        try:
            self.notes: list[str] = []
            self.manifest = _manifest(self.out)
            entries = [n for n in os.listdir(self.out) if not _ours(n)]
            if self.manifest is None and entries:
                shown = ", ".join(sorted(entries)[:5]) + (", ..." if len(entries) > 5 else "")
                raise InputError(f"--out '{self.out}' is not empty ({shown}) and was not written by flexjoint "
                                 f"reproduce (no {MANIFEST}): refusing to write beside files it did not write; "
                                 "choose a new or empty directory")
            if self.manifest is not None and not self.manifest.get("complete", False):
                self.notes.append(f"the previous run into '{self.out}' was interrupted while moving its files in; "
                                  "this run writes a complete set")
            for n in os.listdir(self.out):  # staging directories of killed runs
                if n.startswith(STAGING) and n.endswith(".tmp"):
                    shutil.rmtree(os.path.join(self.out, n), ignore_errors=True)
            self.staging = tempfile.mkdtemp(prefix=STAGING, suffix=".tmp", dir=self.out)
        except OSError as e:
            self.close()
            raise FileError(f"--out '{self.out}': {e.strerror or e}") from None
        except BaseException:
            self.close()
            raise

    def final(self, path: str) -> str:
        """The path in ``out`` of a file written at ``path`` in the staging directory."""
        rel = os.path.relpath(path, self.staging)
        return path if rel.startswith(os.pardir) else os.path.join(self.out, rel)

    def commit(self) -> list[str]:
        """Move every staged file into ``out`` (refusing, before any move, to replace a file the
        manifest does not list or one changed since); returns their final paths."""
        files = {}
        for name in sorted(os.listdir(self.staging)):
            p = os.path.join(self.staging, name)
            if os.path.isfile(p) and not name.endswith(".tmp"):
                with open(p, "rb") as f:
                    files[name] = sha256_bytes(f.read())
        known = dict(self.manifest["files"]) if self.manifest else {}
        complete = bool(self.manifest and self.manifest.get("complete", False))
        refused = []
        for name in files:
            dest = os.path.join(self.out, name)
            if not os.path.lexists(dest):
                continue
            if name not in known or os.path.islink(dest) or not os.path.isfile(dest):
                refused.append(f"{name} (not written by flexjoint reproduce)")
            elif complete and _sha256_file(dest) != known[name]:
                refused.append(f"{name} (changed since flexjoint reproduce wrote it)")
        if refused:
            raise InputError(f"--out '{self.out}': refusing to replace {', '.join(refused)}; nothing was written "
                             "(move them away or choose a new or empty directory)")
        merged = {**known, **files}
        self._write_manifest(merged, complete=False, run=sorted(files))
        for name in files:
            os.replace(os.path.join(self.staging, name), os.path.join(self.out, name))
        fsync_directory(self.out)
        self._write_manifest(merged, complete=True, run=sorted(files))
        self._committed = True
        return [os.path.join(self.out, n) for n in files]

    def _write_manifest(self, files: dict, *, complete: bool, run: list[str]) -> None:
        doc = {"flexjoint_reproduce": FORMAT, "complete": complete, "last_run": run,
               "files": dict(sorted(files.items()))}
        atomic_write(os.path.join(self.out, MANIFEST), dumps_json(doc, MANIFEST) + "\n")

    def close(self) -> None:
        """Remove the staging directory, release the lock, and remove ``out`` again when this
        run created it and leaves it empty (a run that failed)."""
        staging = getattr(self, "staging", None)
        if staging:
            shutil.rmtree(staging, ignore_errors=True)
        self.lock.release()
        if self._created and not self._committed:
            with contextlib.suppress(OSError):
                os.rmdir(self.out)  # only if empty

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _sha256_file(path: str) -> str | None:
    try:
        with open(path, "rb") as f:
            return sha256_bytes(f.read())
    except OSError:
        return None
