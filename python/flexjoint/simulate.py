"""Simulated measurements (paper section V; Rust module ``simulate``)."""

from __future__ import annotations

import contextlib
import re
from dataclasses import dataclass, field

import numpy as np

from . import _core
from ._core import Model

__all__ = ["DEFAULTS", "Measurements", "covariance_csv", "is_own_sidecar", "read_csv", "sidecar_path", "simulate", "write_csv"]

HEADER: str = _core.READINGS_HEADER  # the readings CSV's header (Rust io::csv::HEADER)

#: The simulation's defaults, stated once in the core (Rust ``simulate::SimulateOptions::default``);
#: an option of :func:`simulate` left None takes its value from here.
DEFAULTS: dict = _core.SIMULATE_DEFAULTS


@dataclass
class Measurements:
    """Readings ``(case, node, branch, dof, value, sigma)`` with their covariance ``V_m``
    (``None``: diagonal from each sigma) and, for simulated data, the exact values."""

    rows: list
    V_m: np.ndarray | None = None
    exact: np.ndarray | None = None
    source: str | None = None
    covariance_source: str | None = None
    #: SHA-256 of the readings file's bytes (and of the covariance file's) as :func:`read_csv`
    #: read them; None for readings made in memory.
    sha256: str | None = None
    covariance_sha256: str | None = None
    #: The files' absolute paths with links resolved, as :func:`read_csv` found them (``source``
    #: is the path as given, relative to the working directory of that moment).
    source_realpath: str | None = None
    covariance_realpath: str | None = None
    #: The CSV line of each reading, as :func:`read_csv` read them (errors about a reading name
    #: the file and its line: :func:`naming_lines`); None for readings made in memory.
    lines: list[int] | None = None
    #: What :func:`read_csv` had to assume (the diagonal V_m when no covariance file was found);
    #: :func:`~flexjoint.identify` and :func:`~flexjoint.diagnose` copy these into their notes.
    notes: list[str] = field(default_factory=list)

    def __repr__(self) -> str:
        """One line: counts, cases, sensors, the covariance, the source (not every reading)."""
        cases = {r[0] for r in self.rows}
        sensors = {(r[1], r[2], r[3]) for r in self.rows}
        cov = "diagonal V_m" if self.V_m is None else "full V_m"
        src = f", source={self.source!r}" if self.source else ""
        return (f"Measurements({len(self.rows)} readings, {len(cases)} load cases, {len(sensors)} sensors, "
                f"{cov}{', with the noise-free values (exact)' if self.exact is not None else ''}{src})")

    @classmethod
    def from_csv(cls, path: str, covariance: str | None = "auto") -> Measurements:
        """Same as :func:`read_csv`."""
        return read_csv(path, covariance)

    def to_csv(self) -> str:
        """The readings as CSV text, by the one CSV writer (Rust, ``src/io/csv.rs``): a case
        name the reader could not read back, or a non-finite value, is an error (the
        covariance, if any, is written by :func:`write_csv`)."""
        return _core.write_readings(list(self.rows))


