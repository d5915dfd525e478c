"""Type stubs for the native module ``flexjoint._core`` (hand-written)."""

from collections.abc import Callable, Mapping, Sequence
from typing import Any, NotRequired, TypeAlias, TypedDict, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "ALL_SENSORS",
    "DESIGN_DEFAULTS",
    "DIAGNOSE_DEFAULTS",
    "DIAGNOSE_OPTIONS",
    "EFFECT_FAMILIES",
    "EXAMPLES",
    "FULL_JOINT_PROGRESS_STAGE",
    "IDENTIFY_DEFAULTS",
    "JOINT_MODELS",
    "READINGS_HEADER",
    "SCHEDULES",
    "SIMULATE_DEFAULTS",
    "ZONE_PROGRESS_STAGE",
    "ZONE_START",
    "Condensed",
    "Model",
    "__version__",
    "chi2_log_sf",
    "chi2_sf",
    "convert_parameters",
    "covariance_csv",
    "covariance_sidecar_of",
    "design",
    "design_effects",
    "design_information",
    "designed_model",
    "deterministic",
    "diagnose",
    "identify",
    "identify_zone",
    "mdse",
    "mdse_flexibility",
    "parameter_names",
    "parse_readings",
    "read_measurements",
    "read_readings",
    "reduced_stiffness",
    "result_json",
    "sidecar_path",
    "simulate",
    "write_readings",
]

__version__: str
EFFECT_FAMILIES: tuple[str, ...]
DIAGNOSE_OPTIONS: tuple[str, ...]
DESIGN_DEFAULTS: dict[str, float | int | bool | str | tuple[float, float] | None]
DIAGNOSE_DEFAULTS: dict[str, float | int | bool]
IDENTIFY_DEFAULTS: dict[str, float | int | bool | str]
READINGS_HEADER: str
SIMULATE_DEFAULTS: dict[str, float | int | bool]
SCHEDULES: tuple[str, ...]
JOINT_MODELS: tuple[str, ...]

Label: TypeAlias = tuple[int, int | None, str]
Row: TypeAlias = tuple[str, int, int | None, str, float, float | None]
F64: TypeAlias = npt.NDArray[np.float64]
JointRef: TypeAlias = str | int
"""A joint by id ("J7") or by index (0)."""
Params: TypeAlias = Sequence[npt.ArrayLike] | Mapping[JointRef, npt.ArrayLike] | F64 | Sequence[float]
"""Joint parameters: one array per joint, ``{joint id: array}`` (other joints nominal), or one flat
array in the order of an estimate's ``names`` (``res["values"]``)."""

EXAMPLES: list[str]
"""Names of the bundled examples."""
ALL_SENSORS: str
ZONE_PROGRESS_STAGE: str
FULL_JOINT_PROGRESS_STAGE: str
ZONE_START: float
"""The sensor-set name meaning every sensor of the model ("all")."""

