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
