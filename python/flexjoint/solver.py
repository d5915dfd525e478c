"""Sparse-solver settings (Rust module ``solver``, issue 12): the fill-reducing ordering and the
threads of every sparse factorization of a model (condensation, full solve, sensitivities).

``ordering``: ``"auto"`` (default: AMD on the node graph for small matrices, METIS nested
dissection from about 1.5e4 unknowns), ``"metis"``, ``"amd"`` (AMD on the DOF graph, the
ordering before issue 12) or ``"node-amd"``. ``threads``: threads of the numeric factorization
of matrices with 3e4 unknowns or more (1: sequential); by default ``FLEXJOINT_THREADS``, else
every core. An unknown name or a thread count that is not a positive integer raises
:class:`~flexjoint.errors.SolverError`."""

from __future__ import annotations

from ._core import Model

__all__ = ["ORDERINGS", "with_solver"]

ORDERINGS = ("auto", "metis", "amd", "node-amd")


def with_solver(model: Model, ordering: str | None = None, threads: int | None = None) -> Model:
    """``model`` with other solver settings (``None`` keeps the current one); the same object
    when both are ``None``. Validated in the core."""
    if ordering is None and threads is None:
        return model
    return model.with_solver(ordering, threads)
