"""Frame models: loading, bundled examples, DOF labels (Rust module ``frame``)."""

from __future__ import annotations

import json
from os import PathLike

from ._core import Model

__all__ = ["EXAMPLES", "Model", "example", "info", "load"]

EXAMPLES = ("cube", "car")


def load(model: str | PathLike[str]) -> Model:
    """A model from a file path, or a bundled example by name (``"cube"``, ``"car"``)."""
    text = str(model)
    if text in EXAMPLES:
        return Model.example(text)
    return Model.load(text)


def example(name: str) -> Model:
    """A bundled example model by name."""
    return Model.example(name)


def info(model: Model) -> dict:
    """Counts of a model: nodes, elements, dofs (all, before supports), load cases, joints."""
    return json.loads(model.info_json())
