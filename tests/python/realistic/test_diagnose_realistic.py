"""fj.diagnose on clean realistic rig layouts of the car (issue 22, item 4): no error raised,
even where the design cannot see some springs at all (seed 23 of rig "any": identify refuses it),
and gaps reported at about the level α. The 1000-redraw measurement is in docs/estimator.md;
this is its CI-sized check: 60 redraws, where a calibrated level-0.05 test reports 3 on average
and 8 or more with probability 0.003 (binomial)."""

import importlib.util
import sys
from pathlib import Path

import flexjoint as fj
import pytest

_spec = importlib.util.spec_from_file_location("realistic_generate_d", Path(__file__).with_name("generate.py"))
gen = importlib.util.module_from_spec(_spec)
sys.modules["realistic_generate_d"] = gen
_spec.loader.exec_module(gen)


def test_clean_redraws_are_answered_and_rarely_flagged():
    gaps = 0
    for seed in range(60):
        case = gen.draw(seed, rig="any")
        rep = fj.diagnose(case.nominal, case.readings, draws=300)
        gaps += bool(rep["gap_detected"])
    assert gaps <= 7, gaps


def test_a_design_blind_to_a_combination_is_diagnosed_not_refused():
    case = gen.draw(23, rig="any")
    with pytest.raises(fj.IdentifiabilityError):
        fj.identify(case.nominal, case.readings)
    rep = fj.diagnose(case.nominal, case.readings, draws=300)
    assert any("not determined by this test" in n for n in rep["notes"])
    assert rep["dof"] > len(case.readings.rows) - 9


def test_a_pick_that_cannot_be_refitted_is_named_not_dropped():
    # A gauge bias on the car (seed 4101): the screening's best second flexible joint sits at
    # node 23, where six members meet (counted here from the model file) and the family's
    # exact change has too many springs to refit. The pick is named in the notes and absent
    # from the refits, where it used to vanish silently.
    case = gen.draw(4101, rig="any", effect="gauge_bias")
    model = __import__("json").loads(case.nominal.to_json())
    members = sum(23 in e["nodes"] for e in model["elements"])
    assert members == 6
    rep = fj.diagnose(case.nominal, case.readings, draws=300, seed=3)
    named = [n for n in rep["notes"] if n.startswith("not refitted") and "second_flexible_joint at node 23" in n]
    assert len(named) == 1, rep["notes"]
    assert "too many springs" in named[0]
    assert not any(r["effect"] == "second_flexible_joint" and r["location"] == "node 23" for r in rep["refits"])
