"""Sim-to-real gap diagnosis (Rust module ``diagnose``; docs/diagnosis.md): where the fitted
model and the measurements disagree, which unmodelled effect explains it, and how far the gap
shrinks once it is added. :func:`report_html` renders a self-contained page."""

from __future__ import annotations

import datetime
import hashlib
import json
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core
from ._core import Model
from .simulate import Measurements, measurements_in, naming_lines

if TYPE_CHECKING:
    from ._core import DiagnosisReport

__all__ = ["FAMILIES", "OPTIONS", "diagnose", "report_html"]

# The effect families and the tunable options, as the Rust core names them (one source).
FAMILIES: tuple[str, ...] = _core.EFFECT_FAMILIES
OPTIONS: tuple[str, ...] = _core.DIAGNOSE_OPTIONS
DEFAULTS: dict = _core.DIAGNOSE_DEFAULTS


def diagnose(model: Model, measurements: Measurements, *, initial=None, alpha: float | None = None,
             draws: int | None = None, seed: int | None = None, max_steps: int | None = None,
             cluster_threshold: float | None = None, loo: bool | None = None,
             families=None, custom=None, baseline: str = "model", progress=None,
             **options: float) -> DiagnosisReport:
    """Diagnose the gap between ``model`` (nominal, as the user has it) and ``measurements``.

    ``alpha``, ``draws``, ``seed``, ``max_steps``, ``cluster_threshold`` and ``loo``: None is the
    core's default (``flexjoint.DIAGNOSE_DEFAULTS``: 0.05, 2000, 0, 3, 0.9, True).

    Fits the joint parameters, tests every candidate effect of the library (or ``families``) by
    score tests calibrated by ``draws`` Monte Carlo draws, reports clusters of effects the design
    cannot separate, adopts significant effects one at a time (at most ``max_steps``) and reports
    how far the misfit and the leave-one-load-case-out prediction error shrink. The top candidates
    are refitted exactly, on the model with the effect written in; ``report["adapted_model"]`` is
    that model (a :class:`Model`, or None when nothing was adopted) and ``report["refits"]`` lists
    every refit with its status. ``custom`` adds user effects as ``[(name, dh_dd)]`` with one row
    per reading (screened only: they have no model change to refit). ``initial``: as for
    :func:`~flexjoint.identify` (per joint, by joint id, flat, or a factor on the nominal values). ``options`` sets the stages'
    thresholds by name (``flexjoint.DIAGNOSE_OPTIONS``: ``max_refits``, ``refit_top``,
    ``one_sided_locations`` (8: of a compliance family's best-screened locations, the refit
    takes the one with the largest sign-constrained drop), ``cluster_chi2``, ``loo_noise_level``, ``partial_share``, ``ranking_top`` and the refits'
    ``refit_max_iterations``, ``refit_gradient_tol``, ``refit_decrease_tol``, ``refit_fd_step``, and the
    library's sensitivity floor ``min_sensitivity`` (0.1; 0 keeps every candidate, the ones left
    out are counted per family in ``report["left_out"]``), and ``family_statistic_max_columns``
    (100: the whole-family test ``report["families"][i]["family_statistic"]`` is computed for
    families of at most that many stacked columns, otherwise null with the reason in
    ``family_statistic_not_computed``; 0 never computes it), and ``separators`` (1: for each
    pair of the verdict's cluster, the added channel or load case that would separate them,
    ``report["verdict"]["separators"]``; 0 skips it), and ``prior_odds`` (1: where the
    chosen refit's family and another significant one cannot be told apart by this test, the
    one of the larger posterior odds under the library's prior sds is adopted, its Laplace
    evidence in ``report["refits"][i]["log_evidence"]``; 0: the likelihood ratio alone);
    defaults and meaning in
    docs/diagnosis.md); ``families`` names from ``flexjoint.EFFECT_FAMILIES``.

    ``progress``: None (nothing reported), True (a progress bar on stderr when it is a terminal,
    plain lines otherwise; what ``flexjoint diagnose`` shows), or a callable
    ``progress(stage, done, total)`` called as the work proceeds, from the core's worker threads
    (stages ``"baseline fit"``, ``"screening"``, ``"exact refits, step N"`` once per refit,
    ``"held-out folds"`` once per fold); an exception it raises is raised when the diagnosis ends.

    ``baseline="rigid-zone"`` diagnoses against the rigid-zone joint model (docs/joint-models.md):
    the zone lengths and springs of every joint are identified first (:func:`identify_zone`, from
    ``model``'s own zones or 0.25 x each branch member) and the zones are then **held at their
    estimates** while the diagnosis refits the springs; their uncertainty is not propagated into
    the screening (the report's ``notes`` and ``baseline`` say so and list the lengths; the core
    does all of it, Rust ``diagnose::joint_baseline``). ``initial`` is relative to ``model`` as
    given (a factor on its nominal springs), not to the zone fit's springs. The default,
    ``"model"``, uses the joint model written in ``model``. Returns the report dict (its ``notes``
    start with the rigid-zone baseline's, then the measurements' own, such as :func:`read_csv`'s
    fallback to a diagonal V_m)."""
    caller_model = model  # the provenance's: what the caller gave (and fj.report is given)
    from .identify import initial_start

    init = initial_start(model, initial)  # a factor, or per joint / by joint id / flat: read by the core
    rows, V = measurements_in(measurements)
    cust = None if custom is None else [(str(n), np.ascontiguousarray(np.atleast_2d(np.asarray(c, dtype=float).T).T))
                                        for n, c in custom]
    from ._progress import resolve

    report_progress = resolve(progress, "diagnose")
    with naming_lines(measurements):
        # the core fits the rigid-zone baseline, puts the readings' notes in and reports `baseline`
        rep = _core.diagnose(model, rows, V, init, alpha, draws, seed, max_steps,
                              cluster_threshold, loo, None if families is None else list(families), cust,
                              [(str(k), v) for k, v in options.items()] or None,  # each value checked by the core
                              report_progress, baseline, [str(n) for n in getattr(measurements, "notes", [])])
    given = {"alpha": alpha, "draws": draws, "seed": seed, "max_steps": max_steps,
             "cluster_threshold": cluster_threshold, "loo": loo}
    rep["provenance"] = _provenance(caller_model, measurements, {
        **{k: DEFAULTS[k] if v is None else v for k, v in given.items()}, "families": None if families is None else list(families), "custom": len(custom or []),
        "baseline": rep["baseline"]["joint_model"], "initial": "model" if initial is None else "given", **options})
    if rep["adapted_model"] is not None:
        rep["adapted_model"] = Model.from_json(json.dumps(rep["adapted_model"]), f"{model.name} (adapted)")
    return rep


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _provenance(model: Model, measurements: Measurements, options: dict) -> dict:
    """What the report was made from: the model (its name and the SHA-256 of its canonical JSON;
    the CLI and :func:`flexjoint.report` callers may add ``file``), the readings (their file and
    the SHA-256 of its bytes when read by :func:`read_csv`, else of the readings' CSV text), the
    covariance file, flexjoint's version, the options and the date (UTC)."""
    src = getattr(measurements, "source", None)
    digest = getattr(measurements, "sha256", None)
    hash_of = "file bytes"
    if digest is None:
        digest, hash_of = _sha256(_core.write_readings(list(measurements.rows))), "readings CSV text"
    prov = {
        "flexjoint": _core.__version__,
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "model": {"name": model.name, "sha256": _sha256(model.to_json()), "hash_of": "canonical model JSON"},
        "readings": {"file": src, **_given(getattr(measurements, "source_realpath", None)), "sha256": digest,
                     "count": len(measurements.rows), "hash_of": hash_of},
        "options": options,
    }
    cov = getattr(measurements, "covariance_source", None)
    if cov:
        prov["covariance"] = {"file": cov, **_given(getattr(measurements, "covariance_realpath", None)),
                              "sha256": getattr(measurements, "covariance_sha256", None)}
    return prov


def _given(realpath: str | None) -> dict:
    """``{"realpath": ...}``: the file's absolute path with its links resolved as :func:`read_csv`
    found it, beside the path as given (``file``, relative to the working directory of that
    moment): what :func:`flexjoint.report` compares an output path with from any directory.
    Empty where none was recorded."""
    return {"realpath": realpath} if realpath else {}


def report_html(model: Model, report: Mapping[str, Any]) -> str:
    """The report page (same as :func:`flexjoint.report` without a path)."""
    from .report_page import report as page

    return page(model, report)
