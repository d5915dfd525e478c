"""The user's surface (issue 11): streams of every CLI command, the covariance sidecar of
write_csv, error messages that name the file or flag, shapes and names of parameters, poorly
determined parameters, sensor sets, info, help, reproduce without matplotlib, the HTML caption,
the top-level comparison API."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import cli


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flexjoint.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600, check=False, cwd=cwd)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("surface")
    r = _run("simulate", "cube", "--noise", "0.05", "--seed", "1", "--cases", "10", "--out", d / "meas.csv")
    assert r.returncode == 0, r.stderr
    for kind in ("coupled", "uncoupled"):
        r = _run("identify", "cube", d / "meas.csv", "--joint-model", kind, "--out", d / f"{kind}.json")
        assert r.returncode == 0, r.stderr
    return d


# --- item 2: machine output on stdout (or --out), human text on stderr, every command ---------

def test_every_command_keeps_stdout_for_machine_output(data, tmp_path):
    d = data
    r = _run("info", "cube", "--json")
    assert r.returncode == 0 and json.loads(r.stdout)["name"] and r.stderr == ""
    r = _run("info", "cube")
    assert r.returncode == 0 and r.stdout.startswith("model ") and r.stderr == ""
    r = _run("solve", "cube", "--sensors", "joint")
    assert r.returncode == 0 and r.stdout.splitlines()[0] == "case,node,branch,dof,value,sigma" and r.stderr == ""
    r = _run("solve", "cube", "--out", tmp_path / "resp.csv")
    assert r.returncode == 0 and r.stdout == "" and "wrote" in r.stderr
    r = _run("export", "cube")
    assert r.returncode == 0 and json.loads(r.stdout)["format"] == "flexjoint.model/1"
    r = _run("export", "car", "--out", tmp_path / "car.json")
    assert r.returncode == 0 and r.stdout == "" and "wrote" in r.stderr
    r = _run("simulate", "cube", "--cases", "3", "--out", tmp_path / "m.csv")
    assert r.returncode == 0 and r.stdout == "" and "wrote" in r.stderr and "m.cov.csv" in r.stderr
    # identify: RESULT.json on stdout without --out; the table and notes on stderr
    r = _run("identify", "cube", d / "meas.csv")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["converged"] and "note: covariance V_m from" in r.stderr and "chi2 =" in r.stderr
    r = _run("identify", "cube", d / "meas.csv", "--joint-model", "coupled", "--out", tmp_path / "c.json")
    assert r.returncode == 0 and r.stdout == "" and "coupled model" in r.stderr and "poorly determined" in r.stderr
    # compare piped into json.tool (the reproduction)
    cmd = (f"{sys.executable} -m flexjoint.cli compare cube {d / 'coupled.json'} {d / 'uncoupled.json'} | "
           f"{sys.executable} -m json.tool")
    p = subprocess.run(cmd, shell=True, capture_output=True, text=True, check=False, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["level"] == "joint" and "MDSE (joint level)" in p.stderr
    r = _run("compare", "cube", d / "coupled.json", d / "uncoupled.json", "--level", "assembly", "--out",
             tmp_path / "cmp.json")
    assert r.returncode == 0 and r.stdout == "" and json.loads((tmp_path / "cmp.json").read_text())["level"] == \
        "assembly"
    r = _run("diagnose", "cube", d / "meas.csv", "--draws", "100", "--no-loo")
    assert r.returncode == 0, r.stderr
    assert "verdict" in json.loads(r.stdout) and "gap detected" in r.stderr
    r = _run("demo")
    assert r.returncode == 0 and "identification" in r.stdout
    r = _run("reproduce", "cube", "--fast", "--out", tmp_path / "rep")
    assert r.returncode == 0 and r.stdout == "" and "wrote" in r.stderr


# --- item 1: write_csv writes the sidecar by default; read_csv notes the fallback -------------

def test_write_csv_writes_the_covariance_by_default_and_reads_back_the_same_fit(tmp_path):
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", noise=0.05, seed=1, cases=10)
    assert fj.write_csv(meas, tmp_path / "m.csv") == str(tmp_path / "m.cov.csv")
    back = fj.read_csv(str(tmp_path / "m.csv"))
    assert back.covariance_source == str(tmp_path / "m.cov.csv") and back.notes == []
    a, b = fj.identify(cube, meas), fj.identify(cube, back)
    assert b["chi2"] == pytest.approx(a["chi2"], rel=1e-9)
    assert np.allclose(b["std"], a["std"], rtol=1e-8)
    # the same file as the CLI writes
    r = _run("simulate", "cube", "--noise", "0.05", "--seed", "1", "--cases", "10", "--out", tmp_path / "c.csv")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "c.csv").read_text() == (tmp_path / "m.csv").read_text()
    assert (tmp_path / "c.cov.csv").read_text().splitlines()[1:] == (tmp_path / "m.cov.csv").read_text().splitlines()[1:]
    # no sidecar on request; then the reader notes its fallback, and identify carries the note
    assert fj.write_csv(meas, tmp_path / "n.csv", covariance=None) is None
    assert not (tmp_path / "n.cov.csv").exists()
    diag = fj.read_csv(str(tmp_path / "n.csv"))
    assert diag.V_m is None and len(diag.notes) == 1 and "n.cov.csv" in diag.notes[0] and "diagonal" in diag.notes[0]
    res = fj.identify(cube, diag)
    assert res["notes"][0] == diag.notes[0]
    assert "diagonal" in fj.result_json(cube, res)["notes"][0]
    # the core puts them first in the zone fit's and the diagnosis' notes too
    assert fj.identify_zone(fj.with_joint_model(cube, "rigid-zone"), diag)["notes"][0] == diag.notes[0]
    assert fj.diagnose(cube, diag, draws=200, loo=False)["notes"][0] == diag.notes[0]
    zoned = fj.diagnose(cube, diag, draws=200, loo=False, baseline="rigid-zone")["notes"]
    # once, after the baseline's: the zone fit no longer repeats it as "baseline: ..."
    assert "held fixed" in zoned[0] and zoned.count(diag.notes[0]) == 1
    assert not any(diag.notes[0] in n for n in zoned if n.startswith("baseline: "))


def test_write_csv_without_correlations_writes_no_sidecar_and_removes_its_own_stale_one(tmp_path):
    cube = fj.example("cube")
    fj.write_csv(fj.simulate(cube, "joint", cases=3), tmp_path / "m.csv")
    assert (tmp_path / "m.cov.csv").exists()
    absolute = fj.simulate(cube, "joint", cases=3, reference=False)  # diagonal V_m: the sigma column says it all
    assert fj.write_csv(absolute, tmp_path / "m.csv") is None
    assert not (tmp_path / "m.cov.csv").exists()
    assert fj.read_csv(str(tmp_path / "m.csv")).V_m is None
    (tmp_path / "m.cov.csv").write_text("1,0\n0,1\n")  # not flexjoint's: left alone
    fj.write_csv(absolute, tmp_path / "m.csv")
    assert (tmp_path / "m.cov.csv").read_text() == "1,0\n0,1\n"


# --- item 4: errors that name the file, the flag, the examples ------------------------------

def test_errors_name_the_file_the_flag_and_the_examples(data):
    r = _run("compare", "cube", data / "meas.csv", data / "uncoupled.json")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "meas.csv" in r.stderr and "RESULT_A" in r.stderr and "readings CSV" in r.stderr
    r = _run("info", "truck")
    assert r.returncode == 2 and "'truck'" in r.stderr and "cube, car" in r.stderr
    with pytest.raises(fj.FileError, match="examples: cube, car"):
        fj.load("truck")
    r = _run("identify", "cube", data / "meas.csv", "--initial", "0")
    assert r.returncode == 2 and "--initial" in r.stderr and "positive" in r.stderr and "Traceback" not in r.stderr


# --- item 8: shapes and names ------------------------------------------------------------------

def test_initial_takes_the_flat_values_a_mapping_or_arrays_per_joint():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", seed=3, cases=10)
    res = fj.identify(cube, meas)
    again = fj.identify(cube, meas, initial=res["values"], schedule="newton")
    assert again["iterations"] <= 2 and np.allclose(again["values"], res["values"], rtol=1e-6)
    by_id = fj.identify(cube, meas, initial={"J7": 1.5 * cube.nominal_parameters()[0]})
    assert np.allclose(by_id["values"], res["values"], rtol=1e-6)
    assert np.allclose(fj.identify(cube, meas, initial=list(res["values"]))["values"], res["values"], rtol=1e-6)
    with pytest.raises(fj.InputError, match="initial: a flat parameter vector of 4 values; expected 9"):
        fj.identify(cube, meas, initial=res["values"][:4])
    with pytest.raises(fj.InputError, match="no joint 'J9'"):
        fj.identify(cube, meas, initial={"J9": np.ones(9)})
    sol = fj.solve(cube, res["values"])
    assert np.allclose(sol["displacements"], fj.solve(cube, [res["values"]])["displacements"])


def test_joint_methods_take_the_joint_id_or_index():
    cube = fj.example("cube")
    assert cube.joint_parameter_names("J7") == cube.joint_parameter_names(0)
    # qualified: the names results and priors use (the identification's own, here)
    meas = fj.simulate(cube, "joint", noise=0.01, seed=3, cases=4)
    names = cube.joint_parameter_names("J7", qualified=True)
    assert names == fj.identify(cube, meas)["names"]
    assert names == ["J7." + n for n in cube.joint_parameter_names("J7")]
    assert cube.joint_dofs("J7") == cube.joint_dofs(0)
    assert np.array_equal(cube.joint_G("J7"), cube.joint_G(0))
    k = cube.nominal_parameters()[0]
    assert np.array_equal(cube.joint_stiffness("J7", k), cube.joint_stiffness(0, k))
    with pytest.raises(fj.InputError, match="no joint 'J8' \\(joints: J7\\)"):
        cube.joint_dofs("J8")
    with pytest.raises(fj.InputError, match="joint id"):
        cube.joint_dofs(1.5)


def test_result_json_names_the_parameters_as_python_does(data):
    doc = json.loads((data / "uncoupled.json").read_text())
    res = fj.identify(fj.example("cube"), fj.read_csv(str(data / "meas.csv")))
    assert doc["names"] == list(res["names"]) == doc["parameter_order"]  # the old key kept, an alias


# --- item 9: poorly determined parameters are flagged ------------------------------------------

def test_poorly_determined_parameters_are_flagged(data):
    c = json.loads((data / "coupled.json").read_text())
    u = json.loads((data / "uncoupled.json").read_text())
    assert c["converged"] and c["poorly_determined"]
    assert any(n.startswith("poorly determined") for n in c["notes"])
    for name in c["poorly_determined"]:
        jid, p = name.split(".")
        assert c["joints"][jid]["parameters"][p]["poorly_determined"] is True
    assert "J7.k11" not in c["poorly_determined"]  # a diagonal stiffness, well determined
    assert u["poorly_determined"] == [] and not any("poorly" in n for n in u["notes"])
    assert not any("poorly_determined" in p for p in u["joints"]["J7"]["parameters"].values())


# --- item 5: the 'all' sensor set everywhere ----------------------------------------------------

def test_sensors_all_works_in_solve_simulate_and_python(tmp_path):
    cube = fj.example("cube")
    assert cube.sensor_set("all") == cube.sensor_set("away")
    assert len(fj.simulate(cube, "all", cases=2).rows) == 2 * len(cube.sensor_set("away"))
    r = _run("solve", "cube", "--sensors", "all")
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.splitlines()) == 1 + len(cube.case_names) * len(cube.sensor_set("away"))
    r = _run("solve", "cube", "--sensors", "nope")
    assert r.returncode == 2 and "joint" in r.stderr and "all" in r.stderr


# --- item 6: info --json holds what the text and fj.info() hold --------------------------------

def test_info_json_is_fj_info():
    r = _run("info", "car", "--json")
    assert json.loads(r.stdout) == fj.info(fj.example("car"))
    doc = json.loads(r.stdout)
    assert doc["name"] and doc["free_dofs"] > 0 and doc["sensor_sets"] and doc["joints"][0]["names"]


# --- item 7: help and --version --------------------------------------------------------------

def test_help_shows_real_defaults_once_and_every_argument_has_help():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, sp in sub.choices.items():
        text = sp.format_help()
        assert "(default: None)" not in text and "(default: False)" not in text, name
        fmt = sp.formatter_class(prog="x")
        for a in sp._actions:
            assert a.help, (name, a.dest)
            shown = fmt._get_help_string(a)
            assert not ("default" in a.help and shown != a.help), (name, a.dest)  # never stated twice
            if a.required:
                assert "(default:" not in shown, (name, a.dest)
    assert "(default: 0.05)" in sub.choices["simulate"].format_help()
    rep = sub.choices["reproduce"].format_help()
    assert all(s in rep for s in ("cube", "bias", "car", "coupling", "coverage", "causes", 'flexjoint[plot]'))
    assert "identify cube meas.csv --joint-model coupled" in sub.choices["compare"].format_help()
    r = _run("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"flexjoint {fj.__version__}"


# --- item 3: compare's inputs ------------------------------------------------------------------

def test_compare_refuses_swapped_inputs_and_names_the_models(data):
    r = _run("compare", "cube", data / "uncoupled.json", data / "coupled.json")
    assert r.returncode == 2 and "swap" in r.stderr and "uncoupled.json" in r.stderr
    r = _run("compare", "cube", data / "coupled.json", data / "uncoupled.json")
    assert "coupled (coupled.json)" in r.stderr and "uncoupled (uncoupled.json)" in r.stderr
    assert "complex" not in r.stderr.split("\n", 1)[1].split("N*m")[0].replace("1/2", "")


# --- item 10: reproduce without matplotlib --------------------------------------------------

def test_reproduce_without_matplotlib_writes_the_tables_and_says_how_to_get_figures(tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from flexjoint import cli\n"
            f"sys.exit(cli.main(['reproduce', 'cube', '--fast', '--out', {str(tmp_path)!r}]))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=600)
    assert r.returncode == 0, r.stderr
    files = os.listdir(tmp_path)
    assert "cube_table2.md" in files and "cube.json" in files and not any(f.endswith(".png") for f in files)
    assert 'pip install "flexjoint[plot]"' in r.stderr
    assert "cube_fig4.png` not drawn" in (tmp_path / "cube.md").read_text()


# --- item 11: the frame picture's caption is text under it, not clipped inside the SVG -------------

def test_report_caption_is_html_text_after_the_view():
    """The 3-D view's caption (colour meaning, markers) is HTML text under the canvas, not drawn
    into it (the old SVG clipped a long caption at its edge)."""
    cube = fj.example("cube")
    rep = fj.diagnose(cube, fj.simulate(cube, "joint", seed=1, cases=5), draws=100, loo=False)
    page = fj.report_html(cube, rep)
    assert page.index("<canvas id='fj-view'") < page.index("Member colour: the localization statistic")


# --- item 12: comparison at the top level and in help(flexjoint) ---------------------------------

def test_comparison_is_top_level_and_documented(data):
    assert "joint_level" in fj.__all__ and "assembly_level" in fj.__all__
    assert "comparison" in fj.__doc__.lower() or "compare" in fj.__doc__.lower()
    cube = fj.example("cube")
    a, b = (json.loads((data / f"{k}.json").read_text()) for k in ("coupled", "uncoupled"))
    j = fj.joint_level(a, b, model=cube)
    assert j["energy_complex"] > 0 and j["joint"] == "J7"
    assert fj.joint_level(a, b, 3)["eigenvalue"] == j["eigenvalue"]
    assert fj.assembly_level(cube, a, b)["level"] == "assembly"


def test_readme_python_snippets_run(tmp_path, monkeypatch):
    import re
    from pathlib import Path

    readme = Path(__file__).parents[2] / "README.md"
    blocks = re.findall(r"```python\n(.*?)```", readme.read_text(encoding="utf-8"), re.DOTALL)
    assert len(blocks) >= 2 and "joint_level" in blocks[1]
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    for b in blocks[:2]:  # the identification and the comparison (the diagnosis one is slow)
        exec(compile(b, "README.md", "exec"), ns)  # noqa: S102 - the README's own code
    assert ns["res"]["converged"]


def test_a_bad_start_names_the_initial_argument():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", cases=3)
    with pytest.raises(fj.JointError, match="^initial: joint 'J7': parameter kx12 = 0"):
        fj.identify(cube, meas, initial=[np.zeros(9)])
    with pytest.raises(fj.JointError, match="^initial: "):
        fj.deterministic(cube, meas, initial=np.zeros(9))


def test_with_joint_model_takes_parameters_and_zones_by_joint_id():
    cube = fj.example("cube")
    k = cube.nominal_parameters()[0] * 2
    assert np.array_equal(fj.with_joint_model(cube, "uncoupled", {"J7": k}).nominal_parameters()[0], k)
    z = fj.with_joint_model(cube, "rigid-zone", zone={"J7": [0.01, 0.02, 0.03]})
    assert json.loads(z.to_json())["joints"][0]["zone"] == [0.01, 0.02, 0.03]


def test_the_core_owns_the_schedule_and_joint_model_names():
    """issue 27: the names come from Rust (``_core.SCHEDULES``, ``_core.JOINT_MODELS``); each is
    accepted where it is used, by the estimator, the CLI and the joint-model functions."""
    from flexjoint import _core

    meas = fj.simulate(fj.example("cube"), "joint", seed=2, cases=3)
    for name in _core.SCHEDULES:
        r = fj.identify(fj.example("cube"), meas, schedule=name)
        assert np.isfinite(r["chi2"]), name
    assert cli.build_parser().parse_args(["identify", "cube", "m.csv", "--schedule", _core.SCHEDULES[-1],
                                          "--out", "r.json"]).schedule == _core.SCHEDULES[-1]
    for kind in _core.JOINT_MODELS:
        assert len(_core.parameter_names(kind, 3)) > 0, kind


def test_the_core_owns_the_diagnosis_defaults():
    """issue 27: the diagnosis' defaults are stated once, in Rust (``DiagnoseOptions::default``,
    exported as ``fj.DIAGNOSE_DEFAULTS``): the Python function and the command line pass None
    through, the CLI's help shows the core's values, and the report's provenance records the
    values the core used, given or not."""
    import inspect

    from flexjoint import _core

    d = fj.DIAGNOSE_DEFAULTS
    assert d is _core.DIAGNOSE_DEFAULTS
    assert set(d) == {"alpha", "draws", "seed", "max_steps", "cluster_threshold", "loo"}
    sig = inspect.signature(fj.diagnose).parameters
    assert all(sig[k].default is None for k in d), {k: sig[k].default for k in d}
    sub = next(a for a in cli.build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    text = " ".join(sub.choices["diagnose"].format_help().split())
    assert f"(default {d['alpha']})" in text and f"(default {d['draws']})" in text, text
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", seed=3, cases=4)
    rep = fj.diagnose(cube, meas, draws=100, loo=False, families=["load_scale"], separators=0)
    used = rep["provenance"]["options"]
    assert used["draws"] == 100 and used["loo"] is False
    assert (used["alpha"], used["seed"], used["max_steps"], used["cluster_threshold"]) == (
        d["alpha"], d["seed"], d["max_steps"], d["cluster_threshold"])
    with pytest.raises(fj.InputError, match="alpha must be a number"):
        fj.diagnose(cube, meas, alpha="high", draws=100, loo=False)


def test_the_core_owns_the_design_defaults():
    """issue 27: the test design's defaults are stated once, in Rust (``design::Request::default``,
    whose serde defaults a Rust test ties to it), exported as ``fj.DESIGN_DEFAULTS``: the Python
    signatures take their defaults from it, the command line's help shows them, and a design
    with every default is the design of the core's defaults given explicitly."""
    import inspect

    from flexjoint import _core

    d = fj.DESIGN_DEFAULTS
    assert d is _core.DESIGN_DEFAULTS
    assert set(d) == {"sensors", "inclinometers", "cases", "goal", "criterion", "alpha", "noise", "floor", "target",
                      "search_budget"}
    assert (d["sensors"], d["inclinometers"], d["cases"], d["goal"], d["criterion"]) == (30, 3, 6, "identify", "D")
    assert (d["alpha"], d["noise"], tuple(d["floor"]), d["target"]) == (0.05, 0.05, (1e-6, 1e-5), 0.1)
    sig = inspect.signature(fj.design).parameters
    assert all(sig[k].default == d[k] for k in d), {k: (sig[k].default, d[k]) for k in d}
    for f in (fj.design_information, fj.design_effects):
        p = inspect.signature(f).parameters
        assert (p["noise"].default, p["floor"].default) == (d["noise"], d["floor"])
    sub = next(a for a in cli.build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    text = " ".join(sub.choices["design"].format_help().split())
    for k in ("sensors", "inclinometers", "cases", "alpha", "noise", "target"):
        assert f"(default: {d[k]})" in text, (k, text)
    assert "(default: 1e-06,1e-05)" in text, text
    cube = fj.example("cube")
    implicit = fj.design(cube, 6, 1, 2, search_budget=False)
    explicit = fj.design(cube, 6, 1, 2, goal="identify", criterion="D", noise=0.05, floor=(1e-6, 1e-5), target=0.1,
                         alpha=0.05, search_budget=False)
    assert implicit["channels"] == explicit["channels"] and implicit["cases"] == explicit["cases"]
    assert implicit["figures"] == explicit["figures"]


def test_the_core_owns_the_estimator_and_simulation_defaults():
    """issue 27: identify's and simulate's defaults are stated once, in Rust
    (``identify::Options::default``, ``simulate::SimulateOptions::default``), exported as
    ``fj.IDENTIFY_DEFAULTS`` and ``fj.SIMULATE_DEFAULTS``: the Python signatures pass None
    through, the command line takes its defaults from them, and a run with every default is the
    run with the paper's values (5% noise, three fixed-point steps) given explicitly."""
    import inspect

    from flexjoint import _core

    di, ds = fj.IDENTIFY_DEFAULTS, fj.SIMULATE_DEFAULTS
    assert di is _core.IDENTIFY_DEFAULTS and ds is _core.SIMULATE_DEFAULTS
    assert di == {"schedule": "combined", "fixed_point_steps": 3, "step_tol": 1e-9, "damped": True, "restarts": 2}
    assert ds == {"noise": 0.05, "weight_relative": 0.05, "seed": 0, "bias": 1.0, "reference": True}
    for f, d in ((fj.identify, di), (fj.simulate, ds)):
        sig = inspect.signature(f).parameters
        assert all(sig[k].default is None for k in d), {k: sig[k].default for k in d}
    sub = next(a for a in cli.build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    sim = sub.choices["simulate"]
    assert (sim.get_default("noise"), sim.get_default("seed"), sim.get_default("bias")) == (0.05, 0, 1.0)
    assert sub.choices["identify"].get_default("schedule") == "combined"
    assert fj.simulate.__globals__["HEADER"] == _core.READINGS_HEADER == "case,node,branch,dof,value,sigma"
    cube = fj.example("cube")
    a = fj.simulate(cube, seed=3)
    b = fj.simulate(cube, seed=3, noise=0.05, weight_relative=0.05, bias=1.0, reference=True)
    assert a.rows == b.rows and np.array_equal(np.asarray(a.V_m), np.asarray(b.V_m))
    assert fj.simulate(cube).rows == fj.simulate(cube, seed=0).rows
    r1 = fj.identify(cube, a)
    r2 = fj.identify(cube, a, schedule="combined", fixed_point_steps=3, step_tol=1e-9, damped=True, restarts=2)
    assert np.array_equal(r1["values"], r2["values"]) and r1["chi2"] == r2["chi2"]


def test_deterministic_takes_the_cores_iteration_limit():
    """issue 27: ``fj.deterministic(max_iterations=None)`` is the core's limit
    (``identify::default_max_iterations``: 100, 300 with a full joint), no longer a Python 100
    that overrode the full joint's 300; on the cube it is the same fit as an explicit 100."""
    import inspect

    assert inspect.signature(fj.deterministic).parameters["max_iterations"].default is None
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", seed=4, cases=4)
    a, b = fj.deterministic(cube, meas), fj.deterministic(cube, meas, max_iterations=100)
    assert a["iterations"] == b["iterations"] and np.array_equal(a["values"], b["values"])
