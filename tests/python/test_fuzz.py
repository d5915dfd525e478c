"""Seeded fuzzing of the two file readers and what follows them (issue 10; docs/reliability.md).

Mutations of the bundled cube's model JSON and of a simulated readings CSV (and its covariance
sidecar) go through the same entry points as a user's files: ``Model.from_json`` then solve and
responses CSV; ``read_csv`` then identify. Every outcome must be a result whose every number is
finite, or a ``flexjoint.errors`` exception: no panic (pyo3 ``PanicException``), no other
exception class. ``FLEXJOINT_FUZZ`` sets the number of mutations per reader (default 4000:
8000 runs in about 15 s); ``FLEXJOINT_FUZZ_SEED`` the seed."""

from __future__ import annotations

import copy
import json
import math
import os
import random

import flexjoint as fj
import numpy as np
import pytest
from flexjoint import _core
from flexjoint._files import dumps_json
from flexjoint.errors import FlexjointError
from flexjoint.simulate import covariance_csv

N = int(os.environ.get("FLEXJOINT_FUZZ", "4000"))
SEED = int(os.environ.get("FLEXJOINT_FUZZ_SEED", "20261216"))

ODD = [0, -1, 1, 2**63, 2**64, -2**63, 2**70, 0.0, -0.0, 1e-308, 5e-324, 1e308, -1e308, 1.7e308, 1e300, 1e-300,
       3.5, "", "x", "#1", "a,b", 'q"', "ux", "rz", "coupled", "uncoupled", None, True, [], {}, [1, 2, 3],
       {"a": 1}, "\n", "case01"]


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, (*prefix, i))


def _get(obj, path):
    for k in path:
        obj = obj[k]
    return obj


def _mutate_json(base: dict, text: str, rng: random.Random) -> str:
    op = rng.random()
    if op < 0.15:  # text level: delete, insert, or truncate
        i = rng.randrange(len(text))
        r = rng.random()
        if r < 0.4:
            return text[:i] + text[i + 1:]
        if r < 0.8:
            return text[:i] + rng.choice('{}[],:"0123456789-.eE#xn\\') + text[i:]
        return text[:i]
    m = copy.deepcopy(base)
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        paths = [p for p in _paths(m) if p]
        path = rng.choice(paths)
        parent = _get(m, path[:-1])
        key = path[-1]
        r = rng.random()
        if r < 0.55:
            parent[key] = copy.deepcopy(rng.choice(ODD))
        elif r < 0.7:
            v = parent[key]
            if isinstance(v, int | float) and not isinstance(v, bool):
                parent[key] = v * rng.choice((-1, 0, float(f"1e{rng.randint(-320, 320)}"), 1e308))
            else:
                parent[key] = copy.deepcopy(rng.choice(ODD))
        elif r < 0.85:
            del parent[key]
        elif isinstance(parent, list):
            parent.insert(key, copy.deepcopy(parent[key]))
        else:
            parent[key] = copy.deepcopy(_get(m, rng.choice(paths)))
    try:
        return json.dumps(m)
    except (TypeError, ValueError):
        return text


def _finite(x) -> bool:
    a = np.asarray(x, dtype=float)
    return bool(np.all(np.isfinite(a)))


def _check_csv_text(text: str) -> None:
    for row in _core.parse_readings(text, "out.csv"):
        assert math.isfinite(row[4]) and (row[5] is None or math.isfinite(row[5]))


def _run(fn, counts, label):
    try:
        fn()
        counts["ok"] += 1
    except FlexjointError:
        counts["named"] += 1
    except BaseException as e:  # noqa: BLE001 -- PanicException derives from BaseException
        pytest.fail(f"{label}: {type(e).__module__}.{type(e).__name__}: {e}")


def test_fuzz_model_json():
    rng = random.Random(SEED)
    base = json.loads(fj.example("cube").to_json())
    text = json.dumps(base)
    counts = {"ok": 0, "named": 0}
    for i in range(N):
        mutated = _mutate_json(base, text, rng)

        def run(mutated=mutated):
            m = fj.Model.from_json(mutated, "fuzz.json")
            sol = fj.solve(m)
            for k, v in sol.items():
                assert _finite(v), k
            _check_csv_text(m.responses_csv(None, None))
            json.loads(dumps_json(json.loads(m.info_json()), "info"))

        _run(run, counts, f"mutation {i} (seed {SEED}): {mutated[:300]}")
    assert counts["ok"] + counts["named"] == N
    assert counts["ok"] > 0 and counts["named"] > N // 4, counts  # the mutations reach both outcomes
    print(f"model JSON: {N} mutations, {counts}")


