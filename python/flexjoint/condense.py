"""Static condensation onto measured plus joint DOFs (Rust module ``condense``, section III)."""

from __future__ import annotations

from ._core import Condensed, Model
from .solver import with_solver

__all__ = ["Condensed", "condense"]


def condense(model: Model, retained=(), *, ordering: str | None = None, threads: int | None = None) -> Condensed:
    """Condense the structure without its joints onto ``retained`` plus every joint rotation.

    ``retained`` holds global DOF indices or ``(node, branch, dof)`` labels, or a sensor-set name;
    ``ordering`` and ``threads``: the factorization of K_CC (:mod:`flexjoint.solver`), reported in
    ``Condensed.factor`` (ordering used, nnz(L), times)."""
    model = with_solver(model, ordering, threads)
    if isinstance(retained, str):
        retained = model.sensor_set(retained)
    idx = [r if isinstance(r, int) else model.dof_index(r[0], r[2], r[1]) for r in retained]
    return model.condense(idx)
