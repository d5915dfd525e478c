"""The diagnosis report page (fj.report, `flexjoint diagnose --html`; docs/diagnosis.md, "The
report page") on the four kinds of report of tests/python/report_cases.py: its content and
order, that its numbers are the Rust report's (the `view` the core returns: members'
localization statistic, adopted sites, deflected shapes), no empty tables for a report without
a gap, provenance, self-containment and bad input. The same pages in a real browser:
test_report_browser.py."""

import hashlib
import html
import json
import os
import re
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest
import report_cases as rc

KINDS = tuple(rc.CASES)


def _page(kind, tmp_path):
    _, _, rep = rc.case(kind)
    path = tmp_path / f"{kind}.html"
    page = fj.report(rc.NOMINAL, rep, path)
    assert path.read_text(encoding="utf-8") == page  # written (atomically, by the one writer)
    return rep, page


def _data(page):
    m = re.search(r"<script type='application/json' id='fj-data'>(.*?)</script>", page, re.DOTALL)
    return json.loads(m.group(1).replace("<\\/", "</"))


@pytest.mark.parametrize("kind", KINDS)
def test_the_page_has_the_issues_content_in_its_order(kind, tmp_path):
    rep, page = _page(kind, tmp_path)
    adapted = bool(rep["shrinkage"]["steps"])
    marks = ["id='fj-answer'", "id='fj-view'", 'id="fj-joints"', "Residuals per reading", "<h2>Provenance"]
    if adapted:
        marks.insert(3, "<h2>Adopted effect")
    if rep["ranking"]:
        marks.insert(-1, "<h2>Screening")
    at = [page.index(m) for m in marks]
    assert at == sorted(at), list(zip(marks, at))
    assert ("<h2>Adopted effect" in page) == adapted
    # The ranking is collapsed by default.
    if rep["ranking"]:
        assert re.search(r"<details><summary>Ranking of the screened candidates", page)
    # The verdict box carries the status, in words and as an attribute.
    m = re.search(r'<p class="verdict" id="fj-verdict" data-status="([a-z_]+)">(.*?)</p>', page)
    assert m and m.group(1) == rep["verdict"]["status"]
    # Self-contained: nothing fetched at view time.
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    # No empty table anywhere.
    for body in re.findall(r"<tbody>(.*?)</tbody>", page, re.DOTALL):
        assert "<tr>" in body


def test_the_verdict_in_words():
    """Status and cluster said in words (the issue's "member stiffness error at element 21 —
    identified; explains 99.9 % of the excess misfit", "X or Y: this test cannot tell them
    apart"), the share from the report."""
    from flexjoint.report_page import verdict_sentence as say

    _, _, ident = rc.case("identified")
    s = say(ident)
    share = 100 * ident["verdict"]["share"]
    assert s.startswith("member stiffness error at element 2") and "\u2014 identified;" in s
    assert f"explains {share:.1f} % of the excess misfit" in s
    _, _, cl = rc.case("cluster")
    assert say(cl).startswith("load scale error or member stiffness error: this test cannot tell them apart")
    _, _, part = rc.case("partly_explained")
    assert "\u2014 partly explained; explains" in say(part) and "joint offset at joint J7 branch 6" in say(part)
    _, _, none = rc.case("no_gap")
    assert say(none).startswith("no gap")


def test_a_report_without_a_gap_shows_no_adaptation(tmp_path):
    rep, page = _page("no_gap", tmp_path)
    assert not rep["gap_detected"]
    assert "No gap detected" in page and "share explained" not in page and "0.0 %" not in page
    assert "adapted model" not in re.search(r"<select id='fj-shape'>(.*?)</select>", page).group(1)
    assert "before and after" not in page
    # The joint table has one value column set: the estimate as given.
    head = re.search(r'<table class="joints" id="fj-joints"><thead>(.*?)</thead>', page).group(1)
    assert head.count("<th>") == 4


