"""Weighted least-squares identification (paper section IV; Rust module ``identify``):
fixed-point iteration (Eqs. 6-10), Gauss-Newton with analytic sensitivities (Eq. 11),
covariance of the estimates (Eq. 10)."""

from __future__ import annotations

import json
import numbers
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core
from ._core import Model
from .errors import InputError
from .simulate import Measurements, measurements_in, naming_lines
from .solver import with_solver

if TYPE_CHECKING:
    from ._core import IdentifyResult, ResultDocument

__all__ = ["DEFAULTS", "deterministic", "has_zone", "identify", "identify_zone", "result_json"]

#: The estimator's defaults, stated once in the core (Rust ``identify::Options::default``); an
#: option of :func:`identify` left None takes its value from here.
DEFAULTS: dict = _core.IDENTIFY_DEFAULTS


def identify(model: Model, measurements: Measurements, *, initial=None, schedule: str | None = None,
             fixed_point_steps: int | None = None, max_iterations: int | None = None,
             step_tol: float | None = None, damped: bool | None = None, ordering: str | None = None, threads: int | None = None,
             offsets: bool = False, kt: bool = False, prior: dict | None = None,
             restarts: int | None = None, refuse_undetermined: bool | None = None,
             progress=None) -> IdentifyResult:
    """Estimate the joint parameters from ``measurements``.

    ``initial`` is the start: one array per joint, a mapping ``{joint id: array}`` (other joints
    at their nominal values), one flat array in the order of ``names`` (so
    ``initial=res["values"]`` restarts from an estimate), or a positive number, a factor on the
    nominal parameters (as the CLI's ``--initial`` and the studies take it); the model's nominal
    parameters when omitted. ``schedule`` is ``"combined"`` (``fixed_point_steps`` fixed-point steps, then Newton),
    ``"newton"`` or ``"fixed-point"``. An option left None is the core's default
    (:data:`DEFAULTS`, ``flexjoint.IDENTIFY_DEFAULTS``, Rust ``identify::Options::default``:
    the combined schedule, 3 fixed-point steps, ``step_tol`` 1e-9, damped, 2 restarts). The combined and Newton schedules finish with the bounded
    trust-region driver (Rust ``identify::fit``: Levenberg-Marquardt in ln k, each spring boxed
    within a factor 1e6 of its nominal value, gain-ratio acceptance), restarted up to
    ``restarts`` times (default 2: once with the springs that ended at a bound or beyond a factor
    20 of nominal put back at their nominal value, then ± along the weakest directions whose std of
    ln k exceeds 1), the lowest end kept; ``converged``
    is true only where first-order optimality is certified (``stop_reason`` ``"first-order"``: the
    scaled projected gradient ``optimality``, max_j |A_j' r| / (max(|A_j|, 1) max(|r|, 1)) over the free
    columns A_j of the whitened Jacobian in ln k, is at most 1e-6, and the undamped Gauss-Newton step predicts a
    decrease of chi2 of at most 1e-10 max(1, chi2)); else ``"max-iterations"`` or ``"stalled"``
    with a note. ``damped=False`` runs Eq. 11 as the paper writes it (every full
    Gauss-Newton step) and ``"fixed-point"`` the fixed point alone, both without the driver
    (``stop_reason`` None).

    ``prior={"factor": F}``: a log-normal prior on each uncoupled spring around the model's
    nominal value, std of ln k = ln F (F > 1): the maximum a-posteriori estimate, with the
    posterior covariance in ``std`` and ``covariance``; ``chi2`` stays the readings' part.
    ``prior={"factor": F, "factors": {"J1": F1, "J2.kx12": F2}}``: per joint (every spring of
    joint ``J1``) or per spring (``J2.kx12``, which wins over its joint's) their own factor, the
    others F (Rust ``identify::fit::Prior``; a key naming no identified uncoupled joint or spring
    is an :class:`InputError`).

    Returns the estimators' one result (Rust ``identify::Fit``, the same keys from
    :func:`identify_zone`): ``estimator`` (``"weighted-least-squares"``), names, values, std,
    covariance, correlation, whitened residuals, chi2 and its dof (the
    readings less the parameters the fit determines: the rank of the free columns), iterations,
    convergence, condition (None where the information matrix is singular), history and notes
    (the measurements' own notes first, such as :func:`read_csv`'s fallback to a diagonal V_m);
    ``at_bound``: the parameters held at their bound by the driver (not determined by this test:
    chi2 keeps falling towards a hinge or a rigid joint); ``not_determined``: the parameters in a
    combination the readings do not see at all (eigenvalue ratio at most 1e-13, named in
    ``notes``). The std of both is withheld by the core: None in ``std`` and in their rows and
    columns of ``covariance`` and ``correlation``, which are lists (null in RESULT.json,
    :func:`result_json`; ``np.asarray(r["std"], dtype=float)`` reads a withheld one as NaN);
    ``stop_reason``, ``optimality``, ``restarts`` (above);
    ``poorly_determined``: the parameters in a direction of the information matrix whose std
    exceeds half the parameter scales (Rust ``identify::covariance::POORLY_DETERMINED``; named in
    ``notes``): honest, large error bars, whatever ``converged`` says.

    A model whose joints carry a rigid ``zone`` (the rigid-zone joint model) is identified by
    :func:`identify_zone` (springs and zone lengths together; it starts from the model's own
    values, so ``initial``, ``schedule``, ``fixed_point_steps``, ``step_tol``, ``damped`` and
    ``restarts`` do not apply and are an :class:`InputError` if given), and so is any model when
    ``offsets`` (a full
    offset vector per branch instead of a zone length) or ``kt`` (translational springs at the
    branch ends) is asked for: the extensions of the rigid-zone model (docs/joint-models.md).

    A model with a ``full`` joint (``with_joint_model(model, "full")``) is identified in the
    joint's compliance, kept positive definite (Rust ``identify::compliance``; the fixed point
    does not apply); the values, std and covariance are still of the stiffness entries, and
    ``compliance`` holds the compliance entries C_f = K_f^-1 (``J.c..``, every other parameter
    as itself) with their covariance: the honest uncertainties of a full joint (the stiffness
    std is their first-order map, conservative by orders of magnitude where a direction of the
    region is nearly rigid).

    ``refuse_undetermined``: None or True (the default) refuses a design whose information
    matrix is numerically singular (:class:`IdentifiabilityError`, naming the combination).
    False fits what the readings determine and reports the rest: with the trust-region driver
    (the combined or Newton schedule, damped) or a full joint, the directions the readings do
    not see (eigenvalue ratio at most 1e-13) are named in ``notes``, chi2's ``dof`` count the
    others only, and the parameters they touch are in ``not_determined`` with their std withheld:
    an uncoupled spring with a component above 0.2 in one of them (the diagnosis' rule, whose
    baseline always fits this way), and with a full joint all its stiffness entries and every
    compliance entry with a projection of at least 1e-6 on them (Rust
    ``identify::covariance::NULL_PROJECTION``; its ``compliance["std"]`` is None). With generic
    load cases no single compliance entry of an undetermined full joint is determined (only C_f w
    for the cases' wrenches w), so all of them are withheld: the fit gives chi2 on honest dof and
    the estimate, not entry-wise error bars. Without a full joint the paper's iterations
    (``"fixed-point"``, ``damped=False``) refuse as before (a full joint's fit ignores the
    schedule), and so does :func:`identify_zone` (with a zone, ``offsets`` or ``kt`` the option is
    an :class:`InputError` from the core, Rust ``identify::zone``, as a prior is).

    ``max_iterations``: None is the estimator's own default (100 for the paper's estimator, 300
    with a full joint, Rust ``identify::compliance::MAX_ITERATIONS``, 1000 for
    :func:`identify_zone`, Rust ``identify::zone::MAX_ITERATIONS``).

    ``ordering`` and ``threads``: the sparse factorization of the condensation
    (:mod:`flexjoint.solver`).

    ``progress``: None (nothing reported), True (a progress bar on stderr when it is a terminal,
    plain lines otherwise; what ``flexjoint identify`` shows), or a callable
    ``progress(stage, done, total)``: the trust-region driver's first run (stage
    ``"trust-region driver"``, 0 then 1 of 1) and its restarts (``"restarts"``, done of the
    restart points found, when there are any); an exception it raises is raised when the fit
    ends. :func:`identify_zone` reports its own stage (see there); the full joint's compliance
    estimator reports ``"full-joint fit iterations"`` (Rust ``identify::compliance::PROGRESS_STAGE``):
    the driver's iterations done of ``max_iterations`` at the start, every 10 iterations and as all
    done when the fit ends, converged or not. The paper's iterations (``damped=False``,
    ``"fixed-point"``) report nothing."""
    from ._progress import resolve

    report_progress = resolve(progress, "identify")
    model = with_solver(model, ordering, threads)
    if has_zone(model) or offsets or kt:
        # identify_zone starts from the model's values by its own schedule and runs no restarts:
        # an option it would drop is refused by name (a prior and refuse_undetermined=False go
        # to the core, which refuses them)
        given = [name for name, v in (("initial", initial), ("schedule", schedule), ("fixed_point_steps",
                                      fixed_point_steps), ("step_tol", step_tol), ("damped", damped),
                                      ("restarts", restarts)) if v is not None]
        if given:
            raise InputError(f"{', '.join(given)}: the rigid-zone estimator (identify_zone, for a model with a zone, "
                             f"offsets or kt) starts from the model's own values and takes none of these options "
                             f"(write the start into the model: with_joint_model(..., parameters=, zone=))")
        return _identify_zone(model, measurements, max_iterations, offsets, kt, _prior(prior),
                              refuse_undetermined, progress)
    init = initial_start(model, initial)  # a factor, or per joint / by joint id / flat: read by the core
    rows, V = measurements_in(measurements)
    with naming_lines(measurements):
        return _core.identify(model, rows, V, init, schedule, fixed_point_steps, max_iterations, step_tol, damped,
                              _prior(prior), restarts, refuse_undetermined, report_progress,
                              _notes(measurements))


