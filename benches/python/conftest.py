"""Shared set-up of the side-by-side benchmarks: flexjoint against the plain NumPy/SciPy reference
(benches/scipy_reference.py) on the same models and the same simulated data.

Run with ``pytest benches/python --benchmark-only`` (not collected by the default ``pytest``,
whose testpaths are tests/python). Time a *release* build of flexjoint (``pip install .``); the
editable ``maturin develop --profile dev`` build compiles the crate itself without
optimization), with ``OPENBLAS_NUM_THREADS=1`` (faer is built sequential; a multi-threaded
OpenBLAS on 2 cores only adds contention to these small dense problems). See docs/benchmarks.md."""

from __future__ import annotations

import importlib.util
import json
import os
from dataclasses import dataclass
from pathlib import Path

import flexjoint as fj
import numpy as np
import pytest

pytest.importorskip("pytest_benchmark")

_PATH = Path(__file__).resolve().parents[1] / "scipy_reference.py"
_spec = importlib.util.spec_from_file_location("scipy_reference", _PATH)
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)


@dataclass
class Data:
    """One identification data set, prepared for both sides."""

    name: str
    cases: int
    model: fj.Model
    meas: fj.Measurements
    structure: ref.Structure
    problem: ref.Problem
    k0: np.ndarray


_cache: dict[tuple[str, int], Data] = {}


def data(name: str, cases: int) -> Data:
    """``fj.simulate(model, "joint", seed=1, cases=cases)`` and the reference's set-up problem."""
    key = (name, cases)
    if key not in _cache:
        m = fj.example(name)
        meas = fj.simulate(m, "joint", seed=1, cases=cases)
        s = ref.structure_from_model(m)
        pr = ref.Problem(s, meas.rows, meas.V_m)
        _cache[key] = Data(name, cases, m, meas, s, pr, pr.flatten(m.nominal_parameters()))
    return _cache[key]


@pytest.fixture(scope="session")
def reference():
    return ref


def pytest_benchmark_update_machine_info(config, machine_info):
    core = Path(fj._core.__file__)
    machine_info["flexjoint"] = {
        "version": fj.__version__,
        "native_module": str(core),
        "native_module_bytes": core.stat().st_size,
        "numpy": np.__version__,
        "scipy": __import__("scipy").__version__,
        "cpu_count": os.cpu_count(),
        # faer runs sequentially; OPENBLAS_NUM_THREADS=1 keeps the reference single-threaded too.
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }
    machine_info["models"] = {
        n: json.loads(fj.example(n).info_json()) | {"free_dofs": fj.example(n).n_free} for n in fj.EXAMPLES
    }
