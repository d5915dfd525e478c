"""Sim-to-real gap diagnosis (Rust module ``diagnose``; docs/diagnosis.md): where the fitted
model and the measurements disagree, which unmodelled effect explains it, and how far the gap
shrinks once it is added. :func:`report_html` renders a self-contained page."""

from __future__ import annotations

import html
import json
import math

import numpy as np

from . import _core
from ._core import Model
from .simulate import Measurements, measurements_in

__all__ = ["FAMILIES", "OPTIONS", "diagnose", "report_html"]

# The effect families and the tunable options, as the Rust core names them (one source).
FAMILIES: tuple[str, ...] = _core.EFFECT_FAMILIES
OPTIONS: tuple[str, ...] = _core.DIAGNOSE_OPTIONS


def diagnose(model: Model, measurements: Measurements, *, initial=None, alpha: float = 0.05, draws: int = 2000,
             seed: int = 0, max_steps: int = 3, cluster_threshold: float = 0.9, loo: bool = True,
             families=None, custom=None, baseline: str = "model", **options: float) -> dict:
    """Diagnose the gap between ``model`` (nominal, as the user has it) and ``measurements``.

    Fits the joint parameters, tests every candidate effect of the library (or ``families``) by
    score tests calibrated by ``draws`` Monte Carlo draws, reports clusters of effects the design
    cannot separate, adopts significant effects one at a time (at most ``max_steps``) and reports
    how far the misfit and the leave-one-load-case-out prediction error shrink. The top candidates
    are refitted exactly, on the model with the effect written in; ``report["adapted_model"]`` is
    that model (a :class:`Model`, or None when nothing was adopted) and ``report["refits"]`` lists
    every refit with its status. ``custom`` adds user effects as ``[(name, dh_dd)]`` with one row
    per reading (screened only: they have no model change to refit). ``initial``: as for
    :func:`~flexjoint.identify` (per joint, by joint id, or flat). ``options`` sets the stages'
    thresholds by name (``flexjoint.DIAGNOSE_OPTIONS``: ``max_refits``, ``refit_top``,
    ``one_sided_locations`` (8: of a compliance family's best-screened locations, the refit
    takes the one with the largest sign-constrained drop), ``cluster_chi2``, ``loo_noise_level``, ``partial_share``, ``ranking_top`` and the refits'
    ``refit_max_iterations``, ``refit_chi2_tol``, ``refit_step_tol``, ``refit_fd_step``, and the
    library's sensitivity floor ``min_sensitivity`` (0.1; 0 keeps every candidate, the ones left
    out are counted per family in ``report["left_out"]``), and ``family_statistic_max_columns``
    (100: the whole-family test ``report["families"][i]["family_statistic"]`` is computed for
    families of at most that many stacked columns, otherwise null with the reason in
    ``family_statistic_not_computed``; 0 never computes it); defaults and meaning in
    docs/diagnosis.md); ``families`` names from ``flexjoint.EFFECT_FAMILIES``.

    ``baseline="rigid-zone"`` diagnoses against the rigid-zone joint model (docs/joint-models.md):
    the zone lengths and springs of every joint are identified first (:func:`identify_zone`, from
    ``model``'s own zones or 0.25 x each branch member) and the zones are then **held at their
    estimates** while the diagnosis refits the springs; their uncertainty is not propagated into
    the screening (the report's ``notes`` and ``baseline`` say so and list the lengths). The
    default, ``"model"``, uses the joint model written in ``model``. Returns the report dict (its
    ``notes`` start with the measurements' own, such as :func:`read_csv`'s fallback to a diagonal
    V_m)."""
    zone_notes = []
    if baseline == "rigid-zone":
        model, zone_notes, zone_fit = _rigid_zone_baseline(model, measurements)
    elif baseline != "model":
        from .errors import InputError

        raise InputError(f"baseline = {baseline!r}: expected 'model' or 'rigid-zone'")
    init = initial  # per joint, by joint id, or flat (an estimate's values): read by the core
    rows, V = measurements_in(measurements)
    cust = None if custom is None else [(str(n), np.ascontiguousarray(np.atleast_2d(np.asarray(c, dtype=float).T).T))
                                        for n, c in custom]
    text = _core.diagnose(model, rows, V, init, alpha, draws, seed, max_steps,
                          cluster_threshold, loo, None if families is None else list(families), cust,
                          [(str(k), v) for k, v in options.items()] or None)  # each value checked by the core
    rep = json.loads(text)
    rep["notes"] = [*getattr(measurements, "notes", []), *rep["notes"]]
    rep["baseline"] = {"joint_model": baseline}
    if baseline == "rigid-zone":
        rep["baseline"]["zone_fit"] = zone_fit
        rep["notes"] = zone_notes + rep["notes"]
    if rep["adapted_model"] is not None:
        rep["adapted_model"] = Model.from_json(json.dumps(rep["adapted_model"]), f"{model.name} (adapted)")
    return rep


