"""The study SPEC (TOML; docs/studies.md): parsed, checked key by key, resolved into the list of
seeded tasks. Only the structure and the types are checked here (unknown keys, wrong types,
seeds, paths): every value that reaches the core (noise, load cases, sensors, schedules,
diagnosis options) is validated by the core itself when a task runs, and a task refused for its
settings stops the study with a :class:`~flexjoint.StudyError` naming the spec key."""

from __future__ import annotations

import itertools
import json
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field

from .._files import decode_utf8, read_bytes, sha256_bytes
from ..errors import FileFormatError, StudyError

FORMAT = 1  # the study file's format number (its header's "flexjoint_study")
KINDS = ("coverage", "sweep", "diagnosis")
_U64_MAX = 2**64 - 1
MAX_TASKS = 1_000_000  # tasks of one study (seeds x sweep points or cases): each is a row, held in memory

# Each table's keys and the TOML types they accept (checked before anything runs). A float key
# takes a TOML integer too (noise = 0 is a float).
_NUM = (int, float)
_TOP = {"kind": (str,), "output": (str,), "seeds": (list, dict)}
_TABLES = {
    "model": {"source": (str,), "joint_model": (str,), "load_layout": (str,)},
    "simulate": {"sensors": (str,), "noise": _NUM, "cases": (int,), "bias": _NUM, "floor": (*_NUM, list),
                 "reference": (bool,)},
    "identify": {"initial": _NUM, "schedule": (str,)},
    "diagnosis": {"cases": (str,), "draws": (int,), "alpha": _NUM, "loo": (bool,), "max_steps": (int,),
                  "families": (list,), "options": (dict,)},
    "sweep": None,  # keys: any key of [model] but source, [simulate], [identify]; values: lists
}
_TABLES_OF = {"coverage": ("model", "simulate", "identify"), "sweep": ("model", "simulate", "identify", "sweep"),
              "diagnosis": ("diagnosis",)}
_SWEEPABLE = {k: t for t in ("model", "simulate", "identify") for k in _TABLES[t] if k != "source"}
_DEFAULTS = {"simulate": {"sensors": "joint", "noise": 0.05, "cases": 20}, "identify": {"initial": 1.0},
             "diagnosis": {"draws": 500}}


@dataclass
class Spec:
    """A checked SPEC: ``settings`` holds the fixed values (table -> key -> value), ``axes`` the
    sweep's (key, values) in the file's order, ``tasks`` one dict per seeded unit of work and
    ``keys`` their unique keys (the row key of the output file)."""

    path: str | None
    kind: str
    output: str
    seeds: list[int]
    settings: dict
    axes: list[tuple[str, list]]
    base: str
    tasks: list[dict] = field(default_factory=list)
    keys: list[str] = field(default_factory=list)
    context: dict = field(default_factory=dict)  # what every task needs (model text, case files)
    fingerprint: dict = field(default_factory=dict)  # what the header records and resume compares
    inputs: dict = field(default_factory=dict)  # input files by role (the output may not be one of them)

    @property
    def where(self) -> str:
        return f"SPEC '{self.path}'" if self.path else "study spec"