@final
class Model:
    """A validated frame model with its DOF numbering (immutable)."""

    @staticmethod
    def from_json(text: str, source: str = "<string>") -> Model: ...
    @staticmethod
    def load(path: str) -> Model: ...
    @staticmethod
    def example(name: str) -> Model: ...
    def to_json(self) -> str: ...
    def with_full_joints(self, joint: str | None = None) -> Model: ...
    def with_region_length(self, length: float | Sequence[float], joint: str | None = None) -> Model: ...
    def with_joints(self, nodes: str | Sequence[int] | None = None, stiffness: float | None = None) -> Model: ...
    def with_joint_model(self, kind: str,
                         parameters: Sequence[Sequence[float] | None] | Mapping[str | int, Sequence[float]] | None = None,
                         zone: Sequence[Sequence[float] | None] | Mapping[str | int, Sequence[float]] | None = None,
                         region_length: float | Sequence[float] | None = None) -> Model: ...
    def with_load_layout(self, layout: str, cases: int | None = None, joint: str | None = None,
                         force: float | None = None, moment: float | None = None,
                         seed: int | None = None) -> Model: ...
    def info_json(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def n_dofs(self) -> int: ...
    @property
    def n_free(self) -> int: ...
    @property
    def case_names(self) -> list[str]: ...
    @property
    def joint_ids(self) -> list[str]: ...
    @property
    def fixed(self) -> list[bool]: ...
    def dof_labels(self) -> list[Label]: ...
    def dof_index(self, node: int, dof: str, branch: int | None = None) -> int: ...
    def sensor_set(self, name: str) -> list[Label]: ...
    def sensor_set_names(self) -> list[str]: ...
    def nominal_parameters(self) -> list[F64]: ...
    def joint_parameter_names(self, joint: JointRef, qualified: bool = False) -> list[str]:
        """The joint's parameter names in order (``kx12``); ``qualified=True`` prefixes the
        joint id as results, ``prior`` keys and the diagnosis name them (``J7.kx12``)."""
    def joint_G(self, joint: JointRef) -> F64:
        """G_i, shape (p, 3n, 3n), with K_J = sum_i k_i G_i."""
    def joint_dofs(self, joint: JointRef) -> list[int]: ...
    def joint_stiffness(self, joint: JointRef, parameters: F64) -> F64: ...
    def loads(self) -> F64: ...
    def solve(self, parameters: Params | None = None) -> dict[str, F64]: ...
    def responses_csv(self, parameters: Params | None = None,
                      sensors: Sequence[Label] | None = None) -> str: ...
    def condense(self, retained: Sequence[int] | None = None) -> Condensed: ...
    def with_solver(self, ordering: str | None = None, threads: int | None = None) -> Model:
        """The same model with other sparse-solver settings (None keeps the current one)."""
    @property
    def solver(self) -> tuple[str, int | None]:
        """(ordering name, threads or None)."""
    def flexibility(self, loaded: Sequence[int], parameters: Params | None = None,
                    flexible_joints: bool = False) -> F64: ...

class FactorInfo(TypedDict):
    """How K_CC was factored (``Condensed.factor``)."""

    n: int
    nnz_lower: int
    zeros_dropped: int
    nnz_l: int
    ordering: str
    threads: int
    symbolic_reused: bool
    analyse_seconds: float
    numeric_seconds: float

# The dict results of the package's functions (stub only, no runtime object: import them under
# ``typing.TYPE_CHECKING``, ``from flexjoint._core import IdentifyResult``). A number that may be
# withheld is ``None`` where the docstrings say so; nested parts not spelled out are plain dicts.

class ComplianceEntries(TypedDict):
    """``identify(...)["compliance"]`` with full joints: the compliance entries C_f = K_f^-1."""

    names: list[str]
    values: F64
    std: list[float | None]
    covariance: list[list[float | None]]

class IdentifyResult(TypedDict):
    """The estimators' one result (Rust ``identify::Fit``): :func:`flexjoint.identify`'s and
    :func:`flexjoint.identify_zone`'s (``estimator`` says which; only the latter has ``model``).
    A withheld std (the parameters of ``at_bound`` and ``not_determined``) is None in ``std`` and
    in its row and column of ``covariance`` and ``correlation`` (no NaN in any result)."""

    estimator: str
    names: list[str]
    values: F64
    std: list[float | None]
    covariance: list[list[float | None]]
    correlation: list[list[float | None]]
    residuals: F64
    chi2: float
    dof: int
    iterations: int
    converged: bool
    stop_reason: str | None
    optimality: float | None
    restarts: int
    not_determined: list[str]
    condition: float | None
    notes: list[str]
    at_bound: list[str]
    poorly_determined: list[str]
    history: list[dict[str, Any]]
    compliance: NotRequired[ComplianceEntries]
    model: NotRequired[Model]

class ParameterEntry(TypedDict):
    """One parameter of a RESULT.json joint: its value and std (None where withheld)."""

    value: float
    std: float | None
    at_bound: NotRequired[bool]
    not_determined: NotRequired[bool]
    poorly_determined: NotRequired[bool]

class ResultJoint(TypedDict):
    """One joint of a RESULT.json: its model, label and parameters by name."""

    model: str
    label: str
    parameters: dict[str, ParameterEntry]

class ResultDocument(TypedDict):
    """The RESULT.json document (:func:`flexjoint.result_json`, :func:`flexjoint.read_result`)."""

    estimator: str
    joints: dict[str, ResultJoint]
    names: list[str]
    parameter_order: list[str]
    covariance: list[list[float | None]]
    correlation: list[list[float | None]]
    chi2: float
    dof: int
    iterations: int
    converged: bool
    condition: float | None
    notes: list[str]
    at_bound: list[str]
    not_determined: list[str]
    poorly_determined: list[str]
    stop_reason: NotRequired[str]
    optimality: NotRequired[float | None]
    restarts: NotRequired[int]
    history: list[dict[str, Any]]
    compliance: NotRequired[dict[str, dict[str, float | None]]]

class Verdict(TypedDict):
    """``diagnose(...)["verdict"]`` (docs/diagnosis.md)."""

    effect: str
    status: str
    share: float | None
    cluster: list[str]
    cluster_reasons: list[str]
    location: str | None
    variant: str | None
    localized_near: list[int]
    adopted: list[str]
    separators: list[dict[str, Any]]

class Shrinkage(TypedDict):
    """``diagnose(...)["shrinkage"]``: how far the gap shrinks as effects are adopted."""

    steps: list[dict[str, Any]]
    chi2_initial: float
    chi2_final: float
    dof_final: int
    p_value_final: float
    accepted: bool
    share_of_excess_explained: float | None

class DiagnosisReport(TypedDict):
    """:func:`flexjoint.diagnose`'s report (docs/diagnosis.md, "The report"); a number that came
    out undefined is None and named in ``undefined``."""

    format: str
    gap_detected: bool
    alpha: float
    chi2: float
    dof: int
    p_value: float
    screening_p_value: float
    joint_parameters: dict[str, list[float | None]]
    joint_parameters_after: dict[str, list[float | None]]
    joint_flags: dict[str, list[str]]
    joint_flags_after: dict[str, list[str]]
    readings: list[dict[str, Any]]
    per_sensor: list[dict[str, Any]]
    per_node: list[dict[str, Any]]
    per_case: list[dict[str, Any]]
    per_type: list[dict[str, Any]]
    families: list[dict[str, Any]]
    ranking: list[dict[str, Any]]
    not_testable: list[dict[str, Any]]
    min_sensitivity: float
    left_out: list[dict[str, Any]]
    verdict: Verdict
    shrinkage: Shrinkage
    refits: list[dict[str, Any]]
    adapted_model: Model | None
    notes: list[str]
    undefined: list[str]
    monte_carlo_draws: int
    view: dict[str, Any]
    baseline: dict[str, Any]
    provenance: dict[str, Any]

class MdseLevel(TypedDict):
    """:func:`flexjoint.joint_level` and :func:`flexjoint.assembly_level`'s result (section VII):
    the MDSE load and the strain energies; ``joint`` at the joint level, ``energy_flexible*`` (or
    ``energy_flexible_note``, why not) and ``loaded_dofs`` at the assembly level."""

    level: str
    joint: NotRequired[str]
    load: list[float]
    dof_names: list[str]
    dominant: str
    eigenvalue: float
    energy_complex: float
    energy_simple: float
    energy_complex_paper: float
    energy_simple_paper: float
    relative_difference: float
    energy_flexible: NotRequired[float]
    energy_flexible_paper: NotRequired[float]
    energy_flexible_note: NotRequired[str]
    loaded_dofs: NotRequired[list[str]]


@final
class Condensed:
    """K_R, F_R of the structure without joints on the retained DOFs (section III)."""

    @property
    def retained(self) -> list[int]: ...
    @property
    def K_R(self) -> F64: ...
    @property
    def F_R(self) -> F64: ...
    @property
    def factor(self) -> FactorInfo | None:
        """How K_CC was factored: n, nnz_lower, zeros_dropped, nnz_l, ordering, threads,
        symbolic_reused, analyse_seconds, numeric_seconds (None when nothing was condensed)."""
    def solve(self, parameters: Params | None = None) -> F64: ...
    def expand(self, U_R: F64) -> F64: ...

def simulate(model: Model, sensors: Sequence[Label], parameters: Params | None = None,
             relative: float | None = None, absolute: float | None = None,
             floor: tuple[float, float] | None = None, weight_relative: float | None = None,
             seed: int | None = None, bias: float | None = None, reference: bool | None = None,
             cases: int | None = None,
             averaging: tuple[int, float] | None = None) -> tuple[list[Row], F64, F64]: ...
def identify(model: Model, readings: Sequence[Row], covariance: F64 | None = None,
             initial: Params | None = None, schedule: str | None = None,
             fixed_point_steps: int | None = None, max_iterations: int | None = None,
             step_tol: float | None = None, damped: bool | None = None,
             prior: tuple[float, Sequence[tuple[str, float]]] | None = None,
             restarts: int | None = None, refuse_undetermined: bool | None = None,
             progress: Callable[[str, int, int], object] | None = None,
             notes: Sequence[str] | None = None) -> IdentifyResult:
    """Weighted least-squares identification; ``progress(stage, done, total)`` is called for the
    trust-region driver's first run and its restarts (stages "trust-region driver", "restarts");
    ``notes`` (the readings' own) come first in the result's notes."""
def identify_zone(model: Model, readings: Sequence[Row], covariance: F64 | None = None,
                  max_iterations: int | None = None, offsets: bool = False, kt: bool = False,
                  prior: tuple[float, Sequence[tuple[str, float]]] | None = None,
                  refuse_undetermined: bool | None = None,
                  progress: Callable[[str, int, int], object] | None = None,
                  notes: Sequence[str] | None = None) -> IdentifyResult: ...
def result_json(model: object, result: object) -> str:
    """The RESULT.json document of an estimator's result dict, as JSON text (Rust
    ``identify::Fit::document``)."""
def deterministic(model: Model, readings: Sequence[Row], covariance: F64 | None = None,
                  initial: Params | None = None, max_iterations: int | None = None) -> dict: ...
def mdse(K_complex: F64, K_simple: F64) -> dict: ...
def mdse_flexibility(C_complex: F64, C_simple: F64) -> dict: ...
def reduced_stiffness(kind: str, n_branches: int, parameters: F64) -> F64: ...
def convert_parameters(from_kind: str, n_branches: int, parameters: F64, to_kind: str) -> F64: ...
def parameter_names(kind: str, n_branches: int) -> list[str]: ...
def diagnose(model: Model, readings: Sequence[Row], covariance: F64 | None = None,
             initial: Params | None = None, alpha: float | None = None, draws: int | None = None,
             seed: int | None = None, max_steps: int | None = None, cluster_threshold: float | None = None,
             loo: bool | None = None,
             families: Sequence[str] | None = None,
             custom: Sequence[tuple[str, F64]] | None = None,
             options: Sequence[tuple[str, float]] | None = None,
             progress: Callable[[str, int, int], object] | None = None,
             baseline: str | None = None, notes: Sequence[str] | None = None) -> dict[str, Any]:
    """The diagnosis report as a dict (``adapted_model`` as the model's JSON value; ``None`` for
    draws / seed / max_steps means the core's defaults: 2000, 0, 3)."""
def read_readings(path: str) -> list[Row]:
    """Parse a readings CSV file; errors name the file and line."""
def parse_readings(text: str, source: str = "<string>") -> list[Row]:
    """Parse readings CSV text; errors name ``source`` and the line."""
def write_readings(rows: Sequence[Row]) -> str:
    """Readings as CSV text (the one writer); refuses case names the reader could not read
    back and non-finite values."""
def read_measurements(path: str, covariance: str | None = "auto") -> tuple[
        list[Row], F64 | None, str | None, str, list[int], tuple[str, str | None, str] | None, list[str]]:
    """A readings CSV and its covariance ("auto": the sidecar when it exists, a path, or None
    for the sigma column): (rows, V_m or None, the readings' realpath and SHA-256, each reading's
    line, the covariance file, its realpath and SHA-256 or None, notes)."""
def covariance_csv(V: F64, readings_csv: str, readings_name: str) -> str:
    """The covariance sidecar's text (the header with the readings' SHA-256, then V_m); a V_m
    that is not square is an InputError, a non-finite entry a NumericalError."""
def sidecar_path(readings_path: str) -> str:
    """``MEAS.cov.csv`` beside ``MEAS.csv``."""
def covariance_sidecar_of(first_line: str) -> str | None:
    """The readings file a flexjoint covariance header names ("" when none); None otherwise."""
def chi2_sf(x: float, k: int) -> float:
    """P(chi2_k > x) (Rust ``stats::chi2_sf``)."""
def chi2_log_sf(x: float, k: int) -> float:
    """ln P(chi2_k > x), finite where the survival function underflows (Rust ``stats::chi2_log_sf``)."""
def design(model: Model, request: str, progress: Callable[[str, int, int], object] | None = None) -> dict[str, Any]:
    """The test design of ``request`` (JSON: candidates, budget, goal, alpha, criterion, noise,
    target, compare) on ``model``: the plan as a dict (Rust ``design::design_with``);
    ``progress(stage, done, total)`` is called as its stages and passes proceed."""
def design_effects(model: Model, request: str) -> dict:
    """The discrimination's effect columns of ``request`` (its candidates and noise): families,
    locations, q (parameters per family), columns (cases x channels x sum q), in the order of
    ``design_information``'s rows (Rust ``design::discriminate::effects``)."""
def design_information(model: Model, request: str) -> dict:
    """The candidates' whitened sensitivity rows of ``request`` (its candidates and noise): names,
    channels, n_fixed, cases, rows (cases x channels x parameters), sigma, response."""
def designed_model(model: Model, plan: str) -> Model:
    """``model`` with the plan's (JSON text) load cases and a sensor set ``design``."""
