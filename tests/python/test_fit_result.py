"""The estimators' one result (Rust ``identify::Fit``, issue 22 item 1) end to end: identify and
identify_zone return the same keys and types, a withheld std is None in both (no NaN in any
result), RESULT.json is built by the core from the dict given back, and a dict whose parts
disagree is a named error."""

from __future__ import annotations

import json

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import errors as E
from test_joint_models import _nan_free  # the places in a result that hold NaN or infinity


@pytest.fixture(scope="module")
def fits():
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", cases=10, seed=4)
    plain = fj.identify(cube, meas)
    zoned = fj.with_joint_model(cube, "rigid-zone")
    zmeas = fj.simulate(fj.with_joint_model(cube, "rigid-zone", zone=[[0.02, 0.03, 0.025]]), "all", noise=0.05,
                        seed=1)
    zone = fj.identify(zoned, zmeas)
    return cube, plain, zoned, zone


def test_both_estimators_return_the_same_keys_and_types(fits):
    _, plain, _, zone = fits
    assert plain["estimator"] == "weighted-least-squares" and zone["estimator"] == "rigid-zone"
    assert set(zone) - set(plain) == {"model"} and set(plain) <= set(zone)
    for k in plain:
        assert type(plain[k]) is type(zone[k]) or plain[k] is None or zone[k] is None, k
    for r in (plain, zone):
        n = len(r["names"])
        assert isinstance(r["values"], np.ndarray) and r["values"].shape == (n,)
        assert isinstance(r["std"], list) and len(r["std"]) == n
        assert len(r["covariance"]) == n and all(len(row) == n for row in r["covariance"])
        # chi2 is the whitened residuals' sum of squares, for either estimator.
        assert float(np.sum(np.asarray(r["residuals"]) ** 2)) == pytest.approx(r["chi2"], rel=1e-9)
        assert r["stop_reason"] in ("first-order", "max-iterations", "stalled")
        assert _nan_free(r) == []


def test_the_document_is_the_core_s_for_either_estimator(fits):
    cube, plain, zoned, zone = fits
    for model, r in ((cube, plain), (zoned, zone)):
        doc = fj.result_json(model, r)
        assert doc["estimator"] == r["estimator"]
        assert json.loads(json.dumps(doc, allow_nan=False)) == doc
        params = doc["joints"]["J7"]["parameters"]
        for name, v, s in zip(r["names"], r["values"], r["std"]):
            p = params[name.split(".", 1)[1]]
            assert p["value"] == v and p["std"] == s
    assert fj.result_json(zoned, zone)["joints"]["J7"]["label"] == "rigid-zone"
    assert fj.result_json(cube, plain)["joints"]["J7"]["label"] == "uncoupled"


def test_a_std_listed_at_its_bound_is_withheld_and_an_unlisted_gap_is_refused(fits):
    cube, plain, _, _ = fits
    r = dict(plain)
    r["at_bound"] = [r["names"][2]]
    doc = fj.result_json(cube, r)
    assert doc["joints"]["J7"]["parameters"]["kz12"] == {"value": r["values"][2], "std": None, "at_bound": True}
    assert all(v is None for v in doc["covariance"][2]) and all(row[2] is None for row in doc["covariance"])
    r = dict(plain)
    r["std"] = [*plain["std"][:3], None, *plain["std"][4:]]
    with pytest.raises(E.InputError, match=r"the std of J7\.kx23 is withheld, but J7\.kx23 is neither"):
        fj.result_json(cube, r)
    r = dict(plain)
    r["covariance"] = [list(row) for row in plain["covariance"]]
    r["covariance"][0][1] = None
    with pytest.raises(E.InputError, match=r"covariance entry \(0, 1\) is withheld"):
        fj.result_json(cube, r)
    r = dict(plain)
    r["poorly_determined"] = ["J9.kx12"]
    with pytest.raises(E.InputError, match="poorly_determined names 'J9.kx12'"):
        fj.result_json(cube, r)
    r = dict(plain)
    r["dof"] = "many"
    with pytest.raises(E.InputError, match="result: "):
        fj.result_json(cube, r)
    r = dict(plain)
    r["history"] = [object()]
    with pytest.raises(E.InputError, match=r"result\.history\[0\]: a object cannot be read"):
        fj.result_json(cube, r)
