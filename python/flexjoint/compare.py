"""Coupled versus uncoupled joint models by the maximum-difference-in-strain-energy load
(paper section VII; Rust module ``compare``).

Energies are E = 1/2 F^T K^-1 F (Eqs. 12b-12c) for the unit MDSE load. The paper's printed
figures equal F^T K^-1 F (twice that); both are reported (``*_paper`` keys)."""

from __future__ import annotations

import json

import numpy as np

from . import _core
from ._core import Model

__all__ = ["assembly_level", "joint_level", "loaded_dofs", "mdse", "read_result", "with_joint_model"]

DOF_NAMES = ("ux", "uy", "uz", "rx", "ry", "rz")


def mdse(K_complex, K_simple) -> dict:
    """MDSE load of two stiffness matrices of the same DOFs: ``load`` (unit norm, largest
    component positive), ``eigenvalue`` (largest of C_complex - C_simple), ``energy_complex``
    and ``energy_simple`` (1/2 F^T K^-1 F), ``dominant`` (index of the largest component)."""
    a = np.ascontiguousarray(K_complex, dtype=float)
    b = np.ascontiguousarray(K_simple, dtype=float)
    return _core.mdse(a, b)


def with_joint_model(model: Model, kind: str, parameters=None) -> Model:
    """A copy of ``model`` with every joint switched to ``kind``; parameters converted by
    least squares on the reduced joint stiffness unless given (one array per joint)."""
    d = json.loads(model.to_json())
    for j, jt in enumerate(d["joints"]):
        if parameters is not None:
            jt["parameters"] = [float(v) for v in parameters[j]]
        elif jt["model"] != kind:
            k = np.asarray(jt["parameters"], dtype=float)
            jt["parameters"] = _core.convert_parameters(jt["model"], len(jt["branches"]), k, kind).tolist()
        jt["model"] = kind
        jt.pop("rigid", None)
    return Model.from_json(json.dumps(d), f"{model.name} ({kind})")


def read_result(path_or_doc, model: Model | None = None) -> dict:
    """A RESULT.json (path or parsed dict) as {joint id: (model, values in parameter order)};
    with ``model``, every joint must exist there and carry the parameter count of its model."""
    from .errors import JointError

    doc = path_or_doc
    if not isinstance(doc, dict):
        with open(doc, encoding="utf-8") as f:
            doc = json.load(f)
    out = {}
    for jid, j in doc["joints"].items():
        out[jid] = (j["model"], np.array([p["value"] for p in j["parameters"].values()]))
    if model is not None:
        info = {j["id"]: j for j in json.loads(model.info_json())["joints"]}
        for jid, (kind, values) in out.items():
            if jid not in info:
                raise JointError(f"result joint '{jid}' is not a joint of model '{model.name}' "
                                 f"(joints: {', '.join(info)})")
            expected = len(_core.parameter_names(kind, len(info[jid]["branches"])))
            if len(values) != expected:
                raise JointError(f"result joint '{jid}' ({kind}) has {len(values)} parameters, expected {expected}")
    return out


def joint_level(result_complex, result_simple, n_branches: int, joint: str | None = None,
                model: Model | None = None) -> dict:
    """MDSE at joint level: one branch (the last) clamped so that the joint is statically
    determinate; the reduced (3n-3)x(3n-3) matrices of both models are compared."""
    a, b = read_result(result_complex, model), read_result(result_simple, model)
    jid = joint or next(iter(a))
    Ka = _core.reduced_stiffness(a[jid][0], n_branches, a[jid][1])
    Kb = _core.reduced_stiffness(b[jid][0], n_branches, b[jid][1])
    m = mdse(Ka, Kb)
    return _summary(m, [f"theta_{'xyz'[i % 3]}{i // 3 + 1}" for i in range(Ka.shape[0])], level="joint", joint=jid)


def loaded_dofs(model: Model, spec: str = "far-ends") -> list[int]:
    """Global DOFs loaded in the assembly-level comparison: ``far-ends`` = all six DOFs of the
    far ends of every joint's branches; or a sensor-set name."""
    if spec != "far-ends":
        return [model.dof_index(n, d, b) for (n, b, d) in model.sensor_set(spec)]
    info = json.loads(model.info_json())
    d = json.loads(model.to_json())
    ends = {e["id"]: e["nodes"] for e in d["elements"]}
    out = []
    for j in info["joints"]:
        for b in j["branches"]:
            far = ends[b][0] if ends[b][1] == j["node"] else ends[b][1]
            out += [model.dof_index(far, dof) for dof in DOF_NAMES]
    return out


def assembly_level(model: Model, result_complex, result_simple, loaded: str = "far-ends") -> dict:
    """MDSE at assembly level on the ``loaded`` DOFs: each identified joint model assembled with
    the rest of the structure, plus the energy of an infinitely flexible joint (K_J = 0)."""
    a, b = read_result(result_complex, model), read_result(result_simple, model)
    kinds = {a[j][0] for j in a}, {b[j][0] for j in b}
    ma = with_joint_model(model, kinds[0].pop(), [a[j][1] for j in model.joint_ids])
    mb = with_joint_model(model, kinds[1].pop(), [b[j][1] for j in model.joint_ids])
    dofs = loaded_dofs(model, loaded)
    Ca, Cb = ma.flexibility(dofs), mb.flexibility(dofs)
    C0 = ma.flexibility(dofs, flexible_joints=True)
    m = _core.mdse_flexibility(Ca, Cb)
    labels = model.dof_labels()
    names = [f"node{labels[g][0]}.{labels[g][2]}" for g in dofs]
    out = _summary(m, names, level="assembly")
    f = m["load"]
    out["energy_flexible"] = float(0.5 * f @ C0 @ f)
    out["energy_flexible_paper"] = 2 * out["energy_flexible"]
    out["loaded_dofs"] = names
    return out


def _summary(m: dict, names: list[str], **extra) -> dict:
    ec, es = float(m["energy_complex"]), float(m["energy_simple"])
    return {
        **extra,
        "load": [float(x) for x in m["load"]],
        "dof_names": names,
        "dominant": names[int(m["dominant"])],
        "eigenvalue": float(m["eigenvalue"]),
        "energy_complex": ec,
        "energy_simple": es,
        "energy_complex_paper": 2 * ec,
        "energy_simple_paper": 2 * es,
        "relative_difference": (ec - es) / ec if ec != 0 else 0.0,
    }
