"""The diagnosis report page (docs/diagnosis.md, "The report page"): one self-contained HTML
file a test engineer hands to a colleague. Every number on it comes from the diagnosis report
the Rust core returns (its ``view`` holds the localization statistic per member, the adopted
effects' places and the deflected shapes); this module only lays them out, and the 3-D view is
the small hand-written canvas drawing in ``report_view.js``, inlined."""

from __future__ import annotations

import html
import json
import os
from collections.abc import Mapping
from importlib import resources
from typing import Any

from ._core import Model

__all__ = ["report", "verdict_sentence"]

_FAMILY_WORDS = {
    "joint_coupling": "joint coupling",
    "joint_translational_flexibility": "joint translational flexibility",
    "joint_offset": "joint offset",
    "support_flexibility": "support flexibility",
    "member_stiffness_error": "member stiffness error",
    "shear_deformation": "shear deformation",
    "load_scale": "load scale error",
    "load_error": "load error",
    "sensor_gain": "sensor gain error",
    "sensor_bias": "sensor bias",
    "second_flexible_joint": "second flexible joint",
    "joint_region": "joint region",
    "custom": "user effect",
}

_STATUS_WORDS = {
    "none": "no gap",
    "identified": "identified",
    "partly_explained": "partly explained",
    "unidentified": "detected, not identified",
}


def _words(family: str) -> str:
    return _FAMILY_WORDS.get(family, family.replace("_", " "))


def _num(x: Any, digits: int = 4) -> str:
    """A number at a readable precision (None: "n/a")."""
    if x is None:
        return "n/a"
    if isinstance(x, (bool, int)):
        return str(x)
    x = float(x)
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e5:
        return f"{x:.{digits}g}"
    return f"{x:.{digits - 1}e}"


def _pct(share: Any) -> str:
    return "n/a" if share is None else f"{100 * share:.1f} %"


def verdict_sentence(report: dict) -> str:
    """The verdict in words, as the answer box states it (plain text)."""
    v = report["verdict"]
    sh = report["shrinkage"]
    if v["status"] == "none":
        return "no gap: the model fits the readings at the noise level"
    if v["status"] == "unidentified":
        near = ", ".join(map(str, v["localized_near"])) or "n/a"
        what = f"detected, not identified by the library; localized near node(s) {near}"
        if sh["steps"]:
            what += f"; the best effect tried explains {_pct(sh['share_of_excess_explained'])} of the excess misfit"
        return what
    where = f" at {v['location']}" if v.get("location") else ""
    variant = f" ({v['variant']})" if v.get("variant") else ""
    cl = [c for c in v.get("cluster") or [] if c != v["effect"]]
    if cl:
        names = " or ".join([_words(v["effect"]), *map(_words, cl)])
        head = f"{names}: this test cannot tell them apart; {_words(v['effect'])}{where}{variant} fits best"
    else:
        head = f"{_words(v['effect'])}{where}{variant}"
    return f"{head} \u2014 {_STATUS_WORDS[v['status']]}; explains {_pct(v.get('share'))} of the excess misfit"


def _cluster_lines(report: dict) -> list[str]:
    """Why each other family is in the verdict's cluster, and where the readings of the two
    differ most (the first-order signatures' separating load cases and sensors of the ranking)."""
    v = report["verdict"]
    reasons = v.get("cluster_reasons") or []
    if not reasons:
        return []
    entry = next((r for r in report.get("ranking", []) if r["effect"] == v["effect"]), None)
    seps = {m["effect"]: m for m in (entry or {}).get("cluster_members", [])}
    # Where the design module finds no measurement that separates a pair, the first-order
    # signatures' "differ most at" would read as advice that cannot work: left out for it.
    inseparable = {f for x in v.get("separators") or [] if not x["separable"] for f in x["families"]}
    items = []
    for why in reasons:
        fam = why.split(":", 1)[0]
        m = seps.get(fam)
        sep = ""
        if m and fam not in inseparable and (m.get("separating_sensors") or m.get("separating_cases")):
            sep = (f" To separate them, their readings differ most at {', '.join(m.get('separating_sensors') or [])}"
                   f" in load case(s) {', '.join(m.get('separating_cases') or [])}.")
        items.append(f"<li>{html.escape(why + '.' + sep)}</li>")
    items += [f'<li class="separator">{html.escape(_separator_words(x))}</li>' for x in v.get("separators") or []]
    return ['<ul class="cluster" id="fj-cluster">' + "".join(items) + "</ul>"]


