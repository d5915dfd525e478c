"""Typing (issue 26): the README's Python examples, put in one file, pass `mypy --strict`
against the package's stubs (`python/flexjoint/_core.pyi`, `py.typed`), and
`python -m mypy.stubtest flexjoint._core` finds the hand-written stub true to the native
module (stub-only aliases allowlisted in .ci/stubtest-allowlist.txt)."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# Names the README's examples use as placeholders for the reader's own.
PRELUDE = "import flexjoint as fj\n\nmodel = fj.example(\"car\")\n"


def readme_examples() -> str:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"), re.DOTALL)
    assert len(blocks) >= 4
    return PRELUDE + "\n".join(blocks)


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", *args], check=False, capture_output=True, text=True, cwd=cwd)


def test_the_readme_examples_pass_mypy_strict(tmp_path):
    (tmp_path / "readme_examples.py").write_text(readme_examples(), encoding="utf-8")
    r = _run("mypy", "--strict", "--no-incremental", "readme_examples.py", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_stub_matches_the_native_module(tmp_path):
    r = _run("mypy.stubtest", "flexjoint._core", "--allowlist", str(ROOT / ".ci" / "stubtest-allowlist.txt"),
             cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr


# The dict results typed in the stub (TypedDicts of python/flexjoint/_core.pyi): mypy --strict
# knows their keys and value types, and refuses a key they do not have.
TYPED_USE = '''
from typing import assert_type

import flexjoint as fj
from flexjoint._core import DiagnosisReport, IdentifyResult, MdseLevel, Model, ResultDocument

cube = fj.example("cube")
meas = fj.simulate(cube, "joint", seed=1)
res = fj.identify(cube, meas)
assert_type(res, IdentifyResult)
chi2: float = res["chi2"]
names: list[str] = res["names"]
restarts: int = res.get("restarts", 0)
doc = fj.result_json(cube, res)
assert_type(doc, ResultDocument)
assert_type(doc["joints"]["J7"]["parameters"]["kx12"]["std"], float | None)
rep = fj.diagnose(cube, meas)
assert_type(rep, DiagnosisReport)
status: str = rep["verdict"]["status"]
final: float = rep["shrinkage"]["chi2_final"]
adapted: Model | None = rep["adapted_model"]
level = fj.joint_level(doc, doc, model=cube)
assert_type(level, MdseLevel)
relative: float = level["relative_difference"]
fj.report(cube, rep, "report.html")
'''

TYPED_MISUSE = '''
import flexjoint as fj

cube = fj.example("cube")
meas = fj.simulate(cube, "joint", seed=1)
res = fj.identify(cube, meas)
print(res["chi_2"])
rep = fj.diagnose(cube, meas)
count: int = rep["verdict"]["status"]
'''


def test_the_results_are_typed_dicts_under_mypy_strict(tmp_path):
    (tmp_path / "use.py").write_text(TYPED_USE, encoding="utf-8")
    (tmp_path / "misuse.py").write_text(TYPED_MISUSE, encoding="utf-8")
    r = _run("mypy", "--strict", "--no-incremental", "use.py", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    r = _run("mypy", "--strict", "--no-incremental", "misuse.py", cwd=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'TypedDict "IdentifyResult" has no key "chi_2"' in r.stdout, r.stdout
    assert 'Incompatible types in assignment (expression has type "str", variable has type "int")' in r.stdout


def _typed_dict_keys(name: str) -> tuple[set[str], set[str]]:
    """The required and all keys of the stub's TypedDict `name`."""
    import ast

    tree = ast.parse((ROOT / "python" / "flexjoint" / "_core.pyi").read_text(encoding="utf-8"))
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)
    required, every = set(), set()
    for st in cls.body:
        if isinstance(st, ast.AnnAssign):
            every.add(st.target.id)
            if not ast.unparse(st.annotation).startswith("NotRequired["):
                required.add(st.target.id)
    return required, every


def _conforms(d, name: str) -> None:
    required, every = _typed_dict_keys(name)
    assert required <= set(d) <= every, (name, sorted(required - set(d)), sorted(set(d) - every))


def test_the_typed_dicts_have_the_keys_of_the_results():
    """The stub's keys against the dicts the functions return: every required key present, no
    key the stub does not name (the estimator's, the rigid-zone and the full joint's results,
    RESULT.json, the diagnosis report, both MDSE levels)."""
    import flexjoint as fj

    cube = fj.example("cube").with_load_layout("away", cases=8, seed=1)
    meas = fj.simulate(cube, "away", seed=2)
    res = fj.identify(cube, meas)
    _conforms(res, "IdentifyResult")
    _conforms(fj.identify(fj.with_joint_model(cube, "rigid-zone"), meas), "IdentifyResult")
    # the full joint's path on the cube (tests/python/test_rough_edges.py): far nodes, 20 cases
    full = fj.with_joint_model(fj.example("cube").with_load_layout("away", cases=20, seed=1), "full")
    far = [(n, None, d) for n in (2, 3, 4, 5, 6, 8) for d in ("ux", "uy", "uz", "rx", "ry", "rz")]
    fres = fj.identify(full, fj.simulate(full, far, seed=1))
    _conforms(fres, "IdentifyResult")
    _conforms(fres["compliance"], "ComplianceEntries")
    coupled = fj.with_joint_model(cube, "coupled")
    a = fj.result_json(coupled, fj.identify(coupled, meas))
    b = fj.result_json(cube, res)
    for doc in (a, b, fj.result_json(full, fres)):
        _conforms(doc, "ResultDocument")
        for j in doc["joints"].values():
            _conforms(j, "ResultJoint")
            for p in j["parameters"].values():
                _conforms(p, "ParameterEntry")
    _conforms(fj.joint_level(a, b, model=cube), "MdseLevel")
    _conforms(fj.assembly_level(cube, a, b), "MdseLevel")
    rep = fj.diagnose(cube, meas, draws=200, max_steps=1, loo=False)
    _conforms(rep, "DiagnosisReport")
    _conforms(rep["verdict"], "Verdict")
    _conforms(rep["shrinkage"], "Shrinkage")