def load_spec(spec, *, base: str | None = None) -> Spec:
    """A :class:`Spec` from a TOML file path or an already parsed mapping (``base``: the
    directory relative paths are taken from; the file's own directory, or the current one)."""
    if base is not None and not isinstance(base, str | os.PathLike):
        raise StudyError(f"base = {base!r}: expected a directory path", where="base")
    if isinstance(spec, Mapping):
        path, doc = None, dict(spec)
        base = os.path.abspath(base or os.getcwd())
    elif not isinstance(spec, str | os.PathLike):
        raise StudyError(f"spec: expected a SPEC.toml path or a parsed mapping, got {type(spec).__name__}",
                         where="spec")
    else:
        path = os.fspath(spec)
        text = decode_utf8(read_bytes(path, "study spec"), path)
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise FileFormatError(f"SPEC '{path}': not valid TOML ({e})") from None
        base = os.path.abspath(base or os.path.dirname(os.path.abspath(path)))
    where = f"SPEC '{path}'" if path else "study spec"
    kind = _kind(doc, where)
    _check_keys(doc, kind, where)
    settings = {t: {**_DEFAULTS.get(t, {}), **doc.get(t, {})} for t in _TABLES_OF[kind] if t != "sweep"}
    axes = _axes(doc.get("sweep", {}), where) if kind == "sweep" else []
    if kind == "sweep" and not axes:
        raise StudyError(f"{where}: kind = 'sweep' needs a [sweep] table with at least one list of values "
                         f"(keys: {', '.join(_SWEEPABLE)})", where="sweep")
    if kind != "diagnosis" and "source" not in settings["model"]:
        raise StudyError(f"{where}: [model] source is required (a bundled example's name or a model file)",
                         where="model.source")
    if kind == "diagnosis" and "cases" not in settings["diagnosis"]:
        raise StudyError(f"{where}: [diagnosis] cases is required (a directory with one sub-directory per case, "
                         "each with model.json and meas.csv)", where="diagnosis.cases")
    if "output" not in doc:
        raise StudyError(f"{where}: 'output' is required (the JSON-lines results file, e.g. output = "
                         "\"results.jsonl\")", where="output")
    output = os.path.join(base, doc["output"])
    if not output.endswith(".jsonl"):
        raise StudyError(f"{where}: output = {doc['output']!r}: the results file is JSON lines and must end "
                         "in '.jsonl'", where="output")
    seeds = _seeds(doc.get("seeds", [0] if kind == "diagnosis" else None), where)
    s = Spec(path, kind, output, seeds, settings, axes, base)
    _resolve(s)
    if path:
        s.inputs["SPEC"] = path
    return s


def _kind(doc: dict, where: str) -> str:
    kind = doc.get("kind")
    if kind is None:
        raise StudyError(f"{where}: 'kind' is required (one of {', '.join(KINDS)})", where="kind")
    if kind not in KINDS:
        raise StudyError(f"{where}: kind = {kind!r}: expected one of {', '.join(KINDS)}", where="kind")
    return kind


def _type_name(types) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "true or false", list: "a list",
             dict: "a table"}
    return " or ".join(dict.fromkeys(names[t] for t in types))


def _check_value(v, types, where: str, key: str) -> None:
    # bool is an int in Python: true is not a count, and 1 is not a switch.
    if isinstance(v, bool) != (bool in types) or not isinstance(v, types):
        raise StudyError(f"{where}: {key} = {v!r}: expected {_type_name(types)}", where=key)


def _check_keys(doc: dict, kind: str, where: str) -> None:
    allowed = _TABLES_OF[kind]
    for k, v in doc.items():
        if k in _TOP:
            _check_value(v, _TOP[k], where, k)
        elif k in _TABLES and k in allowed:
            if not isinstance(v, dict):
                raise StudyError(f"{where}: {k} must be a table ([{k}])", where=k)
            if k == "sweep":
                continue
            for kk, vv in v.items():
                if kk not in _TABLES[k]:
                    raise StudyError(f"{where}: unknown key '{kk}' in [{k}] (known: {', '.join(_TABLES[k])})",
                                     where=f"{k}.{kk}")
                _check_value(vv, _TABLES[k][kk], where, f"{k}.{kk}")
        elif k in _TABLES:
            raise StudyError(f"{where}: [{k}] does not apply to kind = '{kind}' (its tables: "
                             f"{', '.join(allowed)})", where=k)
        else:
            raise StudyError(f"{where}: unknown key '{k}' (known: {', '.join([*_TOP, *allowed])})", where=k)
    if "simulate" in doc and isinstance(doc["simulate"].get("floor"), list):
        _floor(doc["simulate"]["floor"], where, "simulate.floor")
    d = doc.get("diagnosis", {})
    for i, f in enumerate(d.get("families", [])):
        _check_value(f, (str,), where, f"diagnosis.families[{i}]")
    for k, v in d.get("options", {}).items():
        _check_value(v, _NUM, where, f"diagnosis.options.{k}")