def simulate(model: Model, sensors="joint", *, parameters=None, noise: float | None = None, absolute=None,
             floor=None, weight_relative: float | None = None, seed: int | None = None,
             bias: float | None = None, reference: bool | None = None, cases: int | None = None, averaging=None, ordering: str | None = None,
             threads: int | None = None) -> Measurements:
    """Exact responses at ``sensors`` (a set name or ``(node, branch, dof)`` labels) with seeded
    Gaussian noise, the paper's section V / VI-A model: sigma = ``noise`` x |value| ("5% of the
    respective translations or rotations"), or ``absolute`` for every reading.

    ``floor``: an optional absolute floor on sigma, a float for both kinds or a pair
    ``(translations in m, rotations in rad)``; without it a reading whose sigma would be 0 is a
    :class:`MeasurementError` naming it. ``noise=0``: exact readings, weighted with sigma =
    ``weight_relative`` x |value| (default 5%, the paper's level). True loads = nominal x
    ``bias`` (Fig. 5); with ``reference`` the rotations follow the paper's reference-point
    scheme (V_m non-diagonal). ``averaging=(points, spacing)``: each branch-end rotation is read
    as the mean of ``points`` stations ``spacing`` m apart along the branch member, starting at
    the branch end (section V's third error source; its noise is 1/sqrt(points) of one
    station's). ``ordering``, ``threads``: the sparse factorization of the solve
    (:mod:`flexjoint.solver`).

    An option left None is the core's default (:data:`DEFAULTS`, ``flexjoint.SIMULATE_DEFAULTS``,
    Rust ``simulate::SimulateOptions::default``: ``noise`` and ``weight_relative`` 0.05, seed 0,
    ``bias`` 1, ``reference`` on)."""
    from .solver import with_solver

    model = with_solver(model, ordering, threads)
    if isinstance(sensors, str):
        sensors = model.sensor_set(sensors)
    rows, V, exact = _core.simulate(model, sensors, parameters, noise, absolute, floor, weight_relative, seed, bias,
                                    reference, cases, averaging)
    return Measurements(rows, V, exact)


def measurements_in(measurements, what: str = "measurements") -> tuple[list, np.ndarray | None]:
    """The readings and the dense V_m (None: diagonal) of a :class:`Measurements` argument, for
    the core; anything else is a :class:`~flexjoint.MeasurementError` naming the argument."""
    if not isinstance(measurements, Measurements):
        from .errors import MeasurementError

        raise MeasurementError(f"{what}: expected flexjoint.Measurements (from flexjoint.simulate or "
                               f"flexjoint.read_csv), got {type(measurements).__name__}")
    V = measurements.V_m
    return list(measurements.rows), None if V is None else np.ascontiguousarray(V, dtype=float)


@contextlib.contextmanager
def naming_lines(measurements):
    """Re-raise an input error about ``reading N`` (the core's numbering, from 0) with the
    readings file and the CSV line of that reading in front, when the readings came from a file."""
    from .errors import InputError

    try:
        yield
    except InputError as e:
        msg = str(e)
        m = re.match(r"reading (\d+)\b", msg)
        lines = getattr(measurements, "lines", None)
        src = getattr(measurements, "source", None)
        if m is None or not lines or not src or int(m.group(1)) >= len(lines):
            raise
        raise type(e)(f"{src}, line {lines[int(m.group(1))]}: {msg}") from None


def sidecar_path(path) -> str:
    """``MEAS.cov.csv`` beside ``MEAS.csv`` (``MEAS.cov.csv`` for any other name too): the core's
    rule (``io::covariance::sidecar_path``)."""
    return _core.sidecar_path(str(path))


def read_csv(path: str, covariance: str | None = "auto") -> Measurements:
    """Read a measurement CSV (``case,node,branch,dof,value,sigma``; errors name the file and
    line) and its covariance: ``covariance="auto"`` uses ``MEAS.cov.csv`` beside ``MEAS.csv``
    when it exists (the dense V_m that ``simulate`` writes for the reference-point scheme, one
    row and column per reading, comma-separated), a path uses that file, ``None`` uses the
    sigma column (diagonal V_m). When ``"auto"`` finds no such file, the fallback to the
    diagonal V_m is recorded in ``Measurements.notes`` (and so in the notes of
    :func:`~flexjoint.identify` and :func:`~flexjoint.diagnose`).

    A covariance file written by flexjoint carries the SHA-256 of its readings file in its
    header; a mismatch (a stale or half-replaced pair) is a :class:`FileFormatError`. In any
    case its diagonal must agree with the sigma column (relative 1e-6). The reading and every
    check are the core's (Rust ``io::read_measurements``), so a Rust caller gets the same."""
    path = str(path)
    cov = None if covariance is None else str(covariance)
    rows, V, real, digest, lines, cov_file, notes = _core.read_measurements(path, cov)
    cov_path, cov_real, cov_digest = cov_file if cov_file is not None else (None, None, None)
    return Measurements(rows, V, source=path, covariance_source=cov_path, notes=notes, sha256=digest,
                        lines=lines, covariance_sha256=cov_digest, source_realpath=real,
                        covariance_realpath=cov_real)


