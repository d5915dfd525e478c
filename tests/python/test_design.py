"""Test design (src/design/, docs/design.md): the designed layout against random layouts and
against effective independence (Kammer) and QR pivoting written here in NumPy/SciPy from the
exported sensitivity rows; simulating the designed test and identifying; named errors; the CLI."""

import json
import math
import re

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
                   "layout reaches 0.58 of it (0.066 vs 0.115), and no layout of 33 channels in 6 cases can reach "
                   "a fifth (0.023): benches/python/design_bound.py bounds every one from below at 0.042")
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
        rel = np.asarray(res["std"], dtype=float) / np.asarray(res["values"])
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
    with pytest.raises(fj.InputError, match="goal = separate: must be identify, discriminate or both"):
        fj.design(CUBE, 2, 2, 2, goal="separate")
    with pytest.raises(fj.InputError, match="alpha = 1.5"):
        fj.design(CUBE, 2, 2, 2, goal="discriminate", alpha=1.5)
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


# --- the discriminate goal (src/design/discriminate.rs) ---------------------------------------------


RIDGE = 1e-8  # the design's flat prior of sd 1e4 on every coefficient (docs/design.md)


def _residual_sq(A, B):
    """B's part that A cannot explain, with the design's ridge: the least-squares residual of
    [A, B] with the rows sqrt(RIDGE) * I appended, min_b ||B - A b||^2 + RIDGE (||b||^2 + q), by
    NumPy's least squares (SVD)."""
    a, q = A.shape[1], B.shape[1]
    Aa = np.vstack([A, np.sqrt(RIDGE) * np.eye(a), np.zeros((q, a))])
    Ba = np.vstack([B, np.zeros((a, q)), np.sqrt(RIDGE) * np.eye(q)])
    coef, *_ = np.linalg.lstsq(Aa, Ba, rcond=None)
    return float(((Ba - Aa @ coef) ** 2).sum())


def _separations(model, plan, candidates=None):
    """delta(f -> g) recomputed in NumPy from the exported rows and effect columns on the plan's layout."""
    inf = fj.design_information(model, candidates=candidates, noise=NOISE, floor=FLOOR)
    eff = fj.design_effects(model, candidates=candidates, noise=NOISE, floor=FLOOR)
    index = {_key(c): i for i, c in enumerate(inf["channels"])}
    chans = [index[_plan_key(c)] for c in plan["channels"]]
    cases = [inf["cases"].index(c) for c in plan["cases"]]
    J = _stack(inf["rows"], chans, cases)
    C = _stack(eff["columns"], chans, cases)
    off = np.concatenate([[0], np.cumsum(eff["q"])])
    block = [C[:, off[f]:off[f + 1]] for f in range(len(eff["q"]))]
    n = len(block)
    delta = np.array([[_residual_sq(J if f == g else np.hstack([J, block[g]]), block[f]) for g in range(n)]
                      for f in range(n)])
    return eff, delta


@pytest.mark.parametrize("goal", ["discriminate", "both"])
def test_the_separations_match_numpy_least_squares_on_the_designed_layout(goal):
    plan = fj.design(CUBE, 12, 3, 3, goal=goal, noise=NOISE, floor=FLOOR, search_budget=False)
    d = plan["figures"]["discrimination"]
    eff, delta = _separations(CUBE, plan)
    assert d["families"] == eff["families"] and len(d["families"]) >= 8
    got = np.array(d["noncentrality"])
    np.testing.assert_allclose(got, delta, rtol=1e-7, atol=1e-9)
    sep = np.minimum(delta, delta.T)
    names = d["families"]
    inseparable = {tuple(x["families"]) for x in d["inseparable"]}
    pairs = [(f, g) for f in range(len(names)) for g in range(f + 1, len(names))
             if (names[f], names[g]) not in inseparable]
    worst = min(pairs, key=lambda p: sep[p])
    assert d["min_separation"] == pytest.approx(sep[worst], rel=1e-6, abs=1e-6)
    assert set(d["worst_pair"]) == {names[worst[0]], names[worst[1]]}
    assert d["threshold"] == pytest.approx(scipy.stats.chi2.ppf(0.95, 1), rel=1e-9)
    below = {tuple(x) for x in d["unseparated"]}
    assert below == {(names[f], names[g]) for f, g in pairs if sep[f, g] < d["threshold"]}


def test_the_discriminating_layout_separates_better_than_the_d_optimal_one():
    """The exchange starts from the D-optimal layout and only takes swaps that raise the maximin."""
    d_opt = fj.design(CAR, goal="identify", noise=NOISE, floor=FLOOR, search_budget=False, **BUDGET)
    plan = fj.design(CAR, goal="discriminate", noise=NOISE, floor=FLOOR, search_budget=False,
                     compare={"channels": [_plan_key(c) for c in d_opt["channels"]], "cases": d_opt["cases"]},
                     **BUDGET)
    mine, theirs = plan["figures"]["discrimination"], plan["compare"]["discrimination"]
    print(f"car: smallest separation {theirs['min_separation']:.3f} (D-optimal) -> {mine['min_separation']:.3f}; "
          f"pairs below {mine['threshold']:.2f}: {len(theirs['unseparated'])} -> {len(mine['unseparated'])}")
    assert mine["min_separation"] >= theirs["min_separation"]
    assert mine["inseparable"] == theirs["inseparable"]
    # The D-optimal layout's own figures, recomputed: the compare path is the same evaluation.
    _, delta = _separations(CAR, {"channels": d_opt["channels"], "cases": d_opt["cases"]})
    np.testing.assert_allclose(np.array(theirs["noncentrality"]), delta, rtol=1e-6, atol=1e-6)