def _notes(measurements) -> list[str]:
    """The readings' own notes (such as :func:`read_csv`'s fallback to a diagonal V_m), which the
    core puts first in the result's notes."""
    return [str(n) for n in getattr(measurements, "notes", [])]


def initial_start(model: Model, initial):
    """``initial`` as the core reads it: a real number is a factor on the nominal parameters
    (positive and finite, else an :class:`InputError`); anything else is passed on."""
    import math
    import numbers

    if isinstance(initial, numbers.Real) and not isinstance(initial, bool):
        f = float(initial)
        if not (math.isfinite(f) and f > 0):
            raise InputError(f"initial = {initial!r}: a factor on the nominal parameters must be positive and finite")
        return [f * np.asarray(k, dtype=float) for k in model.nominal_parameters()]
    return initial


def _prior(prior) -> tuple[float, list[tuple[str, float]]] | None:
    """``prior={"factor": F[, "factors": {key: F_key}]}`` as the core's (F, [(key, F_key)])
    (None: no prior); the factors' range and the keys are checked by the core."""
    if prior is None:
        return None
    if not isinstance(prior, dict) or "factor" not in prior or not set(prior) <= {"factor", "factors"}:
        raise InputError(f"prior must be a dict {{'factor': F}} or {{'factor': F, 'factors': {{joint or spring: F}}}}, "
                         f"got {prior!r}")

    def number(v, what):
        # A bool or a string is not a factor (float() would read True as 1 and "2" as 2).
        if isinstance(v, (bool, str)) or not isinstance(v, numbers.Real):
            raise InputError(f"{what} must be a number, got {type(v).__name__} {v!r}")
        return float(v)

    own = prior.get("factors", {})
    if not isinstance(own, dict) or not all(isinstance(k, str) for k in own):
        raise InputError(f"prior factors must be a dict {{joint id or spring name: F}}, got {own!r}")
    return (number(prior["factor"], "prior factor"),
            [(k, number(v, f"prior factor of '{k}'")) for k, v in own.items()])