def _mutate_csv(lines: list[str], rng: random.Random) -> str:
    out = list(lines)
    for _ in range(rng.choice((1, 1, 2, 3))):
        i = rng.randrange(len(out))
        r = rng.random()
        fields = out[i].split(",")
        if r < 0.6 and len(fields) > 1:
            j = rng.randrange(len(fields))
            fields[j] = str(rng.choice(ODD + ["-7", "7", "6", "11", "nan", "inf", "-inf", "1e999", "0", "", " ",
                                             "1e-320", str(2**64), "rx", "RX"]))
            out[i] = ",".join(fields)
        elif r < 0.7:
            out.pop(i)
        elif r < 0.8:
            out.insert(i, out[rng.randrange(len(out))])
        elif r < 0.9:
            s = out[i]
            k = rng.randrange(len(s) + 1)
            out[i] = s[:k] + rng.choice(',#"\n\t x.-e') + s[k:]
        else:
            out[i] = out[i][: rng.randrange(len(out[i]) + 1)]
    return "\n".join(out) + "\n"


def test_fuzz_readings_csv(tmp_path):
    rng = random.Random(SEED + 1)
    cube = fj.example("cube")
    meas = fj.simulate(cube, "joint", seed=4, cases=3)
    good = meas.to_csv()
    lines = good.splitlines()
    counts = {"ok": 0, "named": 0}
    path = tmp_path / "fuzz.csv"
    n_identify = 0
    for i in range(N):
        text = _mutate_csv(lines, rng)
        with_cov = rng.random() < 0.3
        identify = rng.random() < 0.08
        n_identify += identify

        def run(text=text, with_cov=with_cov, identify=identify):
            path.write_text(text)
            cov = tmp_path / "fuzz.cov.csv"
            if with_cov:
                V = np.asarray(meas.V_m).copy()
                if rng.random() < 0.5:
                    a, b = rng.randrange(len(V)), rng.randrange(len(V))
                    V[a, b] = rng.choice((0.0, -1.0, 1e300, 1e-300, 2 * V[a, b]))
                cov.write_text(covariance_csv(V, text if rng.random() < 0.5 else good, "fuzz.csv"))
            elif cov.exists():
                cov.unlink()
            m = fj.read_csv(str(path))
            _check_csv_text(m.to_csv())
            if identify:
                res = fj.identify(cube, m)
                doc = fj.result_json(cube, res)
                json.loads(dumps_json(doc, "result"))  # refuses NaN / infinity
                # A std the estimate withholds (held at a bound, not determined: named in
                # at_bound / not_determined) is None, its covariance row and column too; nothing
                # else may be None or non-finite.
                withheld = [i for i, n in enumerate(res["names"])
                            if n in res["at_bound"] or n in res.get("not_determined", [])]
                keep = [i for i in range(len(res["names"])) if i not in withheld]
                assert all(res["std"][i] is None for i in withheld)
                assert all(all(v is None for v in res["covariance"][i]) for i in withheld)
                assert _finite(np.asarray([res["std"][i] for i in keep], dtype=float)), "std"
                assert _finite(np.asarray(res["covariance"], dtype=float)[np.ix_(keep, keep)]), "covariance"
                for k in ("values", "residuals"):
                    assert _finite(res[k]), k
                assert math.isfinite(res["chi2"])

        _run(run, counts, f"mutation {i} (seed {SEED + 1}):\n{text[:400]}")
    assert counts["ok"] + counts["named"] == N
    assert counts["ok"] > 0 and counts["named"] > N // 4, counts
    print(f"readings CSV: {N} mutations ({n_identify} identified), {counts}")