def test_a_common_gauge_gain_and_the_load_scale_cannot_be_told_apart_by_gauges_alone():
    """With translations only, every reading is linear in the loads and in the gauges' common gain
    alike: the two columns are equal (h itself), so no layout separates them, and the plan says so."""
    inf = fj.design_information(CUBE)
    gauges = [c for c in inf["channels"] if c[2].startswith("u")]
    only = fj.design(CUBE, 12, 0, 3, goal="discriminate", candidates={"channels": gauges}, search_budget=False)
    pair = [x for x in only["figures"]["discrimination"]["inseparable"]
            if set(x["families"]) == {"load_scale", "sensor_gain"}]
    assert len(pair) == 1 and pair[0]["bound"] < 1e-6 and min(pair[0]["absorbed"]) > 0.999
    assert "nested" in pair[0]["reason"]
    # With inclinometers the load scale moves rotations the gauges' gain does not: separable.
    both = fj.design(CUBE, 12, 3, 3, goal="discriminate", search_budget=False)
    d = both["figures"]["discrimination"]
    assert not any(set(x["families"]) == {"load_scale", "sensor_gain"} for x in d["inseparable"])
    f, g = d["families"].index("load_scale"), d["families"].index("sensor_gain")
    nc = np.array(d["noncentrality"])
    assert min(nc[f, g], nc[g, f]) > 0


def test_the_cli_prints_the_families_a_design_cannot_separate(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert cli.main(["design", "cube", "--sensors", "12", "--inclinometers", "3", "--cases", "3", "--goal",
                     "discriminate", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "families told apart: smallest separation" in err and "nested" in err
    assert json.loads(out.read_text())["figures"]["discrimination"]["families"][0] == "joint_coupling"


def test_the_plan_page_shows_the_plans_channels_std_and_separations(tmp_path):
    plan = fj.design(CUBE, 12, 3, 3, goal="both", search_budget=False)
    page = fj.design_page(CUBE, plan, tmp_path / "plan.html")
    assert (tmp_path / "plan.html").read_text(encoding="utf-8") == page
    chans = re.search(r'id="fj-channels">(.*?)</table>', page, re.DOTALL).group(1)
    assert len(re.findall(r"<tr><td>", chans)) == len(plan["channels"])
    std = re.search(r'id="fj-std">(.*?)</table>', page, re.DOTALL).group(1)
    names = re.findall(r"<tr><td>(.*?)</td>", std)
    assert names == plan["figures"]["names"]
    sep = re.search(r'id="fj-separation">(.*?)</table>', page, re.DOTALL).group(1)
    assert len(re.findall(r"<tr><td>", sep)) == len(plan["figures"]["discrimination"]["families"])
    assert "http://" not in page and "https://" not in page  # self-contained
    with pytest.raises(fj.InputError, match="expected the dict fj.design returns"):
        fj.design_page(CUBE, {"format": "x"})


def test_the_cli_writes_the_plan_page(tmp_path):
    out = tmp_path / "p.html"
    assert cli.main(["design", "cube", "--sensors", "6", "--inclinometers", "2", "--cases", "2", "--html",
                     str(out), "--out", str(tmp_path / "p.json")]) == 0
    assert "flexjoint test design: cube" in out.read_text(encoding="utf-8")


def _bound_module():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benches" / "python" / "design_bound.py"
    spec = importlib.util.spec_from_file_location("design_bound", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_relaxed_lower_bound_is_below_the_exhaustive_optimum():
    """The convex relaxation of benches/python/design_bound.py (docs/design.md, "How far from the
    best layout") bounds every layout's worst std from below: on the cube (the first 4 cases, 9
    gauge and 9 inclinometer candidates, budget 5 + 2 in 2 cases) against all 27,216 layouts,
    and it is tighter than the trivial bound of every candidate in every case."""
    from itertools import combinations

    db = _bound_module()
    info = fj.design_information(CUBE, noise=NOISE, floor=FLOOR)
    rows = np.asarray(info["rows"])
    rot = np.array([str(c[2]).startswith("r") for c in info["channels"]])
    keep = [i for i in range(len(rot)) if not rot[i]][:9] + [i for i in range(len(rot)) if rot[i]]
    rows, rot = rows[:4][:, keep], rot[keep]
    bound, _, _ = db.relaxed_bound(rows, rot, 5, 2, 2)
    gauges, incl = np.flatnonzero(~rot), np.flatnonzero(rot)
    layouts = [(cs, list(g) + list(r)) for cs in combinations(range(4), 2)
               for g in combinations(gauges, 5) for r in combinations(incl, 2)]
    stacks = np.stack([db.stack(rows, ch, cs) for cs, ch in layouts])
    _, s, vt = np.linalg.svd(stacks, full_matrices=False)
    ok = s[:, -1] > 1e-12 * s[:, 0]
    std = np.sqrt(((np.transpose(vt, (0, 2, 1)) / s[:, None, :]) ** 2).sum(axis=2)).max(axis=1)
    best = std[ok].min()
    assert len(layouts) == 27216 and ok.any()
    assert bound <= best * (1 + 1e-6), (bound, best)
    assert bound > db.worst_std(rows.reshape(-1, rows.shape[2])) * (1 + 1e-3)
    print(f"cube: relaxed bound {bound:.4g}, exhaustive optimum {best:.4g}")
