"""flexjoint: identify the stiffness of flexible (welded) joints in space-frame FE models of
car bodies from static measurements, with honest uncertainties.

The package mirrors the Rust crate: :mod:`flexjoint.frame` (models), :mod:`flexjoint.analysis`
(static solve), :mod:`flexjoint.condense` (static condensation), :mod:`flexjoint.errors`."""

from ._core import Condensed, Model, __version__
from .analysis import responses_csv, solve
from .compare import mdse, with_joint_model
from .condense import condense
from .diagnose import diagnose, report_html
from .errors import (
    FileError,
    FileFormatError,
    FlexjointError,
    IdentifiabilityError,
    InputError,
    JointError,
    MeasurementError,
    MechanismError,
    ModelError,
    NumericalError,
    SolverError,
)
from .frame import EXAMPLES, example, info, load
from .identify import deterministic, identify, identify_zone, result_json
from .simulate import Measurements, read_csv, simulate, write_csv
from .solver import ORDERINGS, with_solver

__all__ = [
    "EXAMPLES",
    "ORDERINGS",
    "Condensed",
    "FileError",
    "FileFormatError",
    "FlexjointError",
    "IdentifiabilityError",
    "InputError",
    "JointError",
    "MeasurementError",
    "Measurements",
    "MechanismError",
    "Model",
    "ModelError",
    "NumericalError",
    "SolverError",
    "__version__",
    "condense",
    "deterministic",
    "diagnose",
    "example",
    "identify",
    "identify_zone",
    "info",
    "load",
    "mdse",
    "read_csv",
    "report_html",
    "responses_csv",
    "result_json",
    "simulate",
    "solve",
    "with_joint_model",
    "with_solver",
    "write_csv",
]