def test_fuzz_study_spec(tmp_path):
    """issue 25: the study spec too. Seeded structural mutations of a sweep and a diagnosis spec
    (values replaced by odd ones, scaled, deleted, duplicated) go through ``load_spec``: a checked
    Spec of at most ``MAX_TASKS`` tasks whose output ends in .jsonl, or a flexjoint error (a
    StudyError naming the key, mostly), never another exception."""
    from flexjoint.studies import load_spec
    from flexjoint.studies.spec import MAX_TASKS

    (tmp_path / "cases" / "c1").mkdir(parents=True)
    cube = fj.example("cube")
    (tmp_path / "cases" / "c1" / "model.json").write_text(cube.to_json())
    fj.write_csv(fj.simulate(cube, seed=1, cases=3), str(tmp_path / "cases" / "c1" / "meas.csv"))
    bases = [
        {"kind": "sweep", "output": "s.jsonl", "seeds": {"start": 1, "count": 3},
         "model": {"source": "cube", "joint_model": "coupled"}, "simulate": {"noise": 0.05, "cases": 6},
         "identify": {"initial": 1.5, "schedule": "newton"}, "sweep": {"noise": [0.01, 0.02], "cases": [5, 10]}},
        {"kind": "diagnosis", "output": "d.jsonl", "seeds": [0, 1],
         "diagnosis": {"cases": "cases", "draws": 50, "alpha": 0.05, "families": ["joint_offset"],
                       "options": {"max_refits": 2}}},
    ]
    rng = random.Random(SEED + 25)
    counts = {"ok": 0, "named": 0}
    n = max(200, N // 4)
    for i in range(n):
        base = bases[i % 2]
        try:
            mutated = json.loads(_mutate_json(base, json.dumps(base), rng))
        except ValueError:  # a text-level mutation: not a mapping to give load_spec
            continue

        def run(mutated=mutated):
            s = load_spec(mutated, base=str(tmp_path))
            assert len(s.tasks) == len(s.keys) <= MAX_TASKS and s.output.endswith(".jsonl")
            assert len(set(s.keys)) == len(s.keys)

        _run(run, counts, f"spec mutation {i} (seed {SEED + 25}): {json.dumps(mutated)[:300]}")
    assert counts["ok"] > 0 and counts["named"] > n // 4, counts
    print(f"study spec: {n} mutations ({sum(counts.values())} mappings), {counts}")


_TOKENS = ["", "x", "-1", "0", "0.", "1e999", "99999999", "THRU", "UD", "K", "S", "1.+400", "-0.", "1.5", "*",
           "+", ",", "123456", "7", "nan", "inf", "2.-3", "GOO", "BOG", "GEE", ".25", "GRAV"]

# issue 25 item 12: a CBUSH with a length (a joint at its spring location S), OFFT GOG (offset in
# the offset system) at its branch GRID, MAT1 from E and NU, small-field and free-field lines.
BUSH = """SOL 101
CEND
SPC = 1
SUBCASE 1
  LOAD = 1
SUBCASE 2
  LOAD = 2
BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,3,,1.2,0.,0.
GRID,4,,2.2,0.,0.
MAT1           1   2.+11              .3
PBAR,1,1,4.-4,2.-8,2.-8,5.-8
CBAR,1,1,1,2,0.,0.,1.
CBAR           2       1       3       4      0.      1.      1.     GOG
                              .1      0.    .05
PBUSH,7,K,1.+6,2.+6,3.+6,4.+4,5.+4,6.+4
CBUSH          5       7       2       3      0.      1.      0.
             .25
SPC1,1,123456,1
FORCE,1,4,,1.0,0.,1.,0.
MOMENT,2,4,,1.0,1.,0.,.5
ENDDATA
"""


def _mutate_deck(lines: list[str], rng: random.Random) -> str:
    out = list(lines)
    for _ in range(rng.choice((1, 1, 2, 3))):
        i = rng.randrange(len(out))
        r = rng.random()
        if r < 0.25:
            del out[i]
        elif r < 0.4:
            out.insert(i, out[i])  # a repeated card line
        elif r < 0.5:
            j = rng.randrange(len(out))
            out[i], out[j] = out[j], out[i]
        else:  # one field replaced, in the line's own format (free field, small or large field)
            ln = out[i]
            if "," in ln:
                f = ln.split(",")
                f[rng.randrange(len(f))] = rng.choice(_TOKENS)
                out[i] = ",".join(f)
            else:
                w = 16 if ln[:8].rstrip().endswith("*") or ln.startswith("*") else 8
                k = rng.randrange(max(1, (len(ln) - 8) // w + 1))
                s = 8 + k * w
                out[i] = ln[:s] + rng.choice(_TOKENS).rjust(w)[:w] + ln[s + w:]
    return "\n".join(out) + "\n"


def test_fuzz_nastran_decks():
    """issue 25: the deck reader too. Seeded mutations (lines deleted, repeated, swapped; a field
    replaced by an odd token in the line's own format) of the exported coupled cube, the docs'
    frame.bdf and a deck of a CBUSH with a length and an OFFT GOG offset (BUSH) go through ``interop.from_bdf``, then solve: a model whose every number is finite,
    or a flexjoint error, never another exception."""
    from pathlib import Path

    from flexjoint import interop

    frame = (Path(__file__).resolve().parents[2] / "docs" / "examples" / "frame.bdf").read_text()
    decks = [interop.to_bdf(fj.with_joint_model(fj.example("cube"), "coupled")).splitlines(), frame.splitlines(),
             BUSH.splitlines()]
    rng = random.Random(SEED + 6)
    counts = {"ok": 0, "named": 0}
    n = max(200, N // 16)
    for i in range(n):
        text = _mutate_deck(decks[i % 3], rng)

        def run(text=text):
            m, notes = interop.from_bdf(text)
            assert all(isinstance(x, str) for x in notes)
            for k, v in fj.solve(m).items():
                assert _finite(v), k

        _run(run, counts, f"deck mutation {i} (seed {SEED + 6})")
    assert counts["ok"] > 0 and counts["named"] > n // 4, counts
    print(f"Nastran decks: {n} mutations, {counts}")
