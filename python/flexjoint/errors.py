"""The flexjoint exception hierarchy. Every error raised by the native core maps to one
of these (the mapping lives in ``src/python/errors.rs``). Bad input subclasses
``ValueError``; a singular structure raises :class:`MechanismError` naming the node and DOF."""


class FlexjointError(Exception):
    """Base class of every flexjoint error."""


class InputError(FlexjointError, ValueError):
    """Bad input: a value, array or argument that cannot be used."""


class ModelError(InputError):
    """An invalid model: unknown or duplicate ids, bad properties or geometry."""


class JointError(InputError):
    """An invalid flexible joint definition or joint parameters."""


class FileFormatError(InputError):
    """A model or measurement file that cannot be parsed (or has the wrong format tag)."""


class FileError(FlexjointError, OSError):
    """A file that cannot be read or written."""


class MechanismError(FlexjointError):
    """The stiffness matrix is singular: ``node``, ``branch`` and ``dof`` name an
    unrestrained DOF."""

    node: int | None = None
    branch: int | None = None
    dof: str | None = None


__all__ = [
    "FileError",
    "FileFormatError",
    "FlexjointError",
    "InputError",
    "JointError",
    "MechanismError",
    "ModelError",
]


class MeasurementError(InputError):
    """Measurements that do not fit the model or the estimator (unknown DOF or case,
    missing or non-positive sigma, a V_m that is not positive definite, too few readings)."""


class IdentifiabilityError(FlexjointError):
    """The data cannot determine some parameters or combinations (named in the message)."""


__all__ += ["IdentifiabilityError", "MeasurementError"]


class NumericalError(FlexjointError, ArithmeticError):
    """Finite inputs whose result is not representable: a value that overflows double
    precision (named in the message), or a decomposition that does not converge. flexjoint
    never writes NaN or infinity in its place."""


__all__ += ["NumericalError"]


class SolverError(InputError):
    """Bad sparse-solver settings: an unknown ``ordering`` name (the attribute names it) or a
    thread count that is not a positive integer (the ``threads`` argument or
    ``FLEXJOINT_THREADS``)."""

    ordering: str | None = None


__all__ += ["SolverError"]


class StudyError(InputError):
    """A study spec (docs/studies.md) that cannot be run: an unknown key, a value of the wrong
    type, a task the core refuses for its settings, a results file written for another spec.
    ``where`` names the spec key (``simulate.noise``, ``seeds[2]``, ``output``) or the task."""

    where: str | None = None

    def __init__(self, message: str, where: str | None = None):
        super().__init__(message)
        self.where = where


class MissingDependencyError(FlexjointError, ImportError):
    """An optional dependency a feature needs is not installed (the message says how to install it)."""


__all__ += ["MissingDependencyError", "StudyError"]


class DesignError(InputError):
    """Invalid test-design candidates: an unknown node, a supported DOF, a channel or load case
    listed twice or not in the model (the message names which candidate)."""


__all__ += ["DesignError"]