def _floor(v: list, where: str, key: str) -> None:
    if len(v) != 2 or not all(isinstance(x, _NUM) and not isinstance(x, bool) for x in v):
        raise StudyError(f"{where}: {key} = {v!r}: expected a number or [translations, rotations]", where=key)


def _axes(table: dict, where: str) -> list[tuple[str, list]]:
    axes = []
    for k, values in table.items():
        if k not in _SWEEPABLE:
            raise StudyError(f"{where}: unknown key '{k}' in [sweep] (sweepable: {', '.join(_SWEEPABLE)})",
                             where=f"sweep.{k}")
        if not isinstance(values, list) or not values:
            raise StudyError(f"{where}: sweep.{k} = {values!r}: expected a non-empty list of values",
                             where=f"sweep.{k}")
        types = _TABLES[_SWEEPABLE[k]][k]
        for i, v in enumerate(values):
            _check_value(v, types, where, f"sweep.{k}[{i}]")
            if k == "floor" and isinstance(v, list):
                _floor(v, where, f"sweep.{k}[{i}]")
        if len({json.dumps(v) for v in values}) != len(values):
            raise StudyError(f"{where}: sweep.{k} = {values!r} lists a value twice", where=f"sweep.{k}")
        axes.append((k, values))
    return axes


def _seeds(v, where: str) -> list[int]:
    if v is None:
        raise StudyError(f"{where}: 'seeds' is required: a list of seeds (seeds = [1, 2, 3]) or a range "
                         "(seeds = {start = 1, count = 100})", where="seeds")
    if isinstance(v, dict):
        unknown = set(v) - {"start", "count"}
        if unknown or "count" not in v:
            raise StudyError(f"{where}: seeds = {v!r}: expected {{start = S, count = N}} (start defaults to 0)",
                             where="seeds")
        start, count = v.get("start", 0), v["count"]
        for k, x in (("seeds.start", start), ("seeds.count", count)):
            _check_value(x, (int,), where, k)
        if count < 1 or start < 0 or start + count - 1 > _U64_MAX:
            raise StudyError(f"{where}: seeds = {v!r}: count must be at least 1 and the seeds within 0 to "
                             f"{_U64_MAX}", where="seeds")
        if count > MAX_TASKS:
            raise StudyError(f"{where}: seeds.count = {count}: at most {MAX_TASKS} seeds (a study holds one row per "
                             "task; split a larger study into several specs with seeds.start)", where="seeds.count")
        return list(range(start, start + count))
    if not v:
        raise StudyError(f"{where}: seeds = []: list at least one seed", where="seeds")
    for i, x in enumerate(v):
        _check_value(x, (int,), where, f"seeds[{i}]")
        if not 0 <= x <= _U64_MAX:
            raise StudyError(f"{where}: seeds[{i}] = {x}: a seed is an integer from 0 to {_U64_MAX}",
                             where=f"seeds[{i}]")
    if len(set(v)) != len(v):
        dup = next(x for x in v if v.count(x) > 1)
        raise StudyError(f"{where}: seeds lists {dup} twice (each seed is one task)", where="seeds")
    return list(v)


def task_key(task: dict) -> str:
    """The row key of a task: its varying settings and seed as compact, sorted JSON."""
    return json.dumps(task, sort_keys=True, separators=(",", ":"))