def covariance_csv(V, readings_csv: str, readings_name: str) -> str:
    """The covariance sidecar text: a header naming the readings file and the SHA-256 of its
    exact text, then V_m (``{:.17e}``, 18 significant digits); refuses a V_m that is not square
    (InputError) or not finite (NumericalError) (the core's writer,
    ``io::covariance::write_covariance``)."""
    return _core.covariance_csv(np.ascontiguousarray(V, dtype=float), readings_csv, readings_name)


def _sidecar_of(path) -> str | None:
    """The readings file a covariance file flexjoint wrote names ("" when none), None when
    ``path`` is not such a file (or cannot be read)."""
    try:
        with open(path, encoding="utf-8") as f:
            return _core.covariance_sidecar_of(f.readline().rstrip("\n"))
    except (OSError, UnicodeDecodeError):
        return None


def is_own_sidecar(path) -> bool:
    """Whether ``path`` is a covariance file flexjoint wrote (its first line carries the tag)."""
    return _sidecar_of(path) is not None


def refuse_over_sidecar(path) -> None:
    """An InputError when the readings' ``path`` is a covariance file flexjoint wrote (another
    readings file's ``MEAS.cov.csv``): writing readings there would silently take the covariance
    away from the readings it belongs to."""
    from .errors import InputError

    of = _sidecar_of(path)
    if of is not None:
        raise InputError(f"'{path}' is the covariance file of the readings '{of or 'another readings file'}': "
                         "refusing to write readings over it (choose another output path)")


def write_csv(meas: Measurements, path: str, covariance: str | None = "auto") -> str | None:
    """Write the readings CSV and its covariance sidecar; returns the sidecar's path (None when
    none was written).

    ``covariance="auto"`` (the default, what ``flexjoint simulate`` does) writes V_m to
    ``MEAS.cov.csv`` beside ``MEAS.csv`` whenever it carries more than the sigma column (it has
    off-diagonal terms, as the reference-point scheme's readings do), so that :func:`read_csv`
    reads back the same V_m; when V_m is diagonal or unknown no sidecar is written and a stale
    one flexjoint wrote there before is removed (it described other readings). A path writes
    the sidecar there (when V_m is known); ``None`` writes none. A ``path`` that is a
    covariance file flexjoint wrote (another readings file's sidecar) is an InputError.

    The sidecar carries the readings' checksum in its header. Both files are written atomically
    (temporary file, fsync, rename), the covariance first: a writer killed between the two leaves
    a pair whose checksum does not match, which :func:`read_csv` refuses, never a silent
    mismatch."""
    import os

    from ._files import atomic_write

    if not isinstance(meas, Measurements):
        from .errors import MeasurementError

        raise MeasurementError(f"write_csv: expected flexjoint.Measurements (from flexjoint.simulate or "
                               f"flexjoint.read_csv), got {type(meas).__name__}")
    refuse_over_sidecar(path)
    text = meas.to_csv()
    V = None if meas.V_m is None else np.asarray(meas.V_m, dtype=float)
    if covariance == "auto":
        sidecar = sidecar_path(path)
        if V is None or not np.any(V - np.diag(np.diag(V))):
            atomic_write(path, text)
            if is_own_sidecar(sidecar):
                os.remove(sidecar)
            return None
        covariance = sidecar
    if covariance is not None and V is not None:
        atomic_write(covariance, covariance_csv(V, text, os.path.basename(str(path))))
        atomic_write(path, text)
        return str(covariance)
    atomic_write(path, text)
    return None