@pytest.mark.parametrize("kind", ["identified", "partly_explained"])
def test_joint_and_effect_tables_hold_the_reports_numbers(kind, tmp_path):
    rep, page = _page(kind, tmp_path)
    table = re.search(r'id="fj-joints">(.*?)</table>', page, re.DOTALL).group(1)
    rows = re.findall(r"<tr><td>(.*?)</td>(.*?)</tr>", table)
    assert [r[0] for r in rows] == list(rep["joint_parameters"])
    for name, rest in rows:
        cells = re.findall(r"<td>(.*?)</td>", rest)
        v, sd = rep["joint_parameters"][name]
        va, sda = rep["joint_parameters_after"][name]
        assert float(cells[0]) == pytest.approx(v, rel=1e-3) and float(cells[1]) == pytest.approx(sd, rel=0.05)
        assert float(cells[3]) == pytest.approx(va, rel=1e-3) and float(cells[4]) == pytest.approx(sda, rel=0.05)
        assert cells[2] == ", ".join(f.replace("_", " ") for f in rep["joint_flags"][name])
    for step in rep["shrinkage"]["steps"]:
        for f in step["fitted"]:
            m = re.search(rf"<tr><td>{re.escape(f['name'])}</td><td>([^<]+)</td><td>([^<]+)</td>", page)
            assert m, f["name"]
            assert float(m.group(1)) == pytest.approx(f["value"], rel=1e-3)
            assert float(m.group(2)) == pytest.approx(f["std"], rel=0.05)


def test_the_view_is_the_cores():
    """The report's `view` (Rust, src/diagnose/view.rs): every member with its localization
    statistic, the softened member the largest; the adopted site; the deflected shape before
    adaptation is the baseline solution the readings' `model` values come from, and the one after
    is the adapted model's solution."""
    truth, _, rep = rc.case("identified")
    view = rep["view"]
    d = json.loads(rc.NOMINAL.to_json())
    assert [m["element"] for m in view["members"]] == [e["id"] for e in d["elements"]]
    best = max(view["members"], key=lambda m: m["statistic"])
    assert f"element {best['element']}" == truth.location
    assert view["adopted"][0]["kind"] == "element" and view["adopted"][0]["elements"] == [best["element"]]
    row = {n: i for i, n in enumerate(view["nodes"])}
    shapes = {s["case"]: s for s in view["shapes"]}
    assert set(shapes) == set(rc.NOMINAL.case_names)
    checked = 0
    for r in rep["readings"]:
        if r["branch"] is None and r["dof"].startswith("u"):
            k = "xyz".index(r["dof"][1])
            assert shapes[r["case"]]["before"][row[r["node"]]][k] == pytest.approx(r["model"], rel=1e-9, abs=1e-15)
            checked += 1
    assert checked > 0
    adapted = rep["adapted_model"]
    sol = fj.solve(adapted)
    U = np.asarray(sol["U"] if "U" in sol else sol["displacements"])
    for c, name in enumerate(adapted.case_names):
        for n in (2, 3, 5):
            got = shapes[name]["after"][row[n]]
            want = [U[adapted.dof_index(n, dof), c] for dof in ("ux", "uy", "uz")]
            assert got == pytest.approx(want, rel=1e-9, abs=1e-15)
    none = rc.case("no_gap")[2]
    assert none["view"]["adopted"] == [] and all(s["after"] is None for s in none["view"]["shapes"])
    assert set(rep["joint_flags"]) == set(rep["joint_parameters"])
    assert all(set(f) <= {"at_bound", "poorly_determined", "not_determined"} for f in rep["joint_flags"].values())


def test_the_drawing_data_come_from_the_report(tmp_path):
    rep, page = _page("partly_explained", tmp_path)
    data = _data(page)
    assert data["highlight"] == {"elements": [6], "nodes": [7]}
    assert [e["statistic"] for e in data["elements"]] == [m["statistic"] for m in rep["view"]["members"]]
    assert data["shapes"] == rep["view"]["shapes"]


