"""flexjoint: identify the stiffness of flexible (welded) joints in space-frame FE models of
car bodies from static measurements, with honest uncertainties, compare joint models, and
diagnose where and why the model and the data disagree.

The main job::

    import flexjoint as fj
    cube = fj.example("cube")                     # or fj.load("model.json")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=1, cases=10)   # or fj.read_csv("meas.csv")
    res = fj.identify(cube, meas)                 # names, values, std, covariance, chi2, notes

Comparison of joint models (section VII): identify with both models
(:func:`with_joint_model`), then :func:`joint_level` / :func:`assembly_level` on the two
results (:func:`result_json` documents), or :func:`mdse` on two stiffness matrices.
Diagnosis: :func:`diagnose`, :func:`report` (the HTML report page; :func:`report_html` the same, as text).

The package mirrors the Rust crate: :mod:`flexjoint.frame` (models), :mod:`flexjoint.analysis`
(static solve), :mod:`flexjoint.condense` (static condensation), :mod:`flexjoint.simulate`,
:mod:`flexjoint.identify`, :mod:`flexjoint.compare`, :mod:`flexjoint.diagnose`,
:mod:`flexjoint.errors`; :mod:`flexjoint.interop` writes models out (OpenSeesPy script, Nastran
deck; docs/interop.md); :mod:`flexjoint.studies` runs coverage, sweep and diagnosis studies on
Dask (:func:`study`, docs/studies.md)."""

from . import interop as interop  # fj.interop.to_opensees / to_bdf (docs/interop.md)
from ._core import Condensed, Model, __version__
from .analysis import responses_csv, solve
from .compare import assembly_level, joint_level, mdse, with_joint_model
from .condense import condense
from .design import DEFAULTS as DESIGN_DEFAULTS
from .design import design, design_effects, design_information, designed_model
from .design_page import design_page
from .diagnose import DEFAULTS as DIAGNOSE_DEFAULTS
from .diagnose import FAMILIES as EFFECT_FAMILIES
from .diagnose import OPTIONS as DIAGNOSE_OPTIONS
from .diagnose import diagnose, report_html
from .errors import (
    DesignError,
    FileError,
    FileFormatError,
    FlexjointError,
    IdentifiabilityError,
    InputError,
    JointError,
    MeasurementError,
    MechanismError,
    MissingDependencyError,
    ModelError,
    NumericalError,
    SolverError,
    StudyError,
)
from .frame import EXAMPLES, example, info, load, with_joints
from .identify import DEFAULTS as IDENTIFY_DEFAULTS
from .identify import deterministic, identify, identify_zone, result_json
from .report_page import report
from .simulate import DEFAULTS as SIMULATE_DEFAULTS
from .simulate import Measurements, read_csv, simulate, write_csv
from .solver import ORDERINGS, with_solver
from .studies import read_study, study  # studies on Dask (docs/studies.md); dask itself is imported on use

__all__ = [
    "DESIGN_DEFAULTS",
    "DIAGNOSE_DEFAULTS",
    "DIAGNOSE_OPTIONS",
    "EFFECT_FAMILIES",
    "EXAMPLES",
    "IDENTIFY_DEFAULTS",
    "ORDERINGS",
    "SIMULATE_DEFAULTS",
    "Condensed",
    "DesignError",
    "FileError",
    "FileFormatError",
    "FlexjointError",
    "IdentifiabilityError",
    "InputError",
    "JointError",
    "MeasurementError",
    "Measurements",
    "MechanismError",
    "MissingDependencyError",
    "Model",
    "ModelError",
    "NumericalError",
    "SolverError",
    "StudyError",
    "__version__",
    "assembly_level",
    "condense",
    "design",
    "design_effects",
    "design_information",
    "design_page",
    "designed_model",
    "deterministic",
    "diagnose",
    "example",
    "identify",
    "identify_zone",
    "info",
    "joint_level",
    "load",
    "mdse",
    "read_csv",
    "read_study",
    "report",
    "report_html",
    "responses_csv",
    "result_json",
    "simulate",
    "solve",
    "study",
    "with_joint_model",
    "with_joints",
    "with_solver",
    "write_csv",
]