def _rigid_zone_baseline(model: Model, measurements: Measurements):
    """``model`` with its joints' rigid zones and springs identified (zones held from here on),
    the notes saying so, and the zone fit's summary for the report."""
    from .compare import with_joint_model
    from .errors import JointError
    from .identify import identify_zone

    d = json.loads(model.to_json())
    full = [j["id"] for j in d["joints"] if j["model"] == "full"]
    if full:
        raise JointError(f"joint '{full[0]}' is a full joint, which the diagnosis (and its rigid-zone baseline) "
                         "does not take (not built: docs/joint-models.md, \"The full joint\")")
    start = model if all(j.get("zone") for j in d["joints"]) else with_joint_model(model, "rigid-zone")
    fit = identify_zone(start, measurements)
    zones = {n: float(v) for n, v in zip(fit["names"], fit["values"]) if ".zone" in n}
    notes = ["baseline: rigid-zone joint model; zone lengths identified first and held fixed: "
             + ", ".join(f"{n} = {1e3 * v:.1f} mm" for n, v in zones.items())]
    if not fit["converged"]:
        notes.append("baseline: the rigid-zone fit did not meet its convergence test "
                     f"({fit['iterations']} iterations); the zones are its last iterate")
    notes += [f"baseline: {n}" for n in fit["notes"]]
    summary = {"chi2": float(fit["chi2"]), "dof": int(fit["dof"]), "converged": bool(fit["converged"]),
               "zones_m": zones, "at_bound": list(fit["at_bound"])}
    return fit["model"], notes, summary


def _colour(x: float, lo: float, hi: float) -> str:
    t = 0.0 if hi <= lo else min(max((x - lo) / (hi - lo), 0.0), 1.0)
    r, g, b = int(60 + 195 * t), int(90 + 30 * (1 - t)), int(200 * (1 - t) + 30)
    return f"rgb({r},{g},{b})"


