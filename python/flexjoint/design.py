"""Test design (Rust module ``design``; docs/design.md): where to put the gauges and
inclinometers, and which load cases to run, so that a static test identifies the joint springs.
Thin: the request goes to the core as JSON, the plan comes back as a dict."""

from __future__ import annotations

import json

from . import _core
from ._core import Model

__all__ = ["DEFAULTS", "design", "design_effects", "design_information", "designed_model"]

#: The design's defaults, stated once in the core (Rust ``design::Request::default``): the
#: signatures below and ``flexjoint design --help`` show these.
DEFAULTS: dict = _core.DESIGN_DEFAULTS
_D = DEFAULTS


def _labels(channels) -> list[dict]:
    """(node, branch, dof) tuples or dicts -> the core's label objects."""
    out = []
    for c in channels:
        if isinstance(c, dict):
            out.append(c)
        else:
            node, branch, dof = c
            out.append({"node": node, "dof": dof} if branch is None else {"node": node, "branch": branch, "dof": dof})
    return out


def _request(sensors, inclinometers, cases, *, goal=_D["goal"], criterion=_D["criterion"], candidates=None,
             noise=_D["noise"], floor=_D["floor"], target=_D["target"], compare=None,
             search_budget=_D["search_budget"], alpha=_D["alpha"]) -> str:
    cand = {}
    if candidates is not None:
        for key in ("channels", "fixed"):
            if candidates.get(key) is not None:
                cand[key] = _labels(candidates[key])
        if candidates.get("cases") is not None:
            cand["cases"] = list(candidates["cases"])
    if floor is not None and not isinstance(floor, (tuple, list)):
        floor = (floor, floor)
    req = {"candidates": cand, "budget": {"gauges": sensors, "inclinometers": inclinometers, "cases": cases},
           "goal": goal, "alpha": alpha, "criterion": criterion, "target": target, "search_budget": search_budget,
           "noise": {"relative": noise, "floor": None if floor is None else list(floor)}}
    if compare is not None:
        req["compare"] = {"channels": _labels(compare["channels"]), "cases": list(compare["cases"])}
    return json.dumps(req)


def design(model: Model, sensors: int = _D["sensors"], inclinometers: int = _D["inclinometers"],
           cases: int = _D["cases"], *, goal: str = _D["goal"], criterion: str = _D["criterion"],
           candidates: dict | None = None, noise: float = _D["noise"], floor=_D["floor"],
           target: float = _D["target"], compare: dict | None = None, search_budget: bool = _D["search_budget"],
           alpha: float = _D["alpha"], progress=None) -> dict:
    """The test design for a budget of ``sensors`` gauges (translations), ``inclinometers``
    (rotations) and ``cases`` load cases, chosen from ``candidates`` (a dict with optional
    ``channels``, ``cases``, ``fixed``; default: every unsupported node translation, every joint
    branch rotation, the model's load cases). ``criterion``: "D" (ln det of the Fisher
    information of ln k), "A" or "E". Noise as :func:`~flexjoint.simulate` draws it: sigma =
    max(``noise`` x |nominal reading|, ``floor``), ``floor`` = (translations m, rotations rad).
    ``compare``: a layout ``{"channels": [...], "cases": [...]}`` evaluated beside the design.
    Returns the plan (docs/design.md): ``channels``, ``cases``, ``figures`` (predicted ``std``
    per spring in ln k, ``worst_std``, ``log_det``, ``poorly_determined``), ``target_met``,
    ``smallest_budget``. The defaults are the core's (:data:`DEFAULTS`, ``flexjoint.DESIGN_DEFAULTS``;
    Rust ``design::Request::default``), shown by the signature.

    ``goal``: "identify" (the criterion on the joint parameters), "discriminate" (the layout under
    which the diagnosis' effect families are told apart best: the smallest pairwise separation,
    with the joints refitted, maximized; docs/design.md) or "both" (the compound of the two).
    With those, ``figures["discrimination"]`` holds each family's representative, the
    noncentrality matrix, the worst pair, the pairs this layout leaves below the level ``alpha``
    and the pairs no layout of the candidates separates, with the reason.

    ``progress``: None (nothing reported), True (a progress bar on stderr when it is a terminal,
    plain lines otherwise; what ``flexjoint design`` shows), or a callable
    ``progress(stage, done, total)``: stages ``"candidate rows"`` (0 then 1 of 1), ``"greedy and
    exchange passes"`` (the greedy cases, the greedy channels, their exchange, then each
    alternation of cases and channels, of at most 53: all done when it settles), with goal
    "discriminate" or "both" ``"effect columns"`` and ``"discrimination exchange passes"`` (of at
    most 50), and, when the budget misses the target, ``"smallest budget search"`` (the layouts
    tried, of at most 21); an exception it raises is raised when the design ends."""
    from ._progress import resolve

    report_progress = resolve(progress, "design")
    req = _request(sensors, inclinometers, cases, goal=goal, criterion=criterion, candidates=candidates, noise=noise,
                   floor=floor, target=target, compare=compare, search_budget=search_budget, alpha=alpha)
    return _core.design(model, req, report_progress)


def design_information(model: Model, *, candidates: dict | None = None, noise: float = _D["noise"],
                       floor=_D["floor"]) -> dict:
    """The candidates' whitened sensitivity rows a = d(reading)/d(ln k) / sigma at the nominal model:
    ``rows`` (cases x channels x parameters), ``sigma`` and ``response`` (cases x channels),
    ``names``, ``channels``, ``cases``. The Fisher information of a layout is the sum of a a^T over
    its (channel, case) pairs."""
    return _core.design_information(model, _request(0, 0, 1, candidates=candidates, noise=noise, floor=floor))


def design_effects(model: Model, *, candidates: dict | None = None, noise: float = _D["noise"],
                   floor=_D["floor"]) -> dict:
    """The discrimination's effect columns at the nominal model: for each family of the
    diagnosis' library its candidate nearest a joint (``families``, ``locations``, ``q``
    parameters each) and ``columns`` (cases x channels x sum q), the whitened sensitivity of a
    one-prior-sd effect, in the order of :func:`design_information`'s rows."""
    return _core.design_effects(model, _request(0, 0, 1, candidates=candidates, noise=noise, floor=floor))


def designed_model(model: Model, plan: dict) -> Model:
    """``model`` with the plan's load cases only and a sensor set ``design`` of its channels:
    ``simulate(m, "design", noise=..., floor=..., reference=False)`` runs the designed test."""
    return _core.designed_model(model, json.dumps(plan))