def _separator_words(x: dict) -> str:
    """What would tell the adopted family from another of its cluster (the core's
    ``verdict.separators``, src/diagnose/separate.rs), in words."""
    a, b = (_words(f) for f in x["families"])
    now, thr = x["now"], x["threshold"]
    if not x["separable"]:
        why = x.get("reason") or "with the joints refitted their readings move alike"
        return (f"No added gauge, inclinometer or load case of the model tells {a} from {b} apart "
                f"(separation {now:.3g} now, separable from {thr:.2f}): {why}.")
    if now >= thr:
        return f"This test already separates {a} from {b} (separation {now:.3g}, from {thr:.2f})."
    adds = []
    if x.get("channel") is not None:
        adds.append(f"reading {x['channel']} in every load case of the test (separation {x['with_channel']:.3g})")
    if x.get("case") is not None:
        adds.append(f"running load case {x['case']} (separation {x['with_case']:.3g})")
    if not adds:
        return f"To tell {a} from {b}: this test separates them at {now:.3g} (from {thr:.2f})."
    return (f"To tell {a} from {b} (separation {now:.3g} now, separable from {thr:.2f}), add "
            + " or ".join(adds) + ".")


def _table(head: list[str], rows: list[list[str]], cls: str = "", ident: str = "") -> str:
    """An HTML table of already formatted (and escaped) cells."""
    h = "".join(f"<th>{c}</th>" for c in head)
    b = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    attrs = (f' class="{cls}"' if cls else "") + (f' id="{ident}"' if ident else "")
    return f"<table{attrs}><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>"


def _flags(flags: list[str] | None) -> str:
    return ", ".join(f.replace("_", " ") for f in flags or []) or ""


def _joint_table(report: dict) -> str:
    before, after = report["joint_parameters"], report["joint_parameters_after"]
    fb, fa = report.get("joint_flags", {}), report.get("joint_flags_after", {})
    adapted = bool(report["shrinkage"]["steps"])
    names = list(before) + [n for n in after if n not in before]
    rows = []
    for n in names:
        r = [html.escape(n)]
        for tab, fl, show in ((before, fb, True), (after, fa, adapted)):
            if not show:
                continue
            if n in tab:
                val, sd = tab[n]
                r += [_num(val), _num(sd, 2) if sd is not None else "n/a (withheld)", html.escape(_flags(fl.get(n)))]
            else:
                r += ["&mdash;", "", "not in this model"]
        rows.append(r)
    head = ["parameter", "value", "std", "flags"]
    if adapted:
        head = ["parameter", "before: value", "std", "flags", "after adaptation: value", "std", "flags"]
    note = ("" if adapted else "<p class='small'>Nothing was adopted: the estimate of the model as given.</p>")
    return _table(head, rows, "joints", "fj-joints") + note


def _effect_tables(report: dict) -> str:
    out = []
    for i, s in enumerate(report["shrinkage"]["steps"]):
        rows = [[html.escape(f["name"]), _num(f["value"]), _num(f["std"], 2), html.escape(f.get("unit") or "")]
                for f in s["fitted"]]
        variant = f" ({html.escape(s['variant'])})" if s.get("variant") else ""
        out.append(f"<h3>Step {i + 1}: {html.escape(_words(s['effect']))} at {html.escape(s['location'])}{variant}</h3>"
                   f"<p>\u03c7\u00b2 {_num(s['chi2_before'])} \u2192 {_num(s['chi2_after'])} "
                   f"(likelihood-ratio p = {_num(s['lr_p_value'], 3)}; explains "
                   f"{_pct(s['share_of_excess_explained'])} of the excess misfit)</p>"
                   + _table(["parameter", "value", "std", "unit"], rows, "effect"))
    return "".join(out)


def _sensor_name(r: dict) -> str:
    b = "" if r["branch"] is None else f" branch {r['branch']}"
    return f"node {r['node']}{b} {r['dof']}"