def has_zone(model: Model) -> bool:
    """Whether any joint of ``model`` has a rigid zone to identify (``zone`` given, not known)."""
    return any(j.get("zone") and not j.get("known") for j in json.loads(model.to_json())["joints"])


def identify_zone(model: Model, measurements: Measurements, *, max_iterations: int | None = None,
                  offsets: bool = False, kt: bool = False, progress=None) -> IdentifyResult:
    """The rigid-zone joint model (docs/joint-models.md; Rust ``identify::zone``): the springs and,
    per branch, the rigid-zone length (``<joint>.zone<branch>``, m) identified together by
    Levenberg-Marquardt with analytic sensitivities, from the model's values (zone lengths bounded
    to [0, 0.85 L]: a length held on its bound is listed in ``at_bound``). ``offsets=True``: a full
    offset vector per branch instead (``<joint>.offset<branch>x|y|z``, m, global axes; a joint's
    ``zone`` is the start, l u, and a joint's ``offsets`` are identified); ``kt=True``: translational
    springs between the joint centre and each branch end too (``<joint>.kt<branch>x|y|z``, N/m,
    identified in ln kt; from the model's ``kt``, else EA/L of the branch member). Uncoupled rotational springs are
    bounded to [1e-4, 1e4] x the largest E I / L of the joint's branch members (a spring on a bound
    is in ``at_bound``). A coupled matrix is fitted in its compliance's Cholesky factor. The fit runs
    on the estimator's one driver (``identify::fit``); ``converged``: its certificate holds
    (projected gradient and predicted decrease below tolerance) or it stalled at the round-off
    floor (no step lowers chi2 and the Gauss-Newton step predicts at most 1e-9 of it), the notes
    say which, or why not (docs/joint-models.md). ``max_iterations``: None is Rust
    ``identify::zone::MAX_ITERATIONS`` (1000: the shell joints' fits need 11-320). Returns the
    same result as :func:`identify` (one core type, Rust ``identify::Fit``; ``estimator``
    ``"rigid-zone"``): std None where Eq. 10 does not apply (a parameter at its bound, every one
    named in ``at_bound``), None in its row and column of covariance and correlation; notes (those
    of the springs-alone start that carry over say so; every note on a bound or a withheld std is
    about this estimate); ``poorly_determined`` (names in a direction whose std exceeds half the
    parameter scales, the plain estimate's criterion; zone lengths scaled by themselves);
    ``stop_reason`` and ``optimality`` of the driver; no ``history`` (empty) and no restarts; and
    ``model``: the model with the estimates written in.

    ``progress``: as in :func:`identify`; the stage is ``"rigid-zone fit iterations"`` (Rust
    ``identify::zone::PROGRESS_STAGE``): the driver's iterations done of ``max_iterations``, at the
    start, every 100 iterations and as all done when the fit ends, converged or not."""
    return _identify_zone(model, measurements, max_iterations, offsets, kt, None, None, progress)