def _resolve(s: Spec) -> None:
    """The tasks (every sweep point x every seed, or every case x every seed), their keys, the
    context the workers need and the fingerprint resume compares."""
    from .. import __version__

    if s.kind == "diagnosis":
        cases_dir = os.path.join(s.base, s.settings["diagnosis"]["cases"])
        cases = _case_dirs(cases_dir, s.where)
        _check_task_count(s, len(cases), "cases")
        s.tasks = [{"case": c, "seed": seed} for c in cases for seed in s.seeds]
        s.context = {"kind": s.kind, "cases_dir": cases_dir, "settings": s.settings}
        files = {c: _case_digest(cases_dir, c) for c in cases}
        s.inputs.update({f"case {c} {f}": os.path.join(cases_dir, c, f) for c in cases
                         for f in ("model.json", "meas.csv", "meas.cov.csv")})
        s.fingerprint = {"kind": s.kind, "settings": s.settings, "seeds": s.seeds, "cases": files}
    else:
        source = s.settings["model"]["source"]
        model_text = _model_text(source, s.base, s.where)
        if source not in _examples():
            s.inputs["[model] source"] = os.path.join(s.base, source)
        _check_task_count(s, math.prod(len(v) for _, v in s.axes), "sweep points")
        points = [dict(zip([k for k, _ in s.axes], combo)) for combo in itertools.product(*[v for _, v in s.axes])]
        s.tasks = [{**p, "seed": seed} for p in points for seed in s.seeds]
        s.context = {"kind": s.kind, "model": model_text, "settings": s.settings}
        s.fingerprint = {"kind": s.kind, "settings": s.settings, "axes": s.axes, "seeds": s.seeds,
                         "model_sha256": sha256_bytes(model_text.encode("utf-8"))}
    s.fingerprint["flexjoint"] = __version__
    s.keys = [task_key(t) for t in s.tasks]


def _check_task_count(s: Spec, n: int, what: str) -> None:
    """A StudyError before the task list is built when it would exceed :data:`MAX_TASKS`."""
    if n * len(s.seeds) > MAX_TASKS:
        raise StudyError(f"{s.where}: {n} {what} x {len(s.seeds)} seeds = {n * len(s.seeds)} tasks: at most "
                         f"{MAX_TASKS} (split the study into several specs)", where="seeds")


def _examples() -> tuple[str, ...]:
    from .. import frame

    return frame.EXAMPLES


def _model_text(source: str, base: str, where: str) -> str:
    """The model's JSON text (read once, here: the workers rebuild it from the text, so a cluster
    needs no shared file system for it)."""
    from .. import frame

    if source in frame.EXAMPLES:
        return frame.example(source).to_json()
    path = os.path.join(base, source)
    if not os.path.exists(path):
        raise StudyError(f"{where}: [model] source = {source!r} is neither a bundled example "
                         f"({', '.join(frame.EXAMPLES)}) nor a file ({path})", where="model.source")
    return frame.load(path).to_json()


def _case_dirs(cases_dir: str, where: str) -> list[str]:
    if not os.path.isdir(cases_dir):
        raise StudyError(f"{where}: [diagnosis] cases: {cases_dir} is not a directory", where="diagnosis.cases")
    cases = sorted(d for d in os.listdir(cases_dir) if os.path.isfile(os.path.join(cases_dir, d, "model.json")))
    if not cases:
        raise StudyError(f"{where}: [diagnosis] cases: {cases_dir} has no sub-directory with a model.json "
                         "(one per case, with model.json and meas.csv)", where="diagnosis.cases")
    for c in cases:
        if not os.path.isfile(os.path.join(cases_dir, c, "meas.csv")):
            raise StudyError(f"{where}: [diagnosis] case {os.path.join(cases_dir, c)} has a model.json but no "
                             "meas.csv", where="diagnosis.cases")
    return cases


def _case_digest(cases_dir: str, case: str) -> str:
    """SHA-256 over a case's input files (model, readings, covariance when present)."""
    parts = []
    for name in ("model.json", "meas.csv", "meas.cov.csv"):
        p = os.path.join(cases_dir, case, name)
        if os.path.exists(p):
            parts.append(f"{name}:{sha256_bytes(read_bytes(p, 'case file'))}")
    return sha256_bytes(";".join(parts).encode())


def fingerprint_sha256(fp: dict) -> str:
    return sha256_bytes(json.dumps(fp, sort_keys=True, separators=(",", ":")).encode())
