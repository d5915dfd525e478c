"""Test design (src/design/, docs/design.md): the designed layout against random layouts and
against effective independence (Kammer) and QR pivoting written here in NumPy/SciPy from the
exported sensitivity rows; simulating the designed test and identifying; named errors; the CLI."""

import json
import math

import flexjoint as fj
import numpy as np
import pytest
import scipy.linalg
import scipy.stats
from flexjoint import cli

CAR = fj.example("car")
CUBE = fj.example("cube")
NOISE, FLOOR = 0.05, (1e-6, 1e-5)
BUDGET = {"sensors": 30, "inclinometers": 3, "cases": 6}


def _key(label):
    node, branch, dof = label
    return (int(node), None if branch is None else int(branch), dof)


def _plan_key(c):
    return (c["node"], c.get("branch"), c["dof"])


def _std(A):
    """Predicted std of ln k of a stacked whitened Jacobian A (rows x parameters), by SVD."""
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    if s.size < A.shape[1] or s[-1] <= 1e-12 * s[0]:
        return np.full(A.shape[1], np.inf)
    return np.sqrt(((vt.T / s) ** 2).sum(axis=1))


def _stack(rows, channels, cases):
    return rows[np.ix_(cases, channels)].reshape(len(cases) * len(channels), -1)


# The car's own 20 load cases (its "away" layout) cannot reach the target with any layout (the
# first test); 50 candidate cases of the "both" layout (loads at the joint and at the branches'
# far ends) at the car's magnitudes (1000 N, 100 N m) can.
CAR_BOTH = CAR.with_load_layout("both", cases=50, force=1000.0, moment=100.0)


def _designed(model):
    plan = fj.design(model, **BUDGET, noise=NOISE, floor=FLOOR)
    info = fj.design_information(model, noise=NOISE, floor=FLOOR)
    index = {_key(c): i for i, c in enumerate(info["channels"])}
    channels = [index[_plan_key(c)] for c in plan["channels"]]
    cases = [info["cases"].index(c) for c in plan["cases"]]
    return plan, info, channels, cases


@pytest.fixture(scope="module")
def car_design():
    return _designed(CAR_BOTH)


@pytest.fixture(scope="module")
def car_own_cases():
    return _designed(CAR)


def test_the_car_plan_spends_its_budget_and_its_figures_are_those_of_its_rows(car_design):
    plan, info, channels, cases = car_design
    kinds = [c["kind"] for c in plan["channels"]]
    assert kinds.count("gauge") == 30 and kinds.count("inclinometer") == 3 and len(plan["cases"]) == 6
    std = _std(_stack(info["rows"], channels, cases))
    assert np.allclose(std, plan["figures"]["std"], rtol=1e-9)
    assert plan["figures"]["worst_std"] == pytest.approx(std.max(), rel=1e-9)


def test_with_the_cars_own_cases_the_plan_says_no_layout_reaches_the_target(car_own_cases):
    plan, info, _, _ = car_own_cases
    every = _std(info["rows"].reshape(-1, info["rows"].shape[2]))
    print(f"car's own 20 cases: designed worst std {plan['figures']['worst_std']:.4g}, every candidate "
          f"channel in every case {every.max():.4g}")
    assert every.max() > 0.1
    assert plan["bound_worst_std"] == pytest.approx(every.max(), rel=1e-9)
    assert not plan["target_met"] and plan["smallest_budget"] is None
    assert any("no layout of these candidates" in n for n in plan["notes"])


def _best_random(info, n=1000, seed=23):
    rows = info["rows"]
    rotation = np.array([c[2].startswith("r") for c in info["channels"]])
    gauges, incl = np.flatnonzero(~rotation), np.flatnonzero(rotation)
    rng = np.random.default_rng(seed)
    worst = []
    for _ in range(n):
        ch = np.concatenate([rng.choice(gauges, BUDGET["sensors"], replace=False),
                             rng.choice(incl, BUDGET["inclinometers"], replace=False)])
        cs = rng.choice(len(info["cases"]), BUDGET["cases"], replace=False)
        worst.append(_std(_stack(rows, ch, cs)).max())
    return min(worst), float(np.median(worst))


@pytest.fixture(scope="module")
def random_layouts(car_design, car_own_cases):
    return {"car_design": _best_random(car_design[1]), "car_own_cases": _best_random(car_own_cases[1])}


@pytest.mark.parametrize("which", ["car_design", "car_own_cases"])
def test_the_designed_layout_beats_every_one_of_1000_random_layouts(which, request, random_layouts):
    """Better than the best of 1000 random layouts of the same budget, and at most a fifth of
    the median one's worst std."""
    plan = request.getfixturevalue(which)[0]
    best, median = random_layouts[which]
    designed = plan["figures"]["worst_std"]
    print(f"{which}: designed worst std {designed:.4g}, best of 1000 random {best:.4g}, median {median:.4g}")
    assert designed < best
    assert designed <= median / 5