def _residual_svg(report: dict, width: int = 1000, height: int = 240) -> str:
    """Whitened residuals of every reading before (upper bar) and after adaptation, on one scale;
    each bar names its reading (pointer and tooltip)."""
    rd = report["readings"]
    adapted = bool(report["shrinkage"]["steps"])
    series = [("before", "#d0501b", [r["residual"] for r in rd])]
    if adapted:
        series.append(("after", "#1b6fd0", [r["residual_after"] for r in rd]))
    m = max([abs(x) for _, _, s in series for x in s] + [3.0])
    n = max(len(rd), 1)
    mid, half = height / 2, height / 2 - 14
    bw = max((width - 40) / n / len(series), 0.5)
    out = [(f'<svg id="fj-residuals" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" '
           f'width="100%" preserveAspectRatio="none" role="img">')]
    for lvl in (-2, 0, 2):
        y = mid - half * lvl / m
        out.append(f'<line x1="30" x2="{width}" y1="{y:.1f}" y2="{y:.1f}" stroke="#999" '
                   f'stroke-dasharray="{"" if lvl == 0 else "4 3"}"/><text x="2" y="{y + 4:.1f}" '
                   f'font-size="11">{lvl:+d}</text>')
    for i, r in enumerate(rd):
        name = html.escape(f"{r['case']}: {_sensor_name(r)}")
        for k, (label, col, s) in enumerate(series):
            x = 32 + (i * len(series) + k) * bw
            y = mid - half * s[i] / m
            tip = f"{name} \u2014 {label}: {s[i]:+.2f}"
            out.append(f'<rect data-reading="{tip}" x="{x:.2f}" y="{min(y, mid):.1f}" width="{max(bw - 0.3, 0.4):.2f}" '
                       f'height="{abs(y - mid):.1f}" fill="{col}"><title>{tip}</title></rect>')
    out.append("</svg>")
    return "".join(out)


def _details(title: str, body: str) -> str:
    return f"<details><summary>{html.escape(title)}</summary>{body}</details>"


def _ranking(report: dict) -> str:
    rows = []
    for r in report["ranking"]:
        rows.append([html.escape(_words(r["effect"])), html.escape(r["location"]), _num(r["statistic"]), str(r["rank"]),
                     _num(r["p_value"], 3), _num(r["bic_change"]), _num(r["unabsorbed_share_min"], 2),
                     html.escape(", ".join(_words(c) for c in r["cluster"] if c != r["effect"]))])
    expl = ("<p class='small'>Screening: each candidate's efficient-score test at the baseline, no refit "
            "(T, its rank, the family-wise calibrated p). <b>First-order look-alikes</b> are the families whose "
            "best location's signal correlates &ge; 0.9 with this candidate's at the baseline (canonical "
            "correlation): a first-order, design-only grouping. The answer box's \"cannot tell them apart\" is "
            "different: families whose <i>exact refits</i> reach a \u03c7\u00b2 within "
            "cluster_chi2 of the adopted one's.</p>")
    def whole(f):  # the whole-family test, or why it was not computed
        if f.get("family_statistic_not_computed"):
            return ["not computed", "&mdash;"]
        return [_num(f["family_statistic"]), "&mdash;" if f["family_rank"] is None else str(f["family_rank"])]

    fam = [[html.escape(_words(f["effect"])), str(f["testable"]), html.escape(f["best_location"] or "\u2014"),
            _num(f["p_value"], 3), *whole(f)] for f in report["families"]]
    body = (expl + _table(["effect", "location", "T", "rank", "calibrated p", "BIC change", "unabsorbed share (min)",
                           "first-order look-alikes"], rows, "ranking")
            + "<h3>Families</h3>"
            + _table(["family", "testable locations", "best location", "calibrated p", "whole-family T", "rank"], fam))
    out = [_details(f"Ranking of the screened candidates ({len(rows)}) and the families", body)] if rows else []
    if report["not_testable"]:
        nt = [[html.escape(_words(x["effect"])), html.escape(x["location"]), html.escape(x["reason"])]
              for x in report["not_testable"]]
        out.append(_details(f"Not testable with this design ({len(nt)})", _table(["effect", "location", "reason"], nt)))
    if report.get("left_out"):
        lo = [[html.escape(_words(x["effect"])), str(x["count"]), _num(x["largest_sensitivity"], 3),
               html.escape(x["reason"])] for x in report["left_out"]]
        out.append(_details(f"Left out: invisible to the sensors (min_sensitivity = {report['min_sensitivity']})",
                            _table(["family", "candidates", "largest sensitivity", "reason"], lo)))
    return "".join(out)