def _frame_svg(model: Model, report: dict, width: int = 520, height: int = 380) -> str:
    d = json.loads(model.to_json())
    xyz = {n["id"]: n["xyz"] for n in d["nodes"]}
    c30, s30 = math.cos(math.pi / 6), math.sin(math.pi / 6)
    proj = {k: ((x - y) * c30, z + (x + y) * s30 * 0.5) for k, (x, y, z) in xyz.items()}
    xs, ys = [p[0] for p in proj.values()], [p[1] for p in proj.values()]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1e-9)
    sc = 0.85 * min(width, height) / span

    def pt(k):
        x, y = proj[k]
        return (width / 2 + sc * (x - (max(xs) + min(xs)) / 2), height / 2 - sc * (y - (max(ys) + min(ys)) / 2))

    stat = {int(g["group"].split()[1]): g["mean_square"] for g in report["per_node"]}
    vals = [math.log10(max(v, 1e-3)) for v in stat.values()] or [0.0]
    lo, hi = 0.0, max(max(vals), 1.0)
    out = [(f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'style="background:#fafafa;border:1px solid #ccc">')]
    for e in d["elements"]:
        (x1, y1), (x2, y2) = pt(e["nodes"][0]), pt(e["nodes"][1])
        out.append(f'<line x1="{x1:.1f}" y1="{y1:.1f}" x2="{x2:.1f}" y2="{y2:.1f}" stroke="#888" stroke-width="1.5"/>')
    near = set(report["verdict"].get("localized_near") or [])
    for k in xyz:
        x, y = pt(k)
        if k in stat:
            col = _colour(math.log10(max(stat[k], 1e-3)), lo, hi)
            out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="6" fill="{col}"><title>node {k}: mean w^2 = '
                       f'{stat[k]:.3g}</title></circle>')
        else:
            out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="2.5" fill="#555"/>')
        if k in near:
            out.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="11" fill="none" stroke="#d00" stroke-width="2"/>')
        out.append(f'<text x="{x + 7:.1f}" y="{y - 6:.1f}" font-size="9" fill="#333">{k}</text>')
    out.append("</svg>")
    return "".join(out)


# Under the frame picture, as HTML text (inside the SVG a long caption was clipped at its edge).
FRAME_CAPTION = ("node colour: log10 mean of squared standardized residuals (blue ~ 1, red = large); "
                 "red ring: localized near")


def _residual_svg(report: dict, width: int = 760, height: int = 220) -> str:
    before = [r["standardized"] for r in report["readings"]]
    after = [r["residual_after"] / math.sqrt(max(r["redundancy"], 1e-12)) for r in report["readings"]]
    n = len(before)
    m = max([abs(x) for x in before + after] + [3.0])
    out = [(f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" style="background:#fff;'
           'border:1px solid #ccc">')]
    mid = height / 2
    for k, (series, col) in enumerate(((before, "#c44"), (after, "#36c"))):
        for i, w in enumerate(series):
            x = 10 + (width - 20) * (i + 0.5 * k) / max(n, 1)
            y = mid - (height / 2 - 12) * w / m
            out.append(f'<line x1="{x:.1f}" y1="{mid:.1f}" x2="{x:.1f}" y2="{y:.1f}" stroke="{col}" stroke-width="1"/>')
    for lvl in (-2, 2):
        y = mid - (height / 2 - 12) * lvl / m
        out.append(f'<line x1="0" y1="{y:.1f}" x2="{width}" y2="{y:.1f}" stroke="#999" stroke-dasharray="4 3"/>')
    out.append('<text x="8" y="14" font-size="11">standardized residuals per reading: red before, blue after '
               'adaptation; dashed: +/-2</text></svg>')
    return "".join(out)


