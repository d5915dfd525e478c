"""Reproduce the paper's section VI (Tables 2, 4, 5, Figs. 4 and 6) and section VII (Table 6,
MDSE energies) on the bundled examples, our numbers beside the paper's.

One module per study, each writing Markdown and CSV tables and PNG plots into a directory and
returning its key numbers and its ledger records (:mod:`.ledger`)::

    cube       Table 2 and Fig. 4          car       Tables 4 and 5
    bias       Fig. 6                      coupling  Table 6 and the section VII energies
    coverage   calibration of Eq. 10       causes    the runs that explain the differences

``flexjoint reproduce all --out DIR`` runs them all and writes ``DIR/ledger.json`` (one record
per number printed in the paper's results) and ``DIR/reproduction.md``, the page
``docs/reproduction.md`` is copied from. ``--fast`` runs a reduced version for the tests."""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np

from .._files import write_json
from ._outdir import OutputSet as _OutputSet
from ._writer import SHOWN
from .bias import bias
from .car import car
from .causes import causes
from .coupling import coupling
from .coverage import coverage
from .cube import cube
from .document import document
from .ledger import Ledger
from .paper import NAMES9

__all__ = ["NAMES9", "STUDIES", "Ledger", "bias", "car", "causes", "coupling", "coverage", "cube", "main", "run",
           "run_all"]

STUDIES = {"cube": cube, "bias": bias, "car": car, "coupling": coupling, "coverage": coverage, "causes": causes}


def run(study: str, out: str, *, seed: int = 1, fast: bool = False, progress=None) -> dict:
    """Run one study (or ``"all"``: :func:`run_all`) into the directory ``out``: new, empty, or
    written by reproduce before (:mod:`._outdir`); its files are moved in, as a set, when the
    study has finished. ``progress``: as for :func:`flexjoint.diagnose` (stage ``"studies"``, one
    unit per study of ``"all"``)."""
    if study not in STUDIES and study != "all":
        from ..errors import InputError

        raise InputError(f"study {study!r}: expected one of {', '.join(STUDIES)} or 'all'")
    from .._progress import resolve

    with _OutputSet(out) as d:
        res = _run(study, d, seed, fast, resolve(progress, "reproduce"))
        d.commit()
    return res


def run_all(out: str, *, seed: int = 1, fast: bool = False, progress=None) -> dict:
    """Every study into ``out``, then ``ledger.json`` and ``reproduction.md`` (as :func:`run`)."""
    return run("all", out, seed=seed, fast=fast, progress=progress)


def _run(study: str, d, seed: int, fast: bool, progress=None) -> dict:
    """``study`` (or ``"all"``) written into the staging directory of ``d`` (an output set)."""
    SHOWN[d.staging] = d.out
    try:
        if study != "all":
            return _final(d, STUDIES[study](d.staging, seed=seed, fast=fast))
        out = d.staging
        t0 = time.perf_counter()
        results = {}
        for i, (name, f) in enumerate(STUDIES.items()):
            if progress is not None:
                progress("studies", i, len(STUDIES))
            results[name] = f(out, seed=seed, fast=fast)
        if progress is not None:
            progress("studies", len(STUDIES), len(STUDIES))
        led = Ledger()
        for r in results.values():
            if "ledger" in r:
                led.extend(r["ledger"])
        path = os.path.join(out, "ledger.json")
        write_json(path, led.records)
        doc = document(out, results, led, seed=seed, fast=fast)
        files = [f for r in results.values() for f in r["files"]] + [path, doc]
        return _final(d, {"studies": results, "ledger": led, "files": files, "seconds": time.perf_counter() - t0})
    finally:
        SHOWN.pop(d.staging, None)


def _final(d, obj):
    """``obj`` with every path into the staging directory replaced by its path in ``out``."""
    if isinstance(obj, dict):
        return {k: _final(d, v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_final(d, v) for v in obj]
    if isinstance(obj, str) and obj.startswith(d.staging):
        return d.final(obj)
    return obj


def _plain(obj):
    """JSON-ready: arrays to lists, ledgers to records, a failed run's NaN to null."""
    if isinstance(obj, Ledger):
        return obj.records
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and math.isnan(obj):
        return None
    return obj


def main(args) -> int:
    """``flexjoint reproduce`` (argparse namespace with study, out, seed, fast). Without
    matplotlib the tables are written and the figures are not, which stderr says."""
    import sys

    from .._progress import stderr_reporter
    from ._writer import NO_MATPLOTLIB, plt_

    with _OutputSet(args.out) as d:
        res = _run(args.study, d, args.seed, args.fast, stderr_reporter("reproduce"))
        doc = {k: v for k, v in res.items() if k not in ("files",)}
        write_json(os.path.join(d.staging, f"{args.study}.json"), json.loads(json.dumps(_plain(doc))))
        notes = d.notes
        files = d.commit()
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    for f in files:
        print(f"wrote {f}", file=sys.stderr)
    if plt_() is None:
        print(f"note: the figures were not drawn, only the tables: {NO_MATPLOTLIB}", file=sys.stderr)
    print(f"{args.study}: {res['seconds']:.1f} s", file=sys.stderr)
    return 0
