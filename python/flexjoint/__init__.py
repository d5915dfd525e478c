"""flexjoint: identify the stiffness of flexible (welded) joints in space-frame FE models of
car bodies from static measurements, with honest uncertainties.

The package mirrors the Rust crate: :mod:`flexjoint.frame` (models), :mod:`flexjoint.analysis`
(static solve), :mod:`flexjoint.condense` (static condensation), :mod:`flexjoint.errors`."""

from ._core import Condensed, Model, __version__
from .analysis import responses_csv, solve
from .condense import condense
from .errors import (
    FileError,
    FileFormatError,
    FlexjointError,
    InputError,
    JointError,
    IdentifiabilityError,
    MeasurementError,
    MechanismError,
    ModelError,
)
from .frame import EXAMPLES, example, info, load
from .identify import identify, result_json
from .simulate import Measurements, simulate

__all__ = [
    "Model",
    "Condensed",
    "__version__",
    "load",
    "example",
    "info",
    "EXAMPLES",
    "solve",
    "responses_csv",
    "condense",
    "simulate",
    "Measurements",
    "identify",
    "result_json",
    "FlexjointError",
    "InputError",
    "ModelError",
    "JointError",
    "FileFormatError",
    "FileError",
    "MechanismError",
    "MeasurementError",
    "IdentifiabilityError",
]