def _identify_zone(model: Model, measurements: Measurements, max_iterations, offsets: bool, kt: bool,
                   prior: tuple[float, list[tuple[str, float]]] | None, refuse_undetermined: bool | None,
                   progress) -> IdentifyResult:
    """:func:`identify_zone`, with the options of :func:`identify` it does not take passed on to
    the core (Rust ``identify::zone::identify_zone_on`` refuses a prior and
    ``refuse_undetermined=False`` by name)."""
    from ._progress import resolve

    report_progress = resolve(progress, "identify_zone")
    rows, V = measurements_in(measurements)
    with naming_lines(measurements):
        return _core.identify_zone(model, rows, V, max_iterations, offsets, kt, prior, refuse_undetermined,
                                   report_progress, _notes(measurements))


def deterministic(model: Model, measurements: Measurements, *, initial=None, max_iterations: int | None = None,
                  ordering: str | None = None, threads: int | None = None) -> dict:
    """The deterministic approach (section VI-A): as many readings as parameters, chosen as the
    most independent sensitivity rows at ``initial`` (QR with column pivoting), solved as a
    square system (``initial`` in any of :func:`identify`'s shapes). Returns values, the indices of
    the readings used, iterations, convergence. ``ordering``, ``threads``: as in :func:`identify`.
    ``max_iterations``: None is the core's default (Rust ``identify::default_max_iterations``:
    100, or 300 for a model with a full joint)."""
    model = with_solver(model, ordering, threads)
    init = initial_start(model, initial)  # a factor, or per joint / by joint id / flat: read by the core
    rows, V = measurements_in(measurements)
    with naming_lines(measurements):
        return _core.deterministic(model, rows, V, init, max_iterations)


def joint_model_label(joint: dict) -> str:
    """The joint model of one ``joints`` entry of a RESULT.json, as ``--joint-model`` names it:
    its ``model`` (``uncoupled``, ``coupled``, ``full``), or ``rigid-zone`` /
    ``rigid-zone-coupled`` when the result holds zone lengths (the springs' or matrix's model is
    still ``model``)."""
    base = joint["model"]
    if any(k.startswith("zone") for k in joint.get("parameters", {})):
        return "rigid-zone" if base == "uncoupled" else f"rigid-zone-{base}"
    return base


def result_json(model: Model, result: Mapping[str, Any]) -> ResultDocument:
    """The RESULT.json document of ``flexjoint identify`` (``result``: the dict :func:`identify` or
    :func:`identify_zone` returned for ``model``), built by the core (Rust
    ``identify::Fit::document``): each joint's parameters by name with value and std, a withheld
    std (``at_bound``, ``not_determined``) as null and flagged, the covariance and correlation
    with null in a withheld parameter's row and column. A ``result`` that is not such a dict (a
    missing key, parts of different lengths, a std withheld (None) of a parameter listed neither
    in ``at_bound`` nor in ``not_determined``, a parameter of a joint ``model`` does not have, a
    NaN or an infinity anywhere in it) is an :class:`InputError` or :class:`JointError` naming
    what."""
    return json.loads(_core.result_json(model, result))
