"""Simulated measurements (paper section V; Rust module ``simulate``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from ._core import Model

__all__ = ["Measurements", "read_csv", "simulate", "write_csv"]

HEADER = "case,node,branch,dof,value,sigma"


@dataclass
class Measurements:
    """Readings ``(case, node, branch, dof, value, sigma)`` with their covariance ``V_m``
    (``None``: diagonal from each sigma) and, for simulated data, the exact values."""

    rows: list
    V_m: np.ndarray | None = None
    exact: np.ndarray | None = None
    source: str | None = None
    covariance_source: str | None = None

    @classmethod
    def from_csv(cls, path: str, covariance: str | None = "auto") -> Measurements:
        """Same as :func:`read_csv`."""
        return read_csv(path, covariance)

    def to_csv(self) -> str:
        """The readings as CSV text (the covariance, if any, is written by :func:`write_csv`)."""
        out = [HEADER]
        for case, node, branch, dof, value, sigma in self.rows:
            b = "" if branch is None else str(branch)
            sg = "" if sigma is None else repr(float(sigma))
            out.append(f"{case},{node},{b},{dof},{float(value)!r},{sg}")
        return "\n".join(out) + "\n"


def simulate(model: Model, sensors="joint", *, parameters=None, noise: float = 0.05, absolute=None,
             floor_fraction: float = 1e-3, seed: int = 0, bias: float = 1.0, reference: bool = True,
             cases: int | None = None) -> Measurements:
    """Exact responses at ``sensors`` (a set name or ``(node, branch, dof)`` labels) with seeded
    Gaussian noise: sigma = ``noise`` x |value| (floored at ``floor_fraction`` x the largest
    response of the same kind) or ``absolute``; true loads = nominal x ``bias``; with
    ``reference`` the rotations follow the paper's reference-point scheme (V_m non-diagonal)."""
    if isinstance(sensors, str):
        sensors = model.sensor_set(sensors)
    rows, V, exact = _core.simulate(model, list(sensors), parameters, noise, absolute, floor_fraction, seed,
                                    bias, reference, cases)
    return Measurements(rows, V, exact)


def read_csv(path: str, covariance: str | None = "auto") -> Measurements:
    """Read a measurement CSV (``case,node,branch,dof,value,sigma``; errors name the file and
    line) and its covariance: ``covariance="auto"`` uses ``MEAS.cov.csv`` beside ``MEAS.csv``
    when it exists (the dense V_m that ``simulate`` writes for the reference-point scheme, one
    row and column per reading, comma-separated), a path uses that file, ``None`` uses the
    sigma column (diagonal V_m). When a covariance is used, its diagonal must agree with the
    sigma column (relative 1e-6), so that a stale sidecar is not used silently."""
    import os

    from .errors import FileError, FileFormatError

    rows = _core.read_readings(str(path))
    if covariance == "auto":
        sidecar = str(path)[:-4] + ".cov.csv" if str(path).endswith(".csv") else str(path) + ".cov.csv"
        covariance = sidecar if os.path.exists(sidecar) else None
    V = None
    if covariance is not None:
        try:
            V = np.loadtxt(covariance, delimiter=",", ndmin=2)
        except OSError as e:
            raise FileError(f"cannot read covariance '{covariance}': {e}") from None
        except ValueError as e:
            raise FileFormatError(f"{covariance}: not a comma-separated matrix of numbers ({e})") from None
        n = len(rows)
        if V.shape != (n, n):
            raise FileFormatError(f"{covariance}: covariance is {V.shape[0]}x{V.shape[1]}, but {path} has {n} "
                                  "readings (one row and column per reading)")
        sig = np.array([np.nan if r[5] is None else r[5] for r in rows])
        have = ~np.isnan(sig)
        d = np.sqrt(np.clip(np.diag(V), 0, None))
        if np.any(np.abs(d[have] - sig[have]) > 1e-6 * np.abs(sig[have])):
            i = int(np.argmax(np.abs(d - np.where(have, sig, d)) > 1e-6 * np.abs(np.where(have, sig, 1))))
            raise FileFormatError(f"{covariance}: sqrt of the diagonal ({d[i]:.6g}) disagrees with the sigma of "
                                  f"reading {i + 1} of {path} ({sig[i]:.6g}); the covariance file is stale or "
                                  "belongs to other readings")
    return Measurements(rows, V, source=str(path), covariance_source=covariance)


def write_csv(meas: Measurements, path: str, covariance: str | None = None) -> None:
    """Write the readings CSV and, when ``covariance`` is a path and V_m is known, the dense V_m."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(meas.to_csv())
    if covariance is not None and meas.V_m is not None:
        np.savetxt(covariance, meas.V_m, delimiter=",", fmt="%.17e")
