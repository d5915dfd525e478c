"""One study task: a seeded, idempotent unit of work run on a Dask worker (or in-process). It
depends only on the task's settings and seed (the same inputs give the same row on any worker,
in any order, on any number of workers), writes nothing and returns its row's result.

A task the core refuses for its settings (an :class:`~flexjoint.InputError`: a bad noise level,
an unknown sensor set, too few readings, too few draws) is a mistake in the spec, reported back
as such; any other flexjoint error (a mechanism, unidentifiable parameters, an overflow) is a
result of the study and is recorded in the row as ``error``. In a diagnosis study a case whose
own files are bad (a model, readings or file error) is a result too: the other cases go on."""

from __future__ import annotations

import functools
import math
import os

import numpy as np

from ..errors import (
    FileError,
    FileFormatError,
    FlexjointError,
    InputError,
    JointError,
    MeasurementError,
    ModelError,
)

_CASE_ERRORS = (FileError, FileFormatError, JointError, MeasurementError, ModelError)

Z95 = 1.959964  # the two-sided 95% normal quantile: an interval estimate +/- Z95 * std


def run_task(context: dict, task: dict) -> dict:
    """The result of one task: ``{"result": {...}}``, or ``{"spec_error": message}`` when the
    core refused the task's settings."""
    try:
        if context["kind"] == "diagnosis":
            try:
                return {"result": _diagnosis(context, task)}
            except _CASE_ERRORS as e:  # the case's own data, not the spec
                return {"result": {"error": f"{type(e).__name__}: {e}"}}
        return {"result": _identification(context, task)}
    except InputError as e:
        return {"spec_error": f"{type(e).__name__}: {e}"}
    except FlexjointError as e:  # a finding of the study (mechanism, unidentifiable, overflow)
        return {"result": {"error": f"{type(e).__name__}: {e}"}}


@functools.lru_cache(maxsize=8)
def _model(model_text: str, joint_model: str | None, load_layout: str | None):
    """The task's model, built once per worker process for each distinct setting."""
    from .._core import Model
    from ..compare import with_joint_model

    model = Model.from_json(model_text, "study model")
    if joint_model is not None:
        model = with_joint_model(model, joint_model)
    if load_layout is not None:
        model = model.with_load_layout(load_layout)
    return model


def _identification(context: dict, task: dict) -> dict:
    """Coverage and sweep tasks: simulate the readings with the task's seed, identify, and
    compare each estimate with the truth (the model's nominal parameters) by its std (Eq. 10)."""
    from ..identify import identify
    from ..simulate import simulate

    st = context["settings"]
    opt = {t: {**st[t], **{k: v for k, v in task.items() if k in _KEYS[t]}} for t in _KEYS}
    m = opt["model"]
    model = _model(context["model"], m.get("joint_model"), m.get("load_layout"))
    sim = dict(opt["simulate"])
    sensors = sim.pop("sensors")
    floor = sim.pop("floor", None)
    meas = simulate(model, sensors, seed=task["seed"], floor=tuple(floor) if isinstance(floor, list) else floor,
                    **sim)
    truth = np.concatenate(model.nominal_parameters())
    initial = [np.asarray(k) * opt["identify"]["initial"] for k in model.nominal_parameters()]
    r = identify(model, meas, initial=initial, schedule=opt["identify"].get("schedule", "combined"))
    bound = set(r["at_bound"])
    std = [None if n in bound or s is None else float(s) for n, s in zip(r["names"], r["std"])]
    z = [None if s is None else float((v - t) / s) for v, t, s in zip(r["values"], truth, std)]
    return {
        "names": list(r["names"]),
        "values": [float(v) for v in r["values"]],
        "std": std,  # null: a parameter at its bound has no interior-point std (its name is in at_bound)
        "truth": [float(t) for t in truth],
        "z": z,
        "covered": [None if x is None else abs(x) <= Z95 for x in z],
        "chi2": float(r["chi2"]),
        "dof": int(r["dof"]),
        "iterations": int(r["iterations"]),
        "converged": bool(r["converged"]),
        "at_bound": sorted(bound),
        "poorly_determined": list(r["poorly_determined"]),
    }


_KEYS = {"model": ("joint_model", "load_layout"),
         "simulate": ("sensors", "noise", "cases", "bias", "floor", "reference"),
         "identify": ("initial", "schedule")}


def _diagnosis(context: dict, task: dict) -> dict:
    """Diagnosis tasks: the diagnosis of one case (its model.json and meas.csv, read on the
    worker) with the task's seed for the Monte Carlo calibration; the row keeps the verdict,
    the gap test and the shrinkage (not the whole report)."""
    from ..diagnose import diagnose
    from ..frame import load
    from ..simulate import read_csv

    d = context["settings"]["diagnosis"]
    case = os.path.join(context["cases_dir"], task["case"])
    model = load(os.path.join(case, "model.json"))
    meas = read_csv(os.path.join(case, "meas.csv"))
    kw = {k: d[k] for k in ("draws", "alpha", "loo", "max_steps", "families") if k in d}
    rep = diagnose(model, meas, seed=task["seed"], **kw, **d.get("options", {}))
    v, sh = rep["verdict"], rep["shrinkage"]
    return {
        "gap_detected": bool(rep["gap_detected"]),
        "chi2": _num(rep["chi2"]),
        "dof": int(rep["dof"]),
        "p_value": _num(rep["p_value"]),
        "screening_p_value": _num(rep["screening_p_value"]),
        "verdict": {k: v.get(k) for k in ("effect", "status", "cluster", "location", "localized_near", "adopted",
                                          "share")},
        "chi2_initial": _num(sh["chi2_initial"]),
        "chi2_final": _num(sh["chi2_final"]),
        "steps": [{"effect": s["effect"], "location": s["location"], "chi2_drop": _num(s["chi2_drop"])}
                  for s in sh["steps"]],
    }


def _num(x):
    """A report number for the row: the report's own null stays null (undefined, and listed in
    the report's ``undefined``); a finite float is kept; anything else is refused."""
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        from ..errors import NumericalError

        raise NumericalError(f"diagnosis report value {x} is not finite")
    return x
