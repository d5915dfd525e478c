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

    def to_csv(self) -> str:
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


def read_csv(path: str, covariance: str | None = None) -> Measurements:
    """Read a measurement CSV (and optionally a dense covariance CSV, one row per reading)."""
    from .errors import FileFormatError

    with open(path, encoding="utf-8") as f:
        lines = [ln.strip() for ln in f if ln.strip() and not ln.startswith("#")]
    if not lines or lines[0].replace(" ", "").lower() != HEADER:
        raise FileFormatError(f"{path}, line 1: expected the header '{HEADER}'")
    rows = []
    for i, ln in enumerate(lines[1:], start=2):
        f = [x.strip() for x in ln.split(",")]
        if len(f) != 6:
            raise FileFormatError(f"{path}, line {i}: expected 6 fields, found {len(f)}")
        try:
            rows.append((f[0], int(f[1]), int(f[2]) if f[2] else None, f[3], float(f[4]),
                         float(f[5]) if f[5] else None))
        except ValueError as e:
            raise FileFormatError(f"{path}, line {i}: {e}") from None
    V = None
    if covariance is not None:
        V = np.loadtxt(covariance, delimiter=",", ndmin=2)
    return Measurements(rows, V)


def write_csv(meas: Measurements, path: str, covariance: str | None = None) -> None:
    with open(path, "w", encoding="utf-8") as f:
        f.write(meas.to_csv())
    if covariance is not None and meas.V_m is not None:
        np.savetxt(covariance, meas.V_m, delimiter=",", fmt="%.17e")