def test_provenance_names_the_files_their_hashes_version_options_and_date(tmp_path):
    _, meas, _ = rc.case("no_gap")
    csv = tmp_path / "meas.csv"
    fj.write_csv(meas, csv)
    back = fj.read_csv(csv)
    rep = fj.diagnose(rc.NOMINAL, back, draws=300, seed=3)
    p = rep["provenance"]
    assert p["readings"]["file"] == str(csv)
    assert p["readings"]["sha256"] == hashlib.sha256(csv.read_bytes()).hexdigest()
    assert p["covariance"]["sha256"] == hashlib.sha256((tmp_path / "meas.cov.csv").read_bytes()).hexdigest()
    assert p["flexjoint"] == fj.__version__ and p["options"]["draws"] == 300 and p["options"]["seed"] == 3
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", p["date"])
    page = fj.report(rc.NOMINAL, rep)
    assert str(csv) in page and p["readings"]["sha256"] in page and f"flexjoint {fj.__version__}" in page
    # The command line adds the model file and the hash of its bytes.
    model = tmp_path / "cube.json"
    model.write_text(rc.NOMINAL.to_json(), encoding="utf-8")
    html = tmp_path / "rep.html"
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "diagnose", str(model), str(csv), "--draws", "200",
                        "--no-loo", "--out", str(tmp_path / "rep.json"), "--html", str(html)],
                       check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    page = html.read_text(encoding="utf-8")
    assert str(model) in page and hashlib.sha256(model.read_bytes()).hexdigest() in page


def test_bad_input_is_a_named_error(tmp_path):
    with pytest.raises(fj.InputError, match="expected the dict fj.diagnose returns"):
        fj.report(rc.NOMINAL, {"verdict": {}})
    _, _, rep = rc.case("no_gap")
    with pytest.raises(fj.FileError):
        fj.report(rc.NOMINAL, rep, tmp_path / "no such dir" / "r.html")



def test_the_page_refuses_another_model_and_an_input_file_as_its_path(tmp_path):
    """Found by a new-user test: fj.report drew a cube's report under a car's title, and wrote
    the page over the readings file the report names. Both are named errors now (the command
    line refused the second already), and the readings file is untouched."""
    _, meas, _ = rc.case("no_gap")
    csv = tmp_path / "meas.csv"
    fj.write_csv(meas, csv)
    before = csv.read_bytes()
    rep = fj.diagnose(rc.NOMINAL, fj.read_csv(csv), draws=200, seed=3)
    with pytest.raises(fj.InputError, match="diagnosed on the model 'cube'.*not on this one, 'car'"):
        fj.report(fj.example("car"), rep, tmp_path / "x.html")
    changed = json.loads(rc.NOMINAL.to_json())
    changed["joints"][0]["parameters"][0] *= 2
    with pytest.raises(fj.InputError, match="SHA-256 of its canonical JSON"):
        fj.report(fj.Model.from_json(json.dumps(changed)), rep)
    with pytest.raises(fj.InputError, match="refusing to overwrite an input file"):
        fj.report(rc.NOMINAL, rep, csv)
    assert csv.read_bytes() == before and not (tmp_path / "x.html").exists()
    fj.report(rc.NOMINAL, rep, tmp_path / "ok.html")
    # With the rigid-zone baseline the diagnosis runs on a fitted model; the provenance, and so
    # the check, is of the model the caller gave (found by the review of the check).
    zoned = fj.diagnose(rc.NOMINAL, fj.read_csv(csv), draws=200, seed=3, baseline="rigid-zone")
    assert zoned["provenance"]["model"]["sha256"] == rep["provenance"]["model"]["sha256"]
    fj.report(rc.NOMINAL, zoned, tmp_path / "zoned.html")


