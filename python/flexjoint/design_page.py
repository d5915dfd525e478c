"""The test design as one self-contained HTML page (``flexjoint design --html PLAN.html``,
:func:`design_page`; docs/design.md): the structure with the chosen gauges and inclinometers and
the loads of each chosen case (the report page's 3-D view, ``report_view.js``), the predicted std
of every spring for the designed layout and a compared one, and, for the discriminate goals, how
well the layout tells the diagnosis' effect families apart. Every figure is the plan's; the page
computes nothing."""

from __future__ import annotations

import html
import json
import os

from ._core import Model
from .report_page import _CSS, _table, finish_page

__all__ = ["design_page"]


def _num(x, digits: int = 4) -> str:
    return "n/a" if x is None else f"{x:.{digits}g}"


def _view_data(model: Model, plan: dict) -> dict:
    """The drawing's data: the model's geometry, the plan's channels as sensors in each of its cases."""
    d = json.loads(model.to_json())
    cases = set(plan["cases"])
    return {
        "nodes": [{"id": n["id"], "xyz": n["xyz"]} for n in d["nodes"]],
        "elements": [{"id": e["id"], "nodes": e["nodes"], "statistic": None, "rank": None, "p_value": None}
                     for e in d["elements"]],
        "joints": [{"id": j["id"], "node": j["node"]} for j in d.get("joints", [])],
        "supports": [s["node"] for s in d.get("supports", [])],
        "readings": [{"case": c, "node": ch["node"], "dof": ch["dof"], "measured": None}
                     for c in plan["cases"] for ch in plan["channels"]],
        "loads": {c["name"]: c["loads"] for c in d.get("load_cases", []) if c["name"] in cases},
        "shape_nodes": [n["id"] for n in d["nodes"]],
        "shapes": [],
        "highlight": {"elements": [], "nodes": []},
    }


def _label(c: dict) -> str:
    b = f" branch {c['branch']}" if c.get("branch") is not None else ""
    return f"node {c['node']}{b} {c['dof']}"


def _std_table(plan: dict) -> str:
    f, cmp = plan["figures"], plan.get("compare")
    head = ["parameter", "predicted std of ln k (designed)"] + (["compared layout"] if cmp else [])
    rows = []
    for i, name in enumerate(f["names"]):
        row = [html.escape(name), _num(f["std"][i])]
        if cmp:
            row.append(_num(cmp["std"][i]))
        rows.append(row)
    return _table(head, rows, ident="fj-std")


def _discrimination(d: dict) -> str:
    fam = d["families"]
    head = ["f \u2192 g"] + [html.escape(g) for g in fam]
    rows = [[f"{html.escape(f)} <span class='small'>({html.escape(d['locations'][i])})</span>"]
            + [_num(v, 3) for v in d["noncentrality"][i]] for i, f in enumerate(fam)]
    worst = " / ".join(d["worst_pair"]) if d["worst_pair"] else "none"
    out = [(f"<p>Smallest separation {_num(d['min_separation'], 3)} ({html.escape(worst)}); separable from "
           f"{d['threshold']:.2f} (\u03c7\u00b2\u2081 at \u03b1 = {d['alpha']}). Pairs this layout leaves below it: "
           f"{html.escape(', '.join(' / '.join(p) for p in d['unseparated']) or 'none')}.</p>"),
           ("<p class='small'>Entry (f, g): the expected noncentrality a one-prior-sd effect of f leaves after the "
           "best refit of g with the joints refitted; the diagonal: f's own detectability.</p>"),
           _table(head, rows, ident="fj-separation")]
    if d["inseparable"]:
        out.append("<p>No layout of the candidates separates:</p><ul id='fj-inseparable'>" + "".join(
            f"<li>{html.escape(' / '.join(x['families']))}: {html.escape(x['reason'])}</li>"
            for x in d["inseparable"]) + "</ul>")
    return "".join(out)


def design_page(model: Model, plan: dict, path: str | os.PathLike[str] | None = None) -> str:
    """The plan of :func:`~flexjoint.design` on ``model`` as one self-contained HTML page (no
    network at view time). With ``path`` it is also written there atomically. Returns the page."""
    from .errors import InputError

    if not isinstance(plan, dict) or not str(plan.get("format", "")).startswith("flexjoint-design-plan/"):
        raise InputError("plan: expected the dict fj.design returns (format flexjoint-design-plan/1)")
    f = plan["figures"]
    b = plan["budget"]
    met = "met" if plan["target_met"] else "missed"
    summary = (f"<p>Goal <b>{html.escape(plan['goal'])}</b>, criterion {html.escape(plan['criterion'])}; budget "
               f"{b['gauges']} gauges, {b['inclinometers']} inclinometers, {b['cases']} load cases. Worst predicted std "
               f"of ln k {_num(f['worst_std'])} (target {plan['target']}: {met}); with every candidate: "
               f"{_num(plan['bound_worst_std'])}.</p>")
    chans = _table(["channel", "kind", "fixed"], [[html.escape(_label(c)), c["kind"], "yes" if c["fixed"] else ""]
                                                  for c in plan["channels"]], ident="fj-channels")
    data = _view_data(model, plan)
    opts = "".join(f"<option value='{html.escape(c)}'>{html.escape(c)}</option>" for c in plan["cases"])
    view = ("<div class='controls'><label>load case <select id='fj-case'>" + opts + "</select></label>"
            "<select id='fj-shape' hidden><option value='none'>none</option></select>"
            "<input id='fj-exaggeration' type='range' min='1' max='30' value='10' hidden>"
            "<span class='small'>drag: rotate &middot; wheel/pinch: zoom &middot; shift-drag: pan</span></div>"
            "<canvas id='fj-view'></canvas><div id='fj-hover' class='small'>&nbsp;</div>"
            "<div class='legend' hidden><canvas id='fj-legend' width='320' height='12'></canvas>"
            "<div id='fj-legend-ticks'></div></div>"
            "<p class='small'><span style='color:#0a7d2c'>&#9632;</span> a chosen gauge or inclinometer's node, "
            "<span style='color:#c00000'>&#9671;</span> joint, &#9650; support, "
            "<span style='color:#7a3db8'>&mdash;&#9679;</span> load of the case shown.</p>")
    parts = [
        ("<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>flexjoint test design: {html.escape(model.name)}</title><style>{_CSS}</style></head><body>"),
        f"<h1>flexjoint test design: {html.escape(model.name)}</h1>",
        f"<section id='fj-answer' class='answer none'>{summary}</section>",
        "<h2>Where: the structure</h2>", view,
        "<h2>Channels and load cases</h2>", chans,
        f"<p>Load cases: {html.escape(', '.join(plan['cases']))}.</p>",
        "<h2>Predicted std per spring</h2>", _std_table(plan),
    ]
    if f.get("discrimination"):
        parts += ["<h2>Telling the causes of a gap apart</h2>", _discrimination(f["discrimination"])]
    parts += ["<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in plan["notes"]) + "</ul>"]
    return finish_page(parts, data, path)
