"""The bad-input catalogue (issue 10; docs/reliability.md): every entry is one bad input (model
JSON, readings CSV, covariance sidecar, CLI flag, Python argument), the flexjoint exception class
it must raise, and text its message must contain (the file or the field). CLI entries also
check: exit code 2, no traceback, every input file unchanged (SHA-256 before and after).
The diagnosis' bad inputs are in test_diagnose.py."""

from __future__ import annotations

import copy
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import _core
from flexjoint import errors as E

# ---------------------------------------------------------------------------------------------
# Shared data: the cube as a file, simulated readings with their sidecar.


def _cyclic() -> dict:
    """A dict that holds itself (under "names")."""
    d: dict = {}
    d["names"] = [d]
    return d


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    cube = json.loads(fj.example("cube").to_json())
    (d / "cube.json").write_text(json.dumps(cube))
    meas = fj.simulate(fj.example("cube"), "joint", seed=1, cases=4)
    fj.write_csv(meas, str(d / "meas.csv"), covariance=str(d / "meas.cov.csv"))
    return {"dir": d, "cube": cube, "csv": (d / "meas.csv").read_text(), "cov": (d / "meas.cov.csv").read_text()}


# ---------------------------------------------------------------------------------------------
# Model JSON: (id, mutation of the parsed cube (or a function of the text), class, message text)


def _zero_case_cube() -> str:
    """The cube with one load case whose loads are all 0 (every reading of it is exactly 0)."""
    cube = json.loads(fj.example("cube").to_json())
    for load in cube["load_cases"][0]["loads"]:
        load["value"] = 0.0
    return json.dumps(cube)


def _set(path, value):
    def f(m):
        o = m
        for k in path[:-1]:
            o = o[k]
        o[path[-1]] = value
    return f


def _del(path):
    def f(m):
        o = m
        for k in path[:-1]:
            o = o[k]
        del o[path[-1]]
    return f


def _append(path, value):
    def f(m):
        o = m
        for k in path:
            o = o[k]
        o.append(copy.deepcopy(value) if not callable(value) else value(m))
    return f