@pytest.mark.xfail(strict=True, reason="issue 23 asks for 1/5 of the best of 1000 random layouts: the designed "
                   "layout reaches 0.58 of it (0.066 vs 0.115), and every candidate in every case only 0.18 "
                   "(0.021), so a fifth (0.023) is all but out of reach of 33 channels in 6 cases")
def test_issue_23_a_fifth_of_the_best_of_1000_random_layouts(car_design, random_layouts):
    assert car_design[0]["figures"]["worst_std"] <= random_layouts["car_design"][0] / 5


def test_the_designed_car_layout_meets_the_target(car_design):
    plan = car_design[0]
    assert plan["target_met"] and plan["figures"]["worst_std"] <= 0.1


def _log_det(A):
    return 2 * np.log(np.linalg.svd(A, compute_uv=False)).sum()


def _effective_independence(rows, cases, budget, rotation):
    """Kammer's effective independence: from every candidate, drop the channel whose rows add the
    least leverage (diagonal of the projector onto the column space, from a thin QR) until each
    kind is down to its budget."""
    keep = list(range(rows.shape[1]))
    want = {False: budget["sensors"], True: budget["inclinometers"]}
    while True:
        over = {k for k in want if sum(rotation[i] == k for i in keep) > want[k]}
        if not over:
            return keep
        A = _stack(rows, keep, cases)
        q, _ = np.linalg.qr(A)
        lev = (q**2).sum(axis=1).reshape(len(cases), len(keep)).sum(axis=0)
        lev = np.where([rotation[i] in over for i in keep], lev, np.inf)
        keep.pop(int(np.argmin(lev)))


def _qr_pivoting(rows, cases, budget, rotation):
    """QR with column pivoting of the channels' stacked rows (PySensors' reconstruction
    selection): channels in the order of their first pivot, within each kind's budget."""
    A = _stack(rows, list(range(rows.shape[1])), cases)
    _, _, piv = scipy.linalg.qr(A.T, pivoting=True, mode="economic")
    want = {False: budget["sensors"], True: budget["inclinometers"]}
    chosen = []
    for col in piv:
        ch = int(col % rows.shape[1])
        if ch not in chosen and sum(rotation[i] == rotation[ch] for i in chosen) < want[rotation[ch]]:
            chosen.append(ch)
    return chosen


@pytest.mark.parametrize("which", ["car_design", "car_own_cases"])
def test_d_optimal_log_det_beats_effective_independence_and_qr_pivoting_on_the_car(which, request):
    _, info, channels, cases = request.getfixturevalue(which)
    rows = info["rows"]
    rotation = np.array([c[2].startswith("r") for c in info["channels"]])
    ours = _log_det(_stack(rows, channels, cases))
    efi = _log_det(_stack(rows, _effective_independence(rows, cases, BUDGET, rotation), cases))
    qr = _log_det(_stack(rows, _qr_pivoting(rows, cases, BUDGET, rotation), cases))
    p = rows.shape[2]
    # Factors on det I^(1/p): the geometric mean of the information's eigenvalues.
    print(f"{which}: log det: design {ours:.3f}, EfI {efi:.3f} (factor {math.exp((ours - efi) / p):.5f}), "
          f"QR {qr:.3f} (factor {math.exp((ours - qr) / p):.4g})")
    assert ours > efi and ours > qr


def test_simulating_the_designed_test_and_identifying_matches_the_predicted_covariance(car_design):
    """20 seeds: the Mahalanobis distances of the estimates from the truth under the predicted
    covariance sum to a chi2(20 p) variable; accepted between its 0.001 and 0.999 quantiles
    (a false alarm rate of 0.2 %). And the 95 % intervals of identify cover at least 85 % of the
    20 x 9 springs (expected 95 %; 85 % is 4.5 binomial sd below with independent springs)."""
    plan, info, channels, cases = car_design
    A = _stack(info["rows"], channels, cases)
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    model = fj.designed_model(CAR_BOTH, plan)
    truth = np.log(np.concatenate([np.asarray(v) for v in model.nominal_parameters()]))
    d2, covered, n = 0.0, 0, 0
    seeds = 20
    for seed in range(seeds):
        meas = fj.simulate(model, "design", noise=NOISE, floor=FLOOR, reference=False, seed=seed)
        res = fj.identify(model, meas)
        assert res["converged"], res["stop_reason"]
        x = np.log(res["values"])
        w = (vt @ (x - truth)) * s
        d2 += float(w @ w)
        rel = np.asarray(res["std"]) / np.asarray(res["values"])
        covered += int((np.abs(x - truth) <= 1.96 * rel).sum())
        n += x.size
    dof = seeds * A.shape[1]
    lo, hi = scipy.stats.chi2.ppf([0.001, 0.999], dof)
    print(f"sum of Mahalanobis distances {d2:.1f} (chi2({dof}): {lo:.1f}..{hi:.1f}); coverage {covered / n:.3f}")
    assert lo <= d2 <= hi
    assert covered / n >= 0.85


