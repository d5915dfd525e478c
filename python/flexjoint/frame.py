"""Frame models: loading, bundled examples, DOF labels (Rust module ``frame``)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from os import PathLike

from . import _core
from ._core import Model

__all__ = ["EXAMPLES", "Model", "example", "info", "load", "with_joints"]

EXAMPLES: tuple[str, ...] = tuple(_core.EXAMPLES)  # the bundled examples' names (Rust ``examples::NAMES``)


def load(model: str | PathLike[str]) -> Model:
    """A model from a file path, or a bundled example by name (``"cube"``, ``"car"``). A name
    that is neither is a :class:`~flexjoint.FileError` saying both."""
    if not isinstance(model, str | os.PathLike):
        from .errors import InputError

        raise InputError(f"model: expected a model file path or a bundled example's name ({', '.join(EXAMPLES)}), "
                         f"got {type(model).__name__}")
    text = os.fspath(model)
    if text in EXAMPLES:
        return Model.example(text)
    if not os.path.exists(text):
        from .errors import FileError

        raise FileError(f"cannot read model '{text}': no such file, and no bundled example of that name "
                        f"(examples: {', '.join(EXAMPLES)})")
    return Model.load(text)


def example(name: str) -> Model:
    """A bundled example model by name."""
    return Model.example(name)


def info(model: Model) -> dict:
    """Counts of a model: nodes, elements, dofs (all, before supports), load cases, joints."""
    return json.loads(model.info_json())


def with_joints(model: Model, nodes: str | Sequence[int] = "all", *, stiffness: float | None = None) -> Model:
    """A copy of ``model`` with an uncoupled flexible joint (paper Eq. 3) at every node that
    joins three or more members (``nodes="all"``: those not supported, not a joint already and
    with no rotation load or sensor) or at the listed node ids; every spring at ``stiffness``
    (N m/rad), by default the median of the model's identified uncoupled springs. Joint ids are
    ``J<node>``. Identify such a model with a prior (``identify(..., prior={"factor": 2})``):
    a static test does not determine a thousand springs on its own. A node that cannot carry a
    joint is a :class:`JointError` that says why (Rust ``joint::select::with_joints``)."""
    return model.with_joints(nodes, stiffness)
