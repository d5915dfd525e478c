"""Studies: Monte Carlo coverage runs, noise and design sweeps, diagnosis studies over a
directory of cases, from a SPEC.toml (docs/studies.md), run on Dask (``dask.distributed``: a
``LocalCluster`` by default, or a cluster's scheduler) or in-process. Results land in one
JSON-lines file, one row per seeded task; a rerun resumes where a killed run stopped.

The package works without Dask; only :func:`study` with a Dask scheduler needs it
(``pip install "flexjoint[dask]"``; otherwise a :class:`~flexjoint.MissingDependencyError`)."""

from __future__ import annotations

from .run import study
from .spec import KINDS, Spec, load_spec
from .store import read as _read

__all__ = ["KINDS", "Spec", "load_spec", "read_study", "study"]


def read_study(path) -> dict:
    """The header, the rows (in file order), the keys of the tasks with more than one row
    (``duplicates``; a results file is written by one run at a time, so a duplicate means a
    file put together by hand or by an earlier version without the lock) and the notes (a torn
    last row, dropped; each duplicate, with its lines: the first row is the one a resume keeps)
    of a study results file; the file is not modified."""
    import os
    from collections import Counter

    header, rows, notes, _ = _read(os.fspath(path))
    counts = Counter(r["key"] for r in rows)
    return {"header": header, "rows": rows, "duplicates": [k for k, n in counts.items() if n > 1], "notes": notes}
