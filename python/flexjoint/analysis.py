"""Static analysis of the full structure with its joints (Rust module ``analysis``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ._core import Model
from .solver import with_solver

__all__ = ["responses_csv", "solve"]


def solve(model: Model, parameters: Sequence[np.ndarray] | None = None, *, ordering: str | None = None,
          threads: int | None = None) -> dict[str, np.ndarray]:
    """Displacements, reactions and strain energies for every load case (K(k_J) U = F, Eq. 1).

    ``parameters``: one array per joint, a mapping ``{joint id: array}``, or one flat array in
    the order of an estimate's ``names`` (nominal values when omitted); ``ordering`` and
    ``threads``: the sparse factorization (:mod:`flexjoint.solver`)."""
    params = parameters  # per joint, by joint id, or flat: read by the core
    return with_solver(model, ordering, threads).solve(params)


def responses_csv(model: Model, parameters=None, sensors=None, *, ordering: str | None = None,
                  threads: int | None = None) -> str:
    """Responses as CSV text (``case,node,branch,dof,value,sigma``) at ``sensors``
    (a sensor-set name or a list of ``(node, branch, dof)``), or at every DOF."""
    model = with_solver(model, ordering, threads)
    if isinstance(sensors, str):
        sensors = model.sensor_set(sensors)
    params = parameters  # per joint, by joint id, or flat: read by the core
    return model.responses_csv(params, sensors)