def _table(rows: list[dict], cols: list[tuple[str, str]]) -> str:
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        if isinstance(v, list):
            return ", ".join(fmt(x) for x in v)
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(t)}</th>" for _, t in cols)
    body = "".join("<tr>" + "".join(f"<td>{fmt(r.get(k, ''))}</td>" for k, _ in cols) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _family_row(f: dict) -> dict:
    """A ``families`` row for the table: a whole-family test that was not computed says so."""
    if f.get("family_statistic_not_computed"):
        return {**f, "family_statistic": "not computed", "family_rank": "-"}
    return f


def report_html(model: Model, report: dict) -> str:
    """A self-contained HTML page of the report: verdict, the frame coloured by the
    localization statistic, residuals before and after, families, ranking with clusters,
    adaptation steps, effects not testable."""
    v = report["verdict"]
    verdict = html.escape(v["effect"])
    if v.get("cluster") and len(v["cluster"]) > 1:
        verdict += " (one of {" + ", ".join(map(html.escape, v["cluster"])) + "})"
    if v.get("location"):
        verdict += f" at {html.escape(v['location'])}"
    if v["effect"] == "unidentified":
        verdict = "detected, not identified, localized near node(s) " + ", ".join(map(str, v["localized_near"]))
    elif v.get("status") == "partly_explained":
        verdict = f"partly explained ({100 * (v['share'] or 0):.0f}% of the excess misfit) by " + verdict
    sh = report["shrinkage"]
    parts = [
        ("<!doctype html><html><head><meta charset='utf-8'><title>flexjoint diagnosis</title><style>"
        "body{font-family:sans-serif;margin:24px;max-width:1100px}table{border-collapse:collapse;margin:8px 0}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:12px}th{background:#eee}</style></head><body>"),
        f"<h1>flexjoint diagnosis: {html.escape(model.name)}</h1>",
        (f"<p><b>Gap detected:</b> {report['gap_detected']} &mdash; chi2 = {report['chi2']:.2f} on {report['dof']} dof, "
        f"p = {report['p_value']:.3g}; screening p (Monte Carlo calibrated, {report['monte_carlo_draws']} draws) = "
        f"{report['screening_p_value']:.3g}; alpha = {report['alpha']}.</p>"),
        f"<p><b>Verdict:</b> {verdict}</p>",
        (f"<p><b>Shrinkage:</b> chi2 {sh['chi2_initial']:.2f} &rarr; {sh['chi2_final']:.2f} on {sh['dof_final']} dof "
        f"(p = {sh['p_value_final']:.3g}, accepted: {sh['accepted']}); share of excess misfit explained: "
        + ("n/a" if sh["share_of_excess_explained"] is None else f"{100 * sh['share_of_excess_explained']:.1f}%")
        + ".</p>"),
        "<h2>Where: the frame coloured by the localization statistic</h2>",
        (f"<figure style='margin:0'>{_frame_svg(model, report)}<figcaption style='font-size:12px'>"
         f"{html.escape(FRAME_CAPTION)}</figcaption></figure>"),
        "<h2>Residuals before and after</h2>", _residual_svg(report),
        "<h2>Adaptation steps</h2>",
        _table([{**s, "loo_before": (s["loo_before"] or {}).get("predictive"),
                 "loo_after": (s["loo_after"] or {}).get("predictive")} for s in sh["steps"]],
               [("effect", "effect"), ("location", "location"), ("chi2_before", "chi2 before"),
                ("chi2_after", "chi2 after"), ("score_statistic", "score T"),
                ("share_of_excess_explained", "share explained"), ("loo_before", "LOO before (predictive rms)"),
                ("loo_after", "LOO after"), ("fitted_size", "fitted size")]),
        "<h2>Families</h2>",
        _table([_family_row(f) for f in report["families"]],
               [("effect", "family"), ("p_value", "calibrated p"), ("best_location", "best location"),
                ("testable", "testable locations"), ("family_statistic", "family T"), ("family_rank", "rank")]),
        "<h2>Ranking</h2>",
        _table(report["ranking"], [("effect", "effect"), ("location", "location"), ("statistic", "T"), ("rank", "dof"),
                                   ("p_value", "calibrated p"), ("bic_change", "BIC change"),
                                   ("log_bayes_factor", "ln Bayes factor"), ("size", "expected size"),
                                   ("unabsorbed_share_min", "unabsorbed share (min)"), ("cluster", "cluster")]),
        "<h2>Not testable with this design</h2>",
        _table(report["not_testable"], [("effect", "effect"), ("location", "location"), ("reason", "reason")]),
        f"<h2>Left out: invisible to the sensors (min_sensitivity = {report.get('min_sensitivity', 0)})</h2>",
        _table(report.get("left_out", []), [("effect", "effect"), ("count", "candidates"),
                                            ("largest_sensitivity", "largest sensitivity"), ("reason", "reason")]),
        "</body></html>",
    ]
    return "\n".join(parts)
