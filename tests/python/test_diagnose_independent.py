"""The diagnosis graded on data this project's diagnosis code did not make: the independent
generator (tests/python/independent/, OpenSeesPy truths, written without reading the diagnosis)
at seed 7, the set held out while the exact adaptation was developed (docs/diagnosis.md).

Measured there: top-1 23/25, in-cluster 25/25, localization 25/25 on the detectable
single-effect cases, 0 false alarms in 4 clean cases. The bounds below leave room for two more
misses each, so the test fails on a real regression, not on one borderline case."""

import json
import subprocess
import sys
from pathlib import Path

import flexjoint as fj
import openseespy.opensees  # noqa: F401  (the generator's peer: a test dependency, never skipped)
import pytest

GENERATOR = Path(__file__).parent / "independent" / "generate.py"


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    out = tmp_path_factory.mktemp("indep") / "main"
    subprocess.run([sys.executable, str(GENERATOR), "--out", str(out), "--set", "main", "--seed", "7"],
                   check=True, capture_output=True)
    truth = json.loads((out / "truth.json").read_text())["cases"]
    return out, truth


def test_independent_cases_are_named_and_located(cases):
    out, truth = cases
    top1 = in_cluster = located = n = alarms = clean = 0
    for cid, t in sorted(truth.items()):
        fams = t.get("families") or [t["family"]]
        if t["family"] != "none" and not t.get("detectable"):
            continue
        rep = fj.diagnose(fj.load(str(out / cid / "model.json")), fj.read_csv(str(out / cid / "meas.csv")),
                          draws=500, loo=True)
        if t["family"] == "none":
            clean += 1
            alarms += rep["gap_detected"]
            continue
        v = rep["verdict"]
        n += 1
        top1 += v["effect"] in fams
        in_cluster += any(f in set(v["cluster"]) | {v["effect"]} for f in fams)
        nodes = set(t.get("nodes") or [])
        located += (not nodes) or bool(nodes & set(v["localized_near"]))
        for st in rep["shrinkage"]["steps"]:
            assert st["chi2_drop"] > 0, (cid, st["effect"])
    assert n >= 20 and clean >= 3
    assert top1 >= n - 4, (top1, n)
    assert in_cluster >= n - 2, (in_cluster, n)
    assert located >= n - 2, (located, n)
    assert alarms <= 1, (alarms, clean)