def test_the_input_file_check_holds_from_another_working_directory(tmp_path, monkeypatch):
    """A report made from a relative readings path names the file as given; the page's check
    compares the recorded absolute path, so the readings are refused as the page's path from any
    directory (before, the relative path was resolved against the page's own working directory)."""
    _, meas, _ = rc.case("no_gap")
    (tmp_path / "run").mkdir()
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "run")
    fj.write_csv(meas, "meas.csv")
    before = (tmp_path / "run" / "meas.csv").read_bytes()
    meas = fj.read_csv("meas.csv")
    # the realpath is the one the file was read at, whatever the directory of the diagnosis
    monkeypatch.chdir(tmp_path / "elsewhere")
    rep = fj.diagnose(rc.NOMINAL, meas, draws=200, seed=3)
    assert rep["provenance"]["readings"]["file"] == "meas.csv"
    assert rep["provenance"]["readings"]["realpath"] == os.path.realpath(tmp_path / "run" / "meas.csv")
    with pytest.raises(fj.InputError, match="refusing to overwrite an input file"):
        fj.report(rc.NOMINAL, rep, tmp_path / "run" / "meas.csv")
    assert (tmp_path / "run" / "meas.csv").read_bytes() == before
    # a file of that name here is not the input: the page replaces it
    (tmp_path / "elsewhere" / "meas.csv").write_text("another file\n", encoding="utf-8")
    fj.report(rc.NOMINAL, rep, "meas.csv")
    assert (tmp_path / "elsewhere" / "meas.csv").read_text(encoding="utf-8").startswith("<!doctype html>")


def test_the_cluster_says_what_would_separate_it(tmp_path):
    """The cube has one section: a global load scale and that section's stiffness factor differ only
    through the joint springs, which the refit absorbs, so no added gauge, inclinometer or load case
    separates them (src/diagnose/separate.rs); the report and its page say so."""
    rep, page = _page("cluster", tmp_path)
    seps = rep["verdict"]["separators"]
    assert [tuple(x["families"]) for x in seps] == [("load_scale", "member_stiffness_error")]
    x = seps[0]
    assert not x["separable"] and x["now"] < 1e-6 and x["threshold"] == pytest.approx(3.841458820694124)
    assert x["with_channel"] is not None and x["with_channel"] < x["threshold"]
    assert "No added gauge, inclinometer or load case of the model tells load scale error from member " \
           "stiffness error apart" in page
    # The design's reason for it, said on the page.
    assert x["reason"] and html.escape(x["reason"]) in page
    # No advice that cannot work beside it: the first-order signatures' "differ most at" (which
    # the ranking holds for the pair) is left out for an inseparable pair (a new user read both).
    entry = next(r for r in rep["ranking"] if r["effect"] == rep["verdict"]["effect"])
    assert any(m.get("separating_sensors") for m in entry["cluster_members"])
    assert "differ most at" not in page
    _, _, ident = rc.case("identified")
    assert ident["verdict"]["separators"] == []


def test_the_left_out_and_not_testable_candidates_are_listed(tmp_path):
    """Issue 26 item 1: the screening section lists the candidates left out (below
    ``min_sensitivity``) and those the design cannot test (a custom effect with no sensitivity),
    each with its reason and collapsed like the ranking; none of the four report kinds has them."""
    _, meas, _ = rc.case("identified")
    n = len(meas.rows)
    rep = fj.diagnose(rc.NOMINAL, meas, draws=200, seed=5, loo=False, min_sensitivity=30.0,
                      custom=[("nothing", np.zeros((n, 1)))])
    assert rep["not_testable"] and rep["left_out"]
    page = fj.report(rc.NOMINAL, rep, tmp_path / "r.html")
    nt = re.search(r"<details><summary>Not testable with this design \((\d+)\)</summary>(.*?)</details>", page, re.DOTALL)
    assert nt and int(nt.group(1)) == len(rep["not_testable"])
    assert "nothing" in nt.group(2) and html.escape("no sensitivity at the given sensors") in nt.group(2)
    lo = re.search(r"<details><summary>Left out: invisible to the sensors \(min_sensitivity = 30\.0\)</summary>(.*?)</details>",
                   page, re.DOTALL)
    assert lo, "left-out section missing"
    counts = [int(c) for c in re.findall(r"<tr><td>[^<]*</td><td>(\d+)</td>", lo.group(1))]
    assert counts == [x["count"] for x in rep["left_out"]]
    assert html.escape(rep["left_out"][0]["reason"]) in lo.group(1)