def _provenance(report: dict, model: Model) -> str:
    p = report.get("provenance") or {}
    rows = []
    for key, what in (("model", "model"), ("readings", "readings"), ("covariance", "covariance V_m")):
        src = p.get(key)
        if not src:
            continue
        name = src.get("file") or src.get("name") or "in memory (no file)"
        rows.append([what, html.escape(str(name)), f"<code>{html.escape(src.get('sha256') or 'n/a')}</code>"])
    tab = _table(["input", "file or name", "SHA-256"], rows) if rows else ""
    opts = p.get("options") or {}
    o = ", ".join(f"{html.escape(str(k))} = {html.escape(json.dumps(v))}" for k, v in opts.items())
    return (tab + f"<p>flexjoint {html.escape(str(p.get('flexjoint', 'n/a')))}; diagnosed "
            f"{html.escape(str(p.get('date', 'n/a')))}; model <b>{html.escape(model.name)}</b>; "
            f"Monte Carlo draws {report['monte_carlo_draws']}.</p><p class='small'>options: {o or 'n/a'}</p>")


def _view_data(report: dict) -> dict:
    """The drawing's data, all of it from the report's ``view`` (the diagnosed model's geometry)
    and its readings."""
    view = report["view"]
    hl = {"elements": sorted({e for a in view["adopted"] for e in a["elements"]}),
          "nodes": sorted({n for a in view["adopted"] for n in a["nodes"]})}
    return {
        "nodes": [{"id": n, "xyz": x} for n, x in zip(view["nodes"], view["xyz"])],
        "elements": [{"id": m["element"], "nodes": m["nodes"], "statistic": m["statistic"], "rank": m["rank"],
                      "p_value": m["p_value"]} for m in view["members"]],
        "joints": view["joints"],
        "supports": view["supports"],
        "readings": [{"case": r["case"], "node": r["node"], "dof": r["dof"], "measured": r["measured"]}
                     for r in report["readings"] if r["branch"] is None],
        "loads": {c["case"]: c["loads"] for c in view["loads"]},
        "shape_nodes": view["nodes"],
        "shapes": view["shapes"],
        "highlight": hl,
    }


_CSS = """
body{font-family:system-ui,sans-serif;margin:20px auto;max-width:1200px;color:#222;padding:0 12px}
h1{font-size:22px;margin:0 0 8px}h2{font-size:17px;margin:22px 0 6px;border-bottom:1px solid #ddd}
h3{font-size:14px;margin:12px 0 4px}
.answer{border:2px solid #444;border-radius:6px;padding:10px 14px;background:#f6f7f9}
.answer.gap{border-color:#b3261e}.answer.none{border-color:#2e7d32}
.answer .verdict{font-size:18px;font-weight:600;margin:4px 0}
table{border-collapse:collapse;margin:6px 0}td,th{border:1px solid #ccc;padding:2px 7px;font-size:12.5px;
text-align:left}th{background:#eee}td{font-variant-numeric:tabular-nums}
.small{font-size:12px;color:#555}#fj-view{width:100%;height:560px;border:1px solid #bbb;touch-action:none;
cursor:grab;background:#fff}
.controls{font-size:13px;margin:4px 0;display:flex;gap:16px;flex-wrap:wrap;align-items:center}
.legend{position:relative;width:320px;margin:2px 0 16px}.legend canvas{width:320px;height:12px;display:block}
#fj-legend-ticks span{position:absolute;top:14px;font-size:11px;transform:translateX(-50%)}
.key span{margin-right:14px;font-size:12px}
details{margin:6px 0}summary{cursor:pointer;font-weight:600}
@media print{.controls,#fj-hover{display:none}#fj-view{height:420px}details{break-inside:avoid}
body{margin:0;max-width:none}}
"""