def _star(n):
    """A hub node with n supported cantilevers and an n-branch joint."""
    def f(m):
        m["nodes"] = [{"id": 0, "xyz": [0.0, 0.0, 0.0]}]
        m["elements"], m["supports"], m["sensors"] = [], [], {}
        for i in range(1, n + 1):
            a = 2 * np.pi * i / n
            m["nodes"].append({"id": i, "xyz": [float(np.cos(a)), float(np.sin(a)), 0.01 * i]})
            m["elements"].append({"id": i, "nodes": [0, i], "section": "table1"})
            m["supports"].append({"node": i, "fixed": ["ux", "uy", "uz", "rx", "ry", "rz"]})
        m["joints"] = [{"id": "hub", "node": 0, "branches": list(range(1, n + 1)), "model": "uncoupled",
                        "parameters": [1e4] * (3 * n * (n - 1) // 2)}]
        m["load_cases"] = [{"name": "c1", "loads": [{"node": 0, "dof": "uz", "value": 1.0}]}]
    return f


MODEL = [
    ("format-wrong", _set(["format"], "flexjoint.model/0"), E.FileFormatError, "flexjoint.model/0"),
    ("format-missing", _del(["format"]), E.FileFormatError, "(missing)"),
    ("nodes-missing", _del(["nodes"]), E.FileFormatError, "nodes"),
    ("nodes-empty", _set(["nodes"], []), E.ModelError, "no nodes"),
    ("node-id-negative", _set(["nodes", 0, "id"], -1), E.FileFormatError, "bad.json"),
    ("node-id-huge", _set(["nodes", 0, "id"], 2**70), E.FileFormatError, "bad.json"),
    ("node-id-string", _set(["nodes", 0, "id"], "one"), E.FileFormatError, "bad.json"),
    ("node-id-duplicate", _set(["nodes", 1, "id"], 1), E.ModelError, "duplicate node id 1"),
    ("node-xyz-short", _set(["nodes", 0, "xyz"], [0.0, 0.0]), E.FileFormatError, "bad.json"),
    ("node-xyz-null", _set(["nodes", 0, "xyz"], [None, 0.0, 0.0]), E.FileFormatError, "bad.json"),
    ("node-xyz-huge", _set(["nodes", 0, "xyz"], [1e400, 0.0, 0.0]), E.FileFormatError, "bad.json"),
    ("node-unknown-key", _set(["nodes", 0, "color"], "red"), E.FileFormatError, "color"),
    ("section-E-zero", _set(["sections", 0, "E"], 0.0), E.ModelError, "E = 0"),
    ("section-E-negative", _set(["sections", 0, "E"], -2e11), E.ModelError, "section 'table1'"),
    ("section-A-string", _set(["sections", 0, "A"], "big"), E.FileFormatError, "bad.json"),
    ("section-J-missing", _del(["sections", 0, "J"]), E.FileFormatError, "J"),
    ("section-duplicate", _append(["sections"], lambda m: m["sections"][0]), E.ModelError, "duplicate section"),
    ("element-unknown-node", _set(["elements", 0, "nodes"], [1, 999]), E.ModelError, "element 1: unknown node id 999"),
    ("element-same-nodes", _set(["elements", 0, "nodes"], [1, 1]), E.ModelError, "element 1: both ends"),
    ("element-unknown-section", _set(["elements", 0, "section"], "nope"), E.ModelError, "unknown section id nope"),
    ("element-orientation-parallel", _set(["elements", 0, "orientation"], [1.0, 0.0, 0.0]), E.ModelError,
     "element 1: orientation"),
    ("element-duplicate", _append(["elements"], lambda m: m["elements"][0]), E.ModelError, "duplicate element id 1"),
    ("support-unknown-node", _set(["supports", 0, "node"], 999), E.ModelError, "support at node 999"),
    ("support-bad-dof", _set(["supports", 0, "fixed"], ["uq"]), E.FileFormatError, "uq"),
    ("support-spring-negative", _set(["supports", 0, "springs"], [{"dof": "ux", "k": -1.0}]), E.ModelError,
     "support at node 1: spring on ux = -1 must be positive and finite"),
    ("no-supports", _set(["supports"], []), E.MechanismError, "mechanism"),
    ("translations-only", _set(["supports", 0, "fixed"], ["ux", "uy", "uz"]), E.MechanismError, "mechanism"),
    ("joint-unknown-node", _set(["joints", 0, "node"], 999), E.ModelError, "joint 'J7': unknown node id 999"),
    ("joint-one-branch", _set(["joints", 0, "branches"], [6]), E.JointError, "joint 'J7'"),
    ("joint-duplicate-branch", _set(["joints", 0, "branches"], [6, 6, 11]), E.JointError, "listed twice"),
    ("joint-unattached-branch", _set(["joints", 0, "branches"], [6, 7, 1]), E.JointError, "not attached"),
    ("joint-unlisted-element", _set(["joints", 0, "branches"], [6, 7]), E.JointError, "joint 'J7'"),
    ("joint-param-count", _set(["joints", 0, "parameters"], [1e4] * 8), E.JointError, "expected 9 parameters, got 8"),
    ("joint-param-zero", _set(["joints", 0, "parameters", 4], 0.0), E.JointError, "ky23"),
    ("joint-param-negative", _set(["joints", 0, "parameters", 0], -1e4), E.JointError, "kx12"),
    ("joint-model-unknown", _set(["joints", 0, "model"], "semi"), E.FileFormatError, "semi"),
    ("joint-rigid-unknown", _set(["joints", 0, "rigid"], ["kq12"]), E.JointError, "kq12"),
    ("joint-coupled-not-spd", lambda m: m["joints"][0].update(model="coupled", parameters=[-1.0] * 21),
     E.JointError, "not positive definite"),
    ("joint-coupled-rigid", lambda m: m["joints"][0].update(
        model="coupled", rigid=["kx12"], parameters=np.eye(6)[np.triu_indices(6)].tolist()), E.JointError,
     "rigid pairs"),
    ("joint-200-branches", _star(200), E.JointError, "200 branches"),
    ("load-unknown-node", _set(["load_cases", 0, "loads", 0, "node"], 999), E.ModelError, "load case 'case01'"),
    ("load-bad-dof", _set(["load_cases", 0, "loads", 0, "dof"], "uw"), E.FileFormatError, "uw"),
    ("load-sum-overflows", _set(["load_cases", 0, "loads"], [{"node": 6, "dof": "ux", "value": 1e308}] * 2),
     E.NumericalError, "load case 'case01'"),
    ("load-case-duplicate", _set(["load_cases", 1, "name"], "case01"), E.ModelError, "duplicate load case id case01"),
    ("load-case-hash", _set(["load_cases", 0, "name"], "#1"), E.ModelError, "'#'"),
    ("load-case-comma", _set(["load_cases", 0, "name"], "a,b"), E.ModelError, "comma"),
    ("load-case-quote", _set(["load_cases", 0, "name"], 'say "x"'), E.ModelError, "quote"),
    ("load-case-newline", _set(["load_cases", 0, "name"], "a\nb"), E.ModelError, "line break"),
    ("load-case-space", _set(["load_cases", 0, "name"], " c1"), E.ModelError, "whitespace"),
    ("load-case-empty", _set(["load_cases", 0, "name"], ""), E.ModelError, "empty"),
    ("sensor-unknown-node", _set(["sensors", "joint", 0, "node"], 999), E.ModelError, "sensor set 'joint'"),
    ("sensor-branch-at-plain-node", _set(["sensors", "joint", 0], {"node": 1, "branch": 1, "dof": "rx"}),
     E.ModelError, "sensor set 'joint'"),
    ("top-level-list", lambda m: "[]", E.FileFormatError, "(missing)"),
    ("truncated", lambda m: json.dumps(m)[:200], E.FileFormatError, "bad.json"),
    ("not-json", lambda m: "nodes: 1", E.FileFormatError, "bad.json"),
    ("not-utf8", lambda m: b"\xff\xfe{}", E.FileError, "bad.json"),
]


@pytest.mark.parametrize("case", MODEL, ids=[c[0] for c in MODEL])
def test_model_file(case, data, tmp_path):
    _, mutate, cls, text = case
    m = copy.deepcopy(data["cube"])
    out = mutate(m)
    p = tmp_path / "bad.json"
    if isinstance(out, bytes):
        p.write_bytes(out)
    else:
        p.write_text(out if isinstance(out, str) else json.dumps(m))
    before = _hash(p)
    with pytest.raises(cls) as exc:
        model = fj.load(str(p))
        fj.solve(model)  # the mechanism cases are found by the solve
    assert text in str(exc.value), str(exc.value)
    assert _hash(p) == before


# ---------------------------------------------------------------------------------------------
# Readings CSV: (id, function of the good CSV text, class, message text); the file is bad.csv.

H = "case,node,branch,dof,value,sigma"


def _row(line: str):
    return lambda t: t.replace(t.splitlines()[1], line, 1)


CSV = [
    ("empty", lambda t: "", E.FileFormatError, "bad.csv, line 1"),
    ("only-comments", lambda t: "# nothing\n", E.FileFormatError, "bad.csv"),
    ("header-wrong", lambda t: t.replace(H, "case,node,dof,value,sigma"), E.FileFormatError, "header"),
    ("header-missing", lambda t: "\n".join(t.splitlines()[1:]), E.FileFormatError, "header"),
    ("too-few-fields", _row("case01,7,,ux,1.0"), E.FileFormatError, "line 2: expected 6 fields, found 5"),
    ("too-many-fields", _row("case01,7,,ux,1.0,0.1,9"), E.FileFormatError, "found 7"),
    ("node-negative", _row("case01,-1,,ux,1.0,0.1"), E.FileFormatError, "node '-1'"),
    ("node-huge", _row("case01,99999999999999999999,,ux,1.0,0.1"), E.FileFormatError, "node '9999"),
    ("node-float", _row("case01,7.5,,ux,1.0,0.1"), E.FileFormatError, "node '7.5'"),
    ("branch-negative", _row("case01,7,-6,rx,1.0,0.1"), E.FileFormatError, "branch '-6'"),
    ("dof-unknown", _row("case01,7,,uw,1.0,0.1"), E.FileFormatError, "dof 'uw'"),
    ("value-nan", _row("case01,7,,ux,NaN,0.1"), E.FileFormatError, "not finite"),
    ("value-inf", _row("case01,7,,ux,inf,0.1"), E.FileFormatError, "not finite"),
    ("value-overflow-text", _row("case01,7,,ux,1e999,0.1"), E.FileFormatError, "not finite"),
    ("value-text", _row("case01,7,,ux,abc,0.1"), E.FileFormatError, "value 'abc'"),
    ("value-empty", _row("case01,7,,ux,,0.1"), E.FileFormatError, "value ''"),
    ("sigma-zero", _row("case01,7,,ux,1.0,0"), E.FileFormatError, "sigma"),
    ("sigma-negative", _row("case01,7,,ux,1.0,-0.1"), E.FileFormatError, "sigma"),
    ("sigma-nan", _row("case01,7,,ux,1.0,nan"), E.FileFormatError, "sigma"),
    ("sigma-text", _row("case01,7,,ux,1.0,x"), E.FileFormatError, "sigma 'x'"),
    ("case-empty", _row(",7,,ux,1.0,0.1"), E.FileFormatError, "empty load case"),
    ("case-quoted", _row('"case01",7,,ux,1.0,0.1'), E.FileFormatError, "quote"),
    ("not-utf8", lambda t: t.encode() + b"\xff\n", E.FileFormatError, "bad.csv"),
    # found when the readings meet the model (identify)
    ("case-unknown", _row("case99,7,,ux,1.0,0.1"), E.MeasurementError, "case99"),
    ("dof-not-in-model", _row("case01,999,,ux,1.0,0.1"), E.ModelError, "999"),
    ("dof-fixed", _row("case01,1,,ux,1.0,0.1"), E.ModelError, "bad.csv, line 2: reading 0: node 1 ux is a fixed DOF"),
    ("joint-rotation-no-branch", _row("case01,7,,rx,1.0,0.1"), E.ModelError, "node 7"),
    ("reading-duplicate", lambda t: t + t.splitlines()[1] + "\n", E.MeasurementError, "measured twice"),
    ("reading-overflows", _row("case01,7,,ux,1e300,1e-10"), E.NumericalError, "reading 0"),
]


@pytest.mark.parametrize("case", CSV, ids=[c[0] for c in CSV])
def test_readings_csv(case, data, tmp_path):
    _, mutate, cls, text = case
    out = mutate(data["csv"])
    p = tmp_path / "bad.csv"
    p.write_bytes(out) if isinstance(out, bytes) else p.write_text(out)
    before = _hash(p)
    with pytest.raises(cls) as exc:
        meas = fj.read_csv(str(p), covariance=None)
        fj.identify(fj.example("cube"), meas)
    assert text in str(exc.value), str(exc.value)
    assert _hash(p) == before


# ---------------------------------------------------------------------------------------------
# Covariance sidecar: (id, function (csv text, cov text) -> (csv, cov), class, message text).


def _cov_body(cov: str) -> list[str]:
    return cov.splitlines()[1:]


def _cov_rows(f):
    def g(t, c):
        head, rows = c.splitlines()[0], [r.split(",") for r in _cov_body(c)]
        f(rows)
        return t, head + "\n" + "\n".join(",".join(r) for r in rows) + "\n"
    return g


def _cov_unsigned(f):
    """Drop the checksum header (a hand-made sidecar), then mutate the matrix rows."""
    def g(t, c):
        rows = [r.split(",") for r in _cov_body(c)]
        f(rows)
        return t, "\n".join(",".join(r) for r in rows) + "\n"
    return g


COV = [
    ("stale-checksum", lambda t, c: (t.replace("case01,7,,ux,", "case01,7,,ux,1", 1), c), E.FileFormatError,
     "written for other readings"),
    ("checksum-damaged", lambda t, c: (t, c.replace("readings sha256", "readings sha-256", 1)), E.FileFormatError,
     "checksum"),
    ("checksum-short", lambda t, c: (t, c.replace(c.split("sha256 ")[1][:64], "abc", 1)), E.FileFormatError,
     "checksum"),
    ("empty", lambda t, c: (t, ""), E.FileFormatError, "bad.cov.csv"),
    ("only-header", lambda t, c: (t, c.splitlines()[0] + "\n"), E.FileFormatError, "bad.cov.csv"),
    ("text-entry", _cov_rows(lambda r: r[0].__setitem__(0, "abc")), E.FileFormatError, "bad.cov.csv"),
    ("nan-entry", _cov_rows(lambda r: r[1].__setitem__(1, "nan")), E.FileFormatError, "(2, 2)"),
    ("inf-entry", _cov_rows(lambda r: r[0].__setitem__(2, "inf")), E.FileFormatError, "(1, 3)"),
    ("row-missing", _cov_rows(lambda r: r.pop()), E.FileFormatError, "readings (one row and column"),
    ("column-missing", _cov_rows(lambda r: [x.pop() for x in r]), E.FileFormatError, "readings (one row and column"),
    ("ragged", _cov_rows(lambda r: r[3].pop()), E.FileFormatError, "bad.cov.csv"),
    ("unsigned-diagonal-stale", _cov_unsigned(lambda r: r[0].__setitem__(0, "4.0")), E.FileFormatError,
     "disagrees with the sigma of reading 1"),
    ("unsigned-asymmetric", _cov_unsigned(lambda r: r[0].__setitem__(5, repr(float(r[0][0])))),
     E.MeasurementError, "not symmetric"),
    ("unsigned-not-positive-definite", _cov_unsigned(lambda r: [r[i].__setitem__(
        j, repr(2 * (float(r[0][0]) * float(r[1][1])) ** 0.5)) for i, j in ((0, 1), (1, 0))]), E.MeasurementError,
     "not positive definite"),
    ("binary", lambda t, c: (t, b"\x00\xff\x00"), E.FileFormatError, "bad.cov.csv"),
]


@pytest.mark.parametrize("case", COV, ids=[c[0] for c in COV])
def test_covariance_sidecar(case, data, tmp_path):
    _, mutate, cls, text = case
    t, c = mutate(data["csv"], data["cov"])
    (tmp_path / "bad.csv").write_text(t)
    cp = tmp_path / "bad.cov.csv"
    cp.write_bytes(c) if isinstance(c, bytes) else cp.write_text(c)
    before = _hash(cp), _hash(tmp_path / "bad.csv")
    with pytest.raises(cls) as exc:
        meas = fj.read_csv(str(tmp_path / "bad.csv"))
        assert meas.covariance_source
        fj.identify(fj.example("cube"), meas)
    assert text in str(exc.value), str(exc.value)
    assert (_hash(cp), _hash(tmp_path / "bad.csv")) == before


# ---------------------------------------------------------------------------------------------
# CLI flags: (id, argv with {d} for the data directory, message text). Exit code 2, no traceback,
# inputs unchanged. Files in {d}: cube.json, meas.csv, meas.cov.csv, r.json (a good result).

CLI = [
    ("cases-negative", ["simulate", "cube", "--cases", "-1", "--out", "{d}/o.csv"], "--cases"),
    ("cases-huge", ["simulate", "cube", "--cases", str(2**70), "--out", "{d}/o.csv"], "--cases"),
    ("cases-zero", ["simulate", "cube", "--cases", "0", "--out", "{d}/o.csv"], "0 load cases"),
    ("cases-too-many", ["simulate", "cube", "--cases", "999", "--out", "{d}/o.csv"], "999 load cases"),
    ("cases-text", ["simulate", "cube", "--cases", "ten", "--out", "{d}/o.csv"], "--cases"),
    ("seed-negative", ["simulate", "cube", "--seed", "-1", "--out", "{d}/o.csv"], "--seed"),
    ("seed-huge", ["simulate", "cube", "--seed", str(2**64), "--out", "{d}/o.csv"], "--seed"),
    ("noise-negative", ["simulate", "cube", "--noise", "-0.1", "--out", "{d}/o.csv"], "relative noise"),
    ("noise-nan", ["simulate", "cube", "--noise", "nan", "--out", "{d}/o.csv"], "relative noise"),
    ("noise-overflows", ["simulate", "cube", "--noise", "1e300", "--out", "{d}/o.csv"], "NumericalError"),
    ("bias-zero", ["simulate", "cube", "--bias", "0", "--out", "{d}/o.csv"], "force bias"),
    ("sensors-missing", ["simulate", "cube", "--sensors", "{d}/nope.csv", "--out", "{d}/o.csv"], "--sensors"),
    ("sensors-node-negative", ["simulate", "cube", "--sensors", "{d}/sens_neg.csv", "--out", "{d}/o.csv"],
     "sens_neg.csv, line 2"),
    ("sensors-node-huge", ["simulate", "cube", "--sensors", "{d}/sens_huge.csv", "--out", "{d}/o.csv"],
     "sens_huge.csv, line 2"),
    ("sensors-bad-header", ["simulate", "cube", "--sensors", "{d}/sens_head.csv", "--out", "{d}/o.csv"],
     "sens_head.csv, line 1"),
    ("simulate-over-model", ["simulate", "{d}/cube.json", "--out", "{d}/cube.json"], "input MODEL"),
    ("simulate-sidecar-over-model", ["simulate", "{d}/sc.cov.csv", "--out", "{d}/sc.csv"],
     "--out's covariance file"),
    ("identify-over-meas", ["identify", "cube", "{d}/meas.csv", "--out", "{d}/meas.csv"], "input MEAS"),
    ("identify-over-sidecar", ["identify", "cube", "{d}/meas.csv", "--out", "{d}/meas.cov.csv"], "covariance"),
    ("identify-over-model", ["identify", "{d}/cube.json", "{d}/meas.csv", "--out", "{d}/cube.json"], "input MODEL"),
    ("identify-meas-missing", ["identify", "cube", "{d}/none.csv", "--out", "{d}/o.json"], "none.csv"),
    ("identify-covariance-missing", ["identify", "cube", "{d}/meas.csv", "--covariance", "{d}/none.cov",
                                     "--out", "{d}/o.json"], "none.cov"),
    ("identify-overflow", ["identify", "cube", "{d}/big.csv", "--out", "{d}/o.json"], "NumericalError"),
    ("identify-mechanism", ["identify", "{d}/free.json", "{d}/meas.csv", "--covariance", "{d}/meas.cov.csv",
                            "--out", "{d}/o.json"], "MechanismError"),
    ("solve-over-model", ["solve", "{d}/cube.json", "--out", "{d}/cube.json"], "input MODEL"),
    ("compare-over-result", ["compare", "cube", "{d}/r.json", "{d}/r.json", "--out", "{d}/r.json"], "RESULT_A"),
    ("compare-not-json", ["compare", "cube", "{d}/meas.csv", "{d}/r.json"], "meas.csv: invalid JSON"),
    ("compare-no-joints", ["compare", "cube", "{d}/empty.json", "{d}/r.json"],
     "empty.json: top level: missing key 'joints'"),
    ("compare-no-value", ["compare", "cube", "{d}/novalue.json", "{d}/r.json"],
     "novalue.json: joints.J7.parameters.kx12: missing key 'value'"),
    ("compare-extra-name", ["compare", "cube", "{d}/extra.json", "{d}/r.json"], "unexpected kq99"),
    ("compare-joints-list", ["compare", "cube", "{d}/jlist.json", "{d}/r.json"], "jlist.json: 'joints'"),
    ("compare-value-string", ["compare", "cube", "{d}/vstr.json", "{d}/r.json"], "kx12.value"),
    ("info-missing-file", ["info", "{d}/nothing.json"], "nothing.json"),
    ("export-unwritable", ["export", "cube", "--out", "{d}/no/such/dir/c.json"], "no/such/dir/c.json"),
    ("diagnose-html-over-model", ["diagnose", "{d}/cube.json", "{d}/meas.csv", "--out", "{d}/rep.json",
                                  "--html", "{d}/cube.json"], "input MODEL"),
    ("diagnose-out-over-meas", ["diagnose", "cube", "{d}/meas.csv", "--out", "{d}/meas.csv"], "input MEAS"),
    # issue 25 item 13: each a package error naming the argument, never a builtin error's traceback
    ("export-result-array", ["export", "cube", "--result", "{d}/array.json"],
     "array.json: top level: expected a JSON object, found list"),
    ("export-result-array-bdf", ["export", "cube", "--format", "bdf", "--result", "{d}/array.json"],
     "expected a JSON object, found list"),
    ("import-joint-k-zero", ["import", "{d}/frame.bdf", "--joint", "2", "--joint-k", "0"], "--joint-k 0"),
    ("import-joint-zero", ["import", "{d}/frame.bdf", "--joint", "2:0"], "--joint 2:0"),
    ("import-joint-negative-grid", ["import", "{d}/frame.bdf", "--joint=-2:5"], "--joint '-2:5'"),
    ("reproduce-out-a-file", ["reproduce", "coverage", "--fast", "--out", "{d}/cube.json"], "is a file"),
    ("reproduce-out-under-a-file", ["reproduce", "coverage", "--fast", "--out", "{d}/cube.json/sub"],
     "cannot create the directory"),
    ("reproduce-out-empty", ["reproduce", "coverage", "--fast", "--out", ""], "expected a directory path"),
    ("reproduce-out-users-directory", ["reproduce", "coverage", "--fast", "--out", "{d}"],
     "not written by flexjoint reproduce"),
    ("simulate-out-over-a-sidecar", ["simulate", "cube", "--out", "{d}/meas.cov.csv"],
     "is the covariance file of the readings 'meas.csv'"),
]


@pytest.fixture(scope="module")
def cli_dir(data):
    d = data["dir"]
    (d / "sens_neg.csv").write_text("node,branch,dof\n-1,,ux\n")
    (d / "sens_huge.csv").write_text(f"node,branch,dof\n{2**64},,ux\n")
    (d / "sens_head.csv").write_text("n,b,d\n7,,ux\n")
    (d / "big.csv").write_text(data["csv"].replace(data["csv"].splitlines()[1].split(",")[4], "1e300", 1))
    free = copy.deepcopy(data["cube"])
    free["supports"] = []
    (d / "free.json").write_text(json.dumps(free))
    res = fj.identify(fj.example("cube"), fj.read_csv(str(d / "meas.csv")))
    good = fj.result_json(fj.example("cube"), res)
    (d / "r.json").write_text(json.dumps(good))
    (d / "empty.json").write_text("{}")
    (d / "sc.cov.csv").write_text(json.dumps(data["cube"]))  # a model file named like a sidecar
    nv = copy.deepcopy(good)
    del nv["joints"]["J7"]["parameters"]["kx12"]["value"]
    (d / "novalue.json").write_text(json.dumps(nv))
    ex = copy.deepcopy(good)
    ex["joints"]["J7"]["parameters"]["kq99"] = {"value": 1.0}
    (d / "extra.json").write_text(json.dumps(ex))
    (d / "jlist.json").write_text(json.dumps({"joints": []}))
    vs = copy.deepcopy(good)
    vs["joints"]["J7"]["parameters"]["kx12"]["value"] = "1e4"
    (d / "vstr.json").write_text(json.dumps(vs))
    (d / "array.json").write_text("[1, 2]\n")
    (d / "frame.bdf").write_text(DECK)
    return d


def _hash(p) -> str:
    return hashlib.sha256(open(p, "rb").read()).hexdigest()


def _tree(d) -> dict:
    return {f: _hash(os.path.join(d, f)) for f in sorted(os.listdir(d)) if os.path.isfile(os.path.join(d, f))}


@pytest.mark.parametrize("case", CLI, ids=[c[0] for c in CLI])
def test_cli(case, cli_dir):
    _, argv, text = case
    argv = [a.replace("{d}", str(cli_dir)) for a in argv]
    before = _tree(cli_dir)
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", *argv], capture_output=True, text=True, timeout=120,
                       check=False)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    assert text in r.stderr, r.stderr
    after = _tree(cli_dir)
    assert {f: h for f, h in after.items() if f in before} == before  # no input changed
    assert not (set(after) - set(before)), f"files written by a failed command: {set(after) - set(before)}"


def test_cli_unreachable_scheduler_is_a_study_error(tmp_path):
    """issue 25 item 13: an address no scheduler answers is a StudyError naming it (after Dask's
    connect timeout, cut to 2 s here by its environment variable), not a bare OSError."""
    pytest.importorskip("distributed")
    spec = tmp_path / "s.toml"
    spec.write_text('kind = "coverage"\noutput = "r.jsonl"\nseeds = [1]\n[model]\nsource = "cube"\n')
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
    r = subprocess.run([sys.executable, "-m", "flexjoint.cli", "study", str(spec), "--scheduler", "tcp://127.0.0.1:9"],
                       capture_output=True, text=True, timeout=120, check=False, env=env)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "StudyError: scheduler = 'tcp://127.0.0.1:9': cannot connect to the Dask scheduler" in r.stderr
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]  # no results file, no lock left


# ---------------------------------------------------------------------------------------------
# Python arguments: (id, call, class, message text).

CUBE = fj.example("cube")


def _fit_with(key, index, value):
    """A fit result of the cube with ``key`` (its entry ``index``, unless None) set to ``value``:
    a NaN or an infinity, which a result never holds and result_json must name, not write as null."""
    r = dict(fj.identify(CUBE, fj.simulate(CUBE, "joint", noise=0.05, seed=1)))
    if index is None:
        r[key] = value
    else:
        r[key] = list(r[key])
        r[key][index] = value
    return r
ROW = ("case01", 7, None, "ux", 1e-4, 1e-5)
DECK = Path(__file__).resolve().parents[2].joinpath("docs", "examples", "frame.bdf").read_text(encoding="utf-8")


def _rows(**change):
    meas = fj.simulate(CUBE, "joint", seed=2, cases=3)
    rows = [list(r) for r in meas.rows]
    for k, v in change.items():
        rows[1][["case", "node", "branch", "dof", "value", "sigma"].index(k)] = v
    return fj.Measurements([tuple(r) for r in rows])


def _sym(n, off=0.0):
    a = np.eye(n)
    a[0, 1] += off
    return a


PY = [
    ("simulate-cases-negative", lambda: fj.simulate(CUBE, cases=-1), E.InputError, "cases = -1"),
    ("simulate-cases-huge", lambda: fj.simulate(CUBE, cases=2**70), E.InputError, "cases"),
    ("simulate-cases-float", lambda: fj.simulate(CUBE, cases=2.5), E.InputError, "cases"),
    ("simulate-seed-negative", lambda: fj.simulate(CUBE, seed=-1), E.InputError, "seed = -1"),
    ("simulate-seed-huge", lambda: fj.simulate(CUBE, seed=2**64), E.InputError, "seed"),
    ("simulate-seed-bool", lambda: fj.simulate(CUBE, seed=True), E.InputError, "seed"),
    ("simulate-sensor-node-negative", lambda: fj.simulate(CUBE, [(-1, None, "ux")]), E.InputError, "sensors[0]: node"),
    ("simulate-sensor-branch-negative", lambda: fj.simulate(CUBE, [(7, -6, "rx")]), E.InputError, "branch"),
    ("simulate-sensor-short", lambda: fj.simulate(CUBE, [(7, "ux")]), E.InputError, "sensors[0]"),
    ("simulate-sensor-dof", lambda: fj.simulate(CUBE, [(7, None, "uq")]), E.InputError, "uq"),
    ("simulate-sensor-unknown", lambda: fj.simulate(CUBE, [(999, None, "ux")]), E.ModelError, "999"),
    ("simulate-sensor-set-unknown", lambda: fj.simulate(CUBE, "nope"), E.ModelError, "nope"),
    ("simulate-noise-overflow", lambda: fj.simulate(CUBE, noise=1e300), E.NumericalError, "simulated reading"),
    ("simulate-absolute-zero", lambda: fj.simulate(CUBE, absolute=0.0), E.InputError, "absolute noise"),
    ("simulate-floor-negative", lambda: fj.simulate(CUBE, floor=-1.0), E.InputError, "translation floor"),
    ("simulate-zero-reading", lambda: fj.simulate(fj.Model.from_json(_zero_case_cube()), noise=0.05), E.MeasurementError, "sigma would be 0"),
    ("simulate-params-nan", lambda: fj.simulate(CUBE, parameters=[np.full(9, np.nan)]), E.InputError,
     "parameters[0][0]"),
    # Counts that size an allocation are bounded in the core (found by a new-user test: a
    # billion draws panicked on allocation, a billion load cases aborted the process).
    ("diagnose-draws-huge", lambda: fj.diagnose(CUBE, fj.simulate(CUBE, noise=0.05, seed=1), draws=10**9),
     E.InputError, "draws = 1000000000"),
    ("layout-cases-huge", lambda: CUBE.with_load_layout("both", cases=10**9), E.InputError, "cases"),
    ("identify-node-negative", lambda: fj.identify(CUBE, _rows(node=-7)), E.InputError, "readings[1]: node"),
    ("identify-value-nan", lambda: fj.identify(CUBE, _rows(value=float("nan"))), E.InputError, "readings[1]: value"),
    ("identify-value-text", lambda: fj.identify(CUBE, _rows(value="x")), E.InputError, "readings[1]: value"),
    ("identify-sigma-zero", lambda: fj.identify(CUBE, _rows(sigma=0.0)), E.InputError, "readings[1]: sigma"),
    ("identify-case-int", lambda: fj.identify(CUBE, _rows(case=3)), E.InputError, "readings[1]: case"),
    ("identify-value-overflow", lambda: fj.identify(CUBE, _rows(value=1e300)), E.NumericalError, "reading 1"),
    ("identify-max-iterations-negative", lambda: fj.identify(CUBE, _rows(), max_iterations=-1), E.InputError,
     "max_iterations"),
    ("identify-fixed-point-steps-negative", lambda: fj.identify(CUBE, _rows(), fixed_point_steps=-3), E.InputError,
     "fixed_point_steps"),
    ("identify-step-tol-nan", lambda: fj.identify(CUBE, _rows(), step_tol=float("nan")), E.InputError, "step_tol"),
    ("identify-schedule", lambda: fj.identify(CUBE, _rows(), schedule="fast"), E.InputError, "schedule 'fast'"),
    ("identify-covariance-asymmetric", lambda: fj.identify(CUBE, fj.Measurements(_rows().rows, _sym(36, 0.5))),
     E.MeasurementError, "V[0][1]"),
    ("identify-covariance-shape", lambda: fj.identify(CUBE, fj.Measurements(_rows().rows, np.eye(3))),
     E.MeasurementError, "3x3"),
    ("identify-initial-negative", lambda: fj.identify(CUBE, _rows(), initial=[-np.ones(9)]), E.JointError, "kx12"),
    ("deterministic-max-iterations-negative", lambda: fj.deterministic(CUBE, _rows(), max_iterations=-2),
     E.InputError, "max_iterations"),
    ("parameter-names-200", lambda: _core.parameter_names("uncoupled", 200), E.JointError, "200 branches"),
    ("parameter-names-kind", lambda: _core.parameter_names("rigid", 3), E.InputError,
     "joint model 'rigid' is not 'uncoupled', 'coupled' or 'full'"),
    ("parameter-names-huge", lambda: _core.parameter_names("coupled", 2**62), E.JointError, "branches"),
    ("parameter-names-zero", lambda: _core.parameter_names("coupled", 0), E.JointError, "at least 2"),
    ("parameter-names-negative", lambda: _core.parameter_names("coupled", -3), E.InputError, "n_branches = -3"),
    ("parameter-names-kind", lambda: _core.parameter_names("semi", 3), E.InputError, "semi"),
    ("reduced-stiffness-count", lambda: _core.reduced_stiffness("uncoupled", 3, np.ones(8)), E.JointError,
     "expected 9"),
    ("reduced-stiffness-negative", lambda: _core.reduced_stiffness("uncoupled", 3, -np.ones(9)), E.JointError, "kx12"),
    ("convert-n-negative", lambda: _core.convert_parameters("uncoupled", -1, np.ones(3), "coupled"), E.InputError,
     "n_branches"),
    ("convert-300", lambda: _core.convert_parameters("uncoupled", 300, np.ones(3), "coupled"), E.JointError, "300"),
    # (eye*1e308 vs eye*1e-308, issue 10 item 2, is representable and now answered correctly: src/compare.rs)
    ("mdse-flexibility-overflows", lambda: fj.mdse(np.eye(3) * 1e-320, np.eye(3)), E.NumericalError,
     "flexibility K^-1"),
    ("mdse-not-square", lambda: fj.mdse(np.ones((2, 3)), np.eye(2)), E.InputError, "complex stiffness matrix is 2x3"),
    ("mdse-asymmetric", lambda: fj.mdse(_sym(3, 0.5), np.eye(3)), E.InputError, "complex stiffness matrix is not sym"),
    ("mdse-empty", lambda: fj.mdse(np.zeros((0, 0)), np.zeros((0, 0))), E.InputError, "empty"),
    ("mdse-nan", lambda: fj.mdse(np.full((2, 2), np.nan), np.eye(2)), E.InputError, "K_complex[0, 0]"),
    ("mdse-flexibility-asymmetric", lambda: _core.mdse_flexibility(_sym(3, 0.5), np.eye(3)), E.InputError,
     "complex flexibility matrix is not symmetric"),
    ("dof-index-negative", lambda: CUBE.dof_index(-1, "ux"), E.InputError, "dof_index: node = -1"),
    ("joint-index-negative", lambda: CUBE.joint_dofs(-1), E.InputError, "joint index = -1"),
    ("joint-index-range", lambda: CUBE.joint_parameter_names(5), E.InputError, "joint index 5"),
    ("condense-negative", lambda: CUBE.condense([-1]), E.InputError, "retained[0] = -1"),
    ("flexibility-negative", lambda: CUBE.flexibility([-5]), E.InputError, "loaded[0] = -5"),
    ("write-case-hash", lambda: fj.Measurements([("#1", *ROW[1:])]).to_csv(), E.InputError, "reading 0"),
    ("write-case-comma", lambda: fj.Measurements([("a,b", *ROW[1:])]).to_csv(), E.InputError, "comma"),
    ("write-value-inf", lambda: fj.Measurements([(*ROW[:4], float("inf"), 0.1)]).to_csv(), E.InputError, "value"),
    ("write-json-nan", lambda: __import__("flexjoint._files").\
        _files.dumps_json({"a": [1.0, float("nan")]}, "doc"), E.NumericalError, "a[1]"),
    ("read-result-no-joints", lambda: fj.compare.read_result({"x": 1}), E.FileFormatError, "missing key 'joints'"),
    ("read-result-bad-model", lambda: fj.compare.read_result({"joints": {"J": {"model": "x", "parameters": {}}}}),
     E.FileFormatError, "joints.J.model"),
    ("read-result-count", lambda: fj.compare.read_result(
        {"joints": {"J": {"model": "uncoupled", "parameters": {"a": {"value": 1.0}}}}}), E.FileFormatError,
     "joints.J.parameters"),
    ("read-result-nan", lambda: fj.compare.read_result({"joints": {"J": {"model": "uncoupled", "parameters": {
        n: {"value": float("nan")} for n in _core.parameter_names("uncoupled", 2)}}}}), E.FileFormatError, "value"),
    ("read-csv-missing", lambda: fj.read_csv("/nonexistent/m.csv"), E.FileError, "/nonexistent/m.csv"),
    ("load-missing", lambda: fj.load("/nonexistent/model.json"), E.FileError, "/nonexistent/model.json"),
    ("example-unknown", lambda: fj.example("truck"), E.InputError, "truck"),
    # issue 25 item 13: a package error naming the argument, never TypeError / AttributeError / KeyError
    ("load-int", lambda: fj.load(123), E.InputError, "model: expected a model file path"),
    ("study-none", lambda: fj.study(None), E.StudyError, "spec: expected a SPEC.toml path or a parsed mapping"),
    ("study-progress", lambda: fj.study({"kind": "coverage", "output": "x.jsonl", "seeds": [1],
                                         "model": {"source": "cube"}}, progress=3, scheduler="sync"),
     E.StudyError, "progress = 3"),
    ("result-json-empty", lambda: fj.result_json(CUBE, {}), E.InputError, "result: missing key(s) names"),
    # a container that holds itself: a named error, not a stack overflow of the core's reader
    ("result-json-cyclic", lambda: fj.result_json(CUBE, _cyclic()),
     E.InputError, "nested deeper than 64 levels"),
    ("result-json-list", lambda: fj.result_json(CUBE, [1]), E.InputError, "result: expected the dict"),
    ("result-json-model", lambda: fj.result_json("cube", {}), E.InputError, "model: expected a flexjoint.Model"),
    ("result-json-nan-std", lambda: fj.result_json(CUBE, _fit_with("std", 0, float("nan"))), E.InputError,
     "result.std[0]: the non-finite value NaN"),
    ("result-json-inf-chi2", lambda: fj.result_json(CUBE, _fit_with("chi2", None, float("inf"))), E.InputError,
     "result.chi2: the non-finite value inf"),
    ("export-result-list", lambda: fj.interop.export(CUBE, "json", [1]), E.FileFormatError,
     "expected a JSON object, found list"),
    ("from-bdf-none", lambda: fj.interop.from_bdf(None), E.InputError, "path_or_text: expected"),
    ("from-bdf-source", lambda: fj.interop.from_bdf(DECK, source=5), E.InputError, "source = 5"),
    ("from-bdf-joints-list", lambda: fj.interop.from_bdf(DECK, joints=[2]), E.InputError, "joints = [2]"),
    ("from-bdf-joints-zero", lambda: fj.interop.from_bdf(DECK, joints={2: 0.0}), E.InputError, "joints[2] = 0.0"),
    ("from-bdf-joints-text", lambda: fj.interop.from_bdf(DECK, joints={2: "5e4"}), E.InputError, "joints[2] = '5e4'"),
    ("from-bdf-joints-key", lambda: fj.interop.from_bdf(DECK, joints={"a": 1.0}), E.InputError, "key 'a'"),
    ("from-bdf-ignore-str", lambda: fj.interop.from_bdf(DECK, ignore="CQUAD4"), E.InputError, "ignore = 'CQUAD4'"),
    ("from-bdf-ignore-int", lambda: fj.interop.from_bdf(DECK, ignore=5), E.InputError, "ignore = 5"),
    ("from-bdf-ignore-item", lambda: fj.interop.from_bdf(DECK, ignore=[5]), E.InputError, "ignore: 5"),
    ("diagnose-option-text", lambda: fj.diagnose(CUBE, _rows(), max_refits="abc"), E.InputError,
     "option max_refits must be a number"),
    ("identify-not-measurements", lambda: fj.identify(CUBE, [1, 2, 3]), E.MeasurementError,
     "measurements: expected flexjoint.Measurements"),
    ("deterministic-not-measurements", lambda: fj.deterministic(CUBE, None), E.MeasurementError,
     "got NoneType"),
    ("diagnose-not-measurements", lambda: fj.diagnose(CUBE, "meas.csv"), E.MeasurementError, "got str"),
    # found by a new-user test: PyO3's TypeError / ValueError, an AttributeError, and a bool or a
    # string read as a number
    ("simulate-noise-text", lambda: fj.simulate(CUBE, noise="5%"), E.InputError, "noise must be a number, got str"),
    ("simulate-floor-text", lambda: fj.simulate(CUBE, floor="1e-9"), E.InputError,
     "floor must be a number or a pair (translations in m, rotations in rad), got the string 1e-9"),
    ("simulate-floor-numpy-bool", lambda: fj.simulate(CUBE, floor=np.True_), E.InputError,
     "floor must be a number, got the bool"),
    ("simulate-floor-triple", lambda: fj.simulate(CUBE, floor=(1, 2, 3)), E.InputError, "floor must be a pair"),
    ("simulate-averaging-text", lambda: fj.simulate(CUBE, averaging="3,0.001"), E.InputError,
     "averaging must be a sequence"),
    ("simulate-averaging-spacing", lambda: fj.simulate(CUBE, averaging=(3, "1mm")), E.InputError,
     "averaging spacing must be a number"),
    ("simulate-bias-bool", lambda: fj.simulate(CUBE, bias=True), E.InputError, "bias must be a number, got the bool"),
    ("simulate-sensors-none", lambda: fj.simulate(CUBE, None), E.InputError, "sensors must be a sequence"),
    ("write-csv-list", lambda: fj.write_csv([1, 2], "never-written.csv"), E.MeasurementError,
     "write_csv: expected flexjoint.Measurements"),
    ("prior-factor-bool", lambda: fj.identify(CUBE, _rows(), prior={"factor": True}), E.InputError,
     "prior factor must be a number, got bool"),
    ("prior-factor-text", lambda: fj.identify(CUBE, _rows(), prior={"factor": "2"}), E.InputError,
     "prior factor must be a number, got str"),
]


# ---------------------------------------------------------------------------------------------
# Nastran decks (issue 25 item 12, the rest): a CBUSH with a length, OFFT, MAT1, GRAV; (id, deck
# text edit of BUSH, class, message text). Each a FileFormatError naming the card and its line.

BUSH = """SOL 101
CEND
SPC = 1
SUBCASE 1
  LOAD = 1
BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,3,,1.2,0.,0.
GRID,4,,2.2,0.,0.
MAT1,1,2.+11,8.+10
PBAR,1,1,4.-4,2.-8,2.-8,5.-8
CBAR,1,1,1,2,0.,0.,1.
CBAR,2,1,3,4,0.,0.,1.
PBUSH,7,K,1.+6,2.+6,3.+6,4.+4,5.+4,6.+4
CBUSH,5,7,2,3,0.,1.,0.
SPC1,1,123456,1
FORCE,1,4,,1.0,0.,1.,0.
ENDDATA
"""


def _edit(old, new):
    assert old in BUSH, old
    return BUSH.replace(old, new)


DECKS = [
    ("cbush-ocid", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3,0.,1.,0.\n,.5,0,.1,0.,0."), "CBUSH 5: OCID 0"),
    ("cbush-s-above-1", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3,0.,1.,0.\n,1.5"), "S = 1.5 is outside [0, 1]"),
    ("cbush-s-negative", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3,0.,1.,0.\n,-.1"), "S = -.1 is outside"),
    ("cbush-no-axes", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3"), "neither CID nor GO/X1-X3"),
    ("cbush-v-parallel", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3,1.,0.,0."), "parallel to GA-GB"),
    ("cbush-g0-missing", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3,99"), "GRID 99 is not in the deck"),
    ("cbush-cid-missing", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3,,,,8"), "coordinate system 8 is not in"),
    ("cbush-no-translation", _edit("PBUSH,7,K,1.+6,2.+6,3.+6", "PBUSH,7,K,1.+6,0.,3.+6"),
     "no translational stiffness along basic axis y"),
    ("cbush-pbush-missing", _edit("CBUSH,5,7,", "CBUSH,5,8,"), "names PBUSH 8, which the deck does not have"),
    ("cbush-end-no-bar", _edit("CBAR,2,1,3,4,0.,0.,1.", "CBAR,2,1,4,1,0.,0.,1."), "GRID 3 carries 0 bars"),
    ("cbush-both-ends-one-bar", _edit("CBAR,2,1,3,4,0.,0.,1.", "CBAR,2,1,3,4,0.,0.,1.\nCBAR,3,1,2,3,0.,0.,1."),
     "GRID 2 carries 2 bars"),
    ("cbush-chain", _edit("CBUSH,5,7,2,3,0.,1.,0.", "CBUSH,5,7,2,3,0.,1.,0.\nCBUSH,6,7,3,4,0.,1.,0."),
     "GRID 3 is an end of CBUSH 5 too"),
    ("cbush-force-at-end", _edit("FORCE,1,4,", "FORCE,1,2,"), "FORCE at GRID 2, an end of CBUSH 5"),
    ("cbush-spc-at-end", _edit("SPC1,1,123456,1", "SPC1,1,123456,1,3"), "fixed at GRID 3, an end of CBUSH 5"),
    ("offt-letter", _edit("CBAR,1,1,1,2,0.,0.,1.", "CBAR,1,1,1,2,0.,0.,1.,GGX"), "OFFT GGX is not an offset code"),
    ("offt-first-o", _edit("CBAR,1,1,1,2,0.,0.,1.", "CBAR,1,1,1,2,0.,0.,1.,OGG"), "OFFT OGG is not an offset code"),
    ("offt-o-off-joint", _edit("CBAR,1,1,1,2,0.,0.,1.", "CBAR,1,1,1,2,0.,0.,1.,GOG\n,,,.1,0.,0."),
     "an offset at GRID 1, which is not a joint GRID"),
    ("mat1-e-only", _edit("MAT1,1,2.+11,8.+10", "MAT1,1,2.+11"), "gives E only: Nastran then sets G = 0"),
    ("mat1-g-only", _edit("MAT1,1,2.+11,8.+10", "MAT1,1,,8.+10"), "gives G only: Nastran then sets E = 0"),
    ("mat1-none", _edit("MAT1,1,2.+11,8.+10", "MAT1,1,,,,7800."), "gives none of E, G and NU"),
    ("mat1-g-zero", _edit("MAT1,1,2.+11,8.+10", "MAT1,1,2.+11,0."), "G = 0.: flexjoint's beams need E and G above 0"),
    ("mat1-e-negative", _edit("MAT1,1,2.+11,8.+10", "MAT1,1,-2.+11,,.3"), "E = -2.+11"),
    ("mat1-nu-half-plus", _edit("MAT1,1,2.+11,8.+10", "MAT1,1,2.+11,,.51"), "NU = .51 is outside (-1, 0.5]"),
    ("grav-selected", _edit("FORCE,1,4,,1.0,0.,1.,0.", "GRAV,1,,9.81,0.,0.,-1."),
     "LOAD = 1 is gravity (GRAV 1): a gravity load is not imported"),
    ("grav-in-load", _edit("FORCE,1,4,,1.0,0.,1.,0.", "FORCE,2,4,,1.0,0.,1.,0.\nGRAV,3,,9.81,0.,0.,-1.\n"
                                                   "LOAD,1,1.,1.,2,1.,3"), "LOAD = 1 is gravity (GRAV 3)"),
    ("grav-unselected", _edit("FORCE,1,4,,1.0,0.,1.,0.", "FORCE,1,4,,1.0,0.,1.,0.\nGRAV,9,,9.81,0.,0.,-1."),
     "GRAV set(s) 9 (GRAV 9): a gravity load is not imported"),
    ("grdset-seid", _edit("BEGIN BULK", "BEGIN BULK\nGRDSET,,,,,,,,3"), "GRDSET: SEID 3: superelements"),
    ("grdset-ps", _edit("BEGIN BULK", "BEGIN BULK\nGRDSET,,,,,,,7"), "(with GRDSET, line 7): GRID 1: PS '7'"),
    ("baror", _edit("BEGIN BULK", "BEGIN BULK\nBAROR,,2,,,0.,0.,1."), "BAROR  (line 7)"),
    ("suport", _edit("SPC1,1,123456,1", "SPC1,1,123456,1\nSUPORT,4,2"), "SUPORT 4 (line"),
    ("param-inrel", _edit("BEGIN BULK", "BEGIN BULK\nPARAM,INREL,-1"), "PARAM INREL -1: inertia relief is not imported"),
]


@pytest.mark.parametrize("case", DECKS, ids=[c[0] for c in DECKS])
def test_nastran_deck(case):
    _, text, want = case
    with pytest.raises(E.FileFormatError) as exc:
        fj.interop.from_bdf(text)
    assert want in str(exc.value), str(exc.value)
    assert "line" in str(exc.value), str(exc.value)


def test_nastran_deck_base_imports():
    """The catalogue's base deck itself imports (so each entry's error is its edit's)."""
    m, _ = fj.interop.from_bdf(BUSH)
    assert m.joint_ids == ["J2"]


@pytest.mark.parametrize("case", PY, ids=[c[0] for c in PY])
def test_python_argument(case):
    _, call, cls, text = case
    with pytest.raises(cls) as exc:
        call()
    assert text in str(exc.value), str(exc.value)


def test_catalogue_size():
    n = len(MODEL) + len(CSV) + len(COV) + len(CLI) + len(PY) + len(DECKS)
    assert n >= 100 and min(len(MODEL), len(CSV), len(COV), len(CLI), len(PY)) >= 10, n