def test_invalid_candidates_are_named_errors_from_python():
    with pytest.raises(fj.DesignError, match="candidate channel 0 .*supported"):
        fj.design(CUBE, 1, 0, 1, candidates={"channels": [(1, None, "uz")]})
    with pytest.raises(fj.DesignError, match="node 999 is not in the model"):
        fj.design(CUBE, 1, 0, 1, candidates={"channels": [(2, None, "ux"), (999, None, "ux")]})
    with pytest.raises(fj.DesignError, match="'nope' is not a load case"):
        fj.design(CUBE, 1, 0, 1, candidates={"cases": ["nope"]})
    with pytest.raises(fj.InputError, match="only 9 candidate inclinometers"):
        fj.design(CUBE, 2, 10, 2)
    with pytest.raises(fj.InputError, match="not built"):
        fj.design(CUBE, 2, 2, 2, goal="discriminate")
    with pytest.raises(fj.InputError, match="design request"):
        fj.design(CUBE, 2, 2, 2, criterion="Z")


def test_the_cli_names_a_bad_candidates_file(tmp_path, capsys):
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"channels": [{"node": 1, "dof": "uz"}]}))
    assert cli.main(["design", "cube", "--candidates", str(bad), "--sensors", "1", "--inclinometers", "0",
                     "--cases", "1"]) == 2
    err = capsys.readouterr().err
    assert "DesignError" in err and "candidate channel 0 (node 1 uz) is a supported DOF" in err
    with pytest.raises(fj.InputError, match="design request: plan"):
        fj.designed_model(CUBE, {"channels": []})


def test_the_cli_writes_a_plan_and_a_model_that_simulate_runs(tmp_path, capsys):
    plan_path, model_path = tmp_path / "plan.json", tmp_path / "plan.model.json"
    layout = {"channels": [{"node": 7, "branch": b, "dof": d} for b in (6, 7, 11) for d in ("rx", "ry", "rz")]
              + [{"node": 6, "dof": "ux"}, {"node": 8, "dof": "uy"}],
              "cases": ["case01", "case02", "case03"]}
    (tmp_path / "layout.json").write_text(json.dumps(layout))
    assert cli.main(["design", "cube", "--sensors", "6", "--inclinometers", "3", "--cases", "4",
                     "--compare", str(tmp_path / "layout.json"), "--out", str(plan_path),
                     "--model-out", str(model_path)]) == 0
    plan = json.loads(plan_path.read_text())
    assert len(plan["channels"]) == 9 and len(plan["cases"]) == 4
    # The compared layout's figures, recomputed here from its own rows.
    info = fj.design_information(CUBE, candidates=layout)
    std = _std(_stack(info["rows"], list(range(len(layout["channels"]))), [0, 1, 2]))
    assert np.allclose(plan["compare"]["std"], std, rtol=1e-9)
    meas_path = tmp_path / "meas.csv"
    assert cli.main(["simulate", str(model_path), "--sensors", "design", "--noise", "0.05", "--floor", "1e-6,1e-5",
                     "--no-reference", "--out", str(meas_path)]) == 0
    meas = fj.read_csv(str(meas_path))
    assert len(meas.rows) == 9 * 4
    assert {r[0] for r in meas.rows} == set(plan["cases"])
    res = fj.identify(fj.load(str(model_path)), meas)
    assert len(res["values"]) == 9


def test_a_budget_that_cannot_determine_the_springs_lists_the_combinations_it_leaves():
    """Two gauges in one case: two readings for nine springs. NumPy's rank of the layout's rows
    is 2, so seven directions carry no information: std and log det are null, and the plan
    lists at least those seven combinations."""
    plan = fj.design(CUBE, 2, 0, 1, search_budget=False)
    info = fj.design_information(CUBE)
    index = {_key(c): i for i, c in enumerate(info["channels"])}
    A = _stack(info["rows"], [index[_plan_key(c)] for c in plan["channels"]], [info["cases"].index(plan["cases"][0])])
    rank = np.linalg.matrix_rank(A)
    fig = plan["figures"]
    assert rank == 2 and fig["worst_std"] is None and fig["log_det"] is None
    nulls = [c for c in fig["poorly_determined"] if c["std"] is None]
    assert len(nulls) == A.shape[1] - rank
    assert all(c["direction"] for c in nulls)