def report(model: Model, report: Mapping[str, Any], path: str | os.PathLike[str] | None = None) -> str:
    """The diagnosis report of :func:`~flexjoint.diagnose` as one self-contained HTML page (no
    network at view time; readable on screen and printed), in this order: the answer box (gap or
    none with χ², p, α; the verdict with its status and cluster in words; how far the gap
    shrinks), a 3-D view (drag to rotate, wheel or pinch to zoom, shift-drag to pan; members
    coloured by the localization statistic with its colour scale, the adopted effect highlighted,
    deflected shapes before and after adaptation and the measured one, switchable; joints,
    supports, sensors and loads drawn), the joint table before and after with std and flags, the
    adopted effects' parameters by name with std, the residuals per reading before and after on
    one scale, the ranking and families (collapsed), and the provenance. ``model`` is the model
    as diagnosed (as given to :func:`~flexjoint.diagnose`). With ``path`` the page is also
    written there atomically. Returns the page."""
    from .errors import InputError

    if not isinstance(report, dict) or report.get("format") != "flexjoint.diagnosis/1" or "view" not in report:
        raise InputError("report: expected the dict fj.diagnose returns (format flexjoint.diagnosis/1, with 'view')")
    _check_inputs(model, report, path)
    v, sh = report["verdict"], report["shrinkage"]
    gap = report["gap_detected"]
    adapted = bool(sh["steps"])
    test = (f"\u03c7\u00b2 = {_num(report['chi2'])} on {report['dof']} dof, p = {_num(report['p_value'], 3)}; "
            f"screening p = {_num(report['screening_p_value'], 3)}; \u03b1 = {report['alpha']}")
    lines = [f"<p><b>{'Gap detected' if gap else 'No gap detected'}</b> ({test}).</p>",
             f'<p class="verdict" id="fj-verdict" data-status="{v["status"]}">{html.escape(verdict_sentence(report))}</p>']
    lines += _cluster_lines(report)
    if adapted:
        loo = [(s.get("loo_before") or {}).get("predictive") for s in sh["steps"][:1]] + \
              [(sh["steps"][-1].get("loo_after") or {}).get("predictive")]
        lines.append(f"<p>The gap shrinks: \u03c7\u00b2 {_num(sh['chi2_initial'])} \u2192 {_num(sh['chi2_final'])} on "
                     f"{sh['dof_final']} dof (p = {_num(sh['p_value_final'], 3)}), "
                     f"{_pct(sh['share_of_excess_explained'])} of the excess misfit removed; held-out load cases "
                     f"predicted at {_num(loo[0], 3)} \u2192 {_num(loo[1], 3)} \u00d7 their predictive spread "
                     f"(1 = noise level). Adopted: {html.escape('; '.join(v['adopted']))}.</p>")
    elif gap:
        lines.append("<p>No effect of the library was significant in its exact refit: nothing was adopted.</p>")
    else:
        lines.append("<p>Nothing to adapt.</p>")
    data = _view_data(report)
    cases = [s["case"] for s in data["shapes"]] or list(data["loads"])
    opts = "".join(f"<option>{html.escape(c)}</option>" for c in cases)
    shape_opts = [("none", "none"), ("before", "model, baseline estimate"), ("measured", "measured (and model)")]
    if adapted and any(s["after"] for s in data["shapes"]):
        shape_opts[2:2] = [("after", "adapted model"), ("both", "model before and after")]
    default = "both" if len(shape_opts) > 3 else "measured"
    shapes = "".join(f"<option value='{k}'{' selected' if k == default else ''}>{t}</option>" for k, t in shape_opts)
    hl = data["highlight"]
    where = "; ".join(
        f"{html.escape(a['label'])}" + (f" (load case {html.escape(a['case'])})" if a.get("case") else "")
        + (f" (sensor {html.escape(a['sensor'])})" if a.get("sensor") else "") for a in report["view"]["adopted"])
    omitted = report["view"].get("shapes_omitted")
    view_html = (
        "<div class='controls'><label>load case <select id='fj-case'>" + opts + "</select></label>"
        "<label>deflected shape <select id='fj-shape'>" + shapes + "</select></label>"
        "<label>exaggeration <input id='fj-exaggeration' type='range' min='1' max='30' value='10'></label>"
        "<span class='small'>drag: rotate &middot; wheel/pinch: zoom &middot; shift-drag: pan &middot; "
        "double-click: reset</span></div>"
        f"<canvas id='fj-view' data-adopted='{' '.join(map(str, hl['elements']))}'></canvas>"
        "<div id='fj-hover' class='small'>&nbsp;</div>"
        "<div class='legend'><canvas id='fj-legend' width='320' height='12'></canvas><div id='fj-legend-ticks'></div></div>"
        "<p class='small'>Member colour: the localization statistic, the score statistic T of a stiffness error "
        "of that member at the baseline (log scale, its top at least 30; grey dashed: not screened). "
        + (f"<span style='color:#ff2da0'>&#9632;</span> adopted effect: {where}. " if where else "")
        + 
        "<span style='color:#c00000'>&#9671;</span> joint, &#9650; support, "
        "<span style='color:#0a7d2c'>&#9632;</span> sensor node, <span style='color:#7a3db8'>&mdash;&#9679;</span> "
        "load of the case shown. Deflected shapes are drawn exaggerated (dashed): "
        "<span style='color:#d0501b'>model at the baseline estimate</span>, "
        "<span style='color:#1b6fd0'>adapted model</span>, black: measured translations where read."
        + (f" {html.escape(omitted)}." if omitted else "") + "</p>")
    parts = [
        ("<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>flexjoint diagnosis: {html.escape(model.name)}</title><style>{_CSS}</style></head><body>"),
        f"<h1>flexjoint diagnosis: {html.escape(model.name)}</h1>",
        f"<section id='fj-answer' class='answer {'gap' if gap else 'none'}'>{''.join(lines)}</section>",
        "<h2>Where: the structure</h2>", view_html,
        "<h2>Joint parameters" + (" before and after adaptation" if adapted else "") + "</h2>", _joint_table(report),
    ]
    if adapted:
        parts += ["<h2>Adopted effect" + ("s" if len(sh["steps"]) > 1 else "") + "</h2>", _effect_tables(report)]
    parts += ["<h2>Residuals per reading" + (" before and after adaptation" if adapted else "") + "</h2>",
              "<p class='small'>Whitened residuals L\u207b\u00b9(y \u2212 h), one bar per reading in file order"
              + (", <span style='color:#d0501b'>before</span> and <span style='color:#1b6fd0'>after</span> "
                 "adaptation side by side" if adapted else "") + "; dashed: \u00b12. Reading under the pointer: "
              "<b id='fj-residual-label'>&mdash;</b></p>", _residual_svg(report)]
    if report["notes"]:
        parts += ["<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in report["notes"]) + "</ul>"]
    if report["ranking"] or report["not_testable"] or report.get("left_out"):
        parts += ["<h2>Screening</h2>", _ranking(report)]
    parts += ["<h2>Provenance</h2>", _provenance(report, model)]
    return finish_page(parts, data, path)


def _check_inputs(model: Model, report: dict, path: str | os.PathLike[str] | None) -> None:
    """An :class:`InputError` when ``model`` is not the model the report was diagnosed on (the
    SHA-256 of its canonical JSON, the provenance's own hash, or its name where the command line
    recorded the file's bytes: a page about one model drawn with another's geometry and title
    would be wrong without a word), or when ``path`` is one of the
    report's input files (the readings, their covariance, the model file), which the page would
    replace."""
    from ._files import refuse_overwrite
    from .diagnose import _sha256
    from .errors import InputError

    prov = report.get("provenance") or {}
    src = prov.get("model") or {}
    # The command line records the model file's bytes instead (hash_of "file bytes"): the name
    # is then what can be compared.
    canonical = src.get("hash_of") == "canonical model JSON"
    want, got = src.get("sha256"), _sha256(model.to_json())
    if (canonical and want and want != got) or ("name" in src and src["name"] != model.name):
        raise InputError(f"model: the report was diagnosed on the model '{src.get('name')}'"
                         + (f" (SHA-256 of its canonical JSON {want[:12]}...)" if canonical and want else "")
                         + f", not on this one, '{model.name}'" + (f" ({got[:12]}...)" if canonical else "")
                         + ": pass the model given to fj.diagnose")
    if path is not None:
        # The absolute path where recorded: `file` is as given, relative to that run's directory.
        given = {k: prov.get(k) or {} for k in ("readings", "covariance", "model")}
        refuse_overwrite({"path": os.fspath(path)}, {k: v.get("realpath") or v.get("file") for k, v in given.items()})


def finish_page(parts: list[str], data: dict, path: str | os.PathLike[str] | None) -> str:
    """Close a page that carries the 3-D view: its data as JSON and ``report_view.js`` inlined,
    written atomically to ``path`` when given (the report's and the design plan's pages)."""
    js = resources.files("flexjoint").joinpath("report_view.js").read_text(encoding="utf-8")
    payload = json.dumps(data, allow_nan=False).replace("</", "<\\/")
    parts = [*parts, f"<script type='application/json' id='fj-data'>{payload}</script>", f"<script>{js}</script>",
             "</body></html>"]
    page = "\n".join(parts)
    if path is not None:
        from ._files import atomic_write

        atomic_write(path, page)
    return page
