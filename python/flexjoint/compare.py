"""Coupled versus uncoupled joint models by the maximum-difference-in-strain-energy load
(paper section VII; Rust module ``compare``).

Energies are E = 1/2 F^T K^-1 F (Eqs. 12b-12c) for the unit MDSE load. The paper's printed
figures equal F^T K^-1 F (twice that); both are reported (``*_paper`` keys)."""

from __future__ import annotations

import json
import os
import re
from typing import TYPE_CHECKING

import numpy as np

from . import _core
from ._core import Model

if TYPE_CHECKING:
    from ._core import MdseLevel

__all__ = ["assembly_level", "joint_level", "loaded_dofs", "mdse", "read_result", "read_zones", "with_joint_model"]

DOF_NAMES = ("ux", "uy", "uz", "rx", "ry", "rz")


def mdse(K_complex, K_simple) -> dict:
    """MDSE load of two stiffness matrices of the same DOFs: ``load`` (unit norm, largest
    component positive), ``eigenvalue`` (largest of C_complex - C_simple), ``energy_complex``
    and ``energy_simple`` (1/2 F^T K^-1 F), ``dominant`` (index of the largest component)."""
    a = np.ascontiguousarray(K_complex, dtype=float)
    b = np.ascontiguousarray(K_simple, dtype=float)
    return _core.mdse(a, b)


ZONE_START = _core.ZONE_START  # x the branch member's length: where the rigid-zone model starts (Rust owns it)


def with_joint_model(model: Model, kind: str, parameters=None, zone=None, region_length=None) -> Model:
    """A copy of ``model`` with every joint switched to ``kind``: ``uncoupled``, ``coupled``
    (parameters converted by least squares on the reduced joint stiffness unless given, one
    array per joint or ``{joint id: array}``), ``rigid-zone`` (the joint's springs kept, or
    ``parameters`` written as the zone fit's start; a rigid zone added on every branch: ``zone``
    lengths per joint or by joint id, or ZONE_START x each branch member's length) or ``full``
    (the 6(n-1) x 6(n-1) joint on the branches' far nodes; a joint that is not full yet starts at
    the stiffness of its region as the model has it, ``Model.with_full_joints``, and
    ``parameters``, if given, then replace that). ``zone`` is for ``rigid-zone`` only, and a full
    joint converts only to ``full``: both are named errors.

    ``region_length`` (m; one for every branch, or one per branch): first end each joint's
    region that far from the joint node, inserting the interface node on every branch
    (``Model.with_region_length``), for a model whose branch elements are whole members.

    The core does the conversion (``joint::switch::with_joint_model``)."""
    return model.with_joint_model(kind, parameters, zone, region_length)


def is_path(x) -> bool:
    """Whether a result argument is a file path (else it is a parsed RESULT.json document)."""
    return isinstance(x, str | bytes | os.PathLike)


def _load_result_file(path, role: str = "result") -> dict:
    """A RESULT.json parsed; errors name ``role`` (RESULT_A, RESULT_B) and the file, and say what
    the file looks like when it is not JSON."""
    from ._files import read_text
    from .errors import FileFormatError

    text = read_text(path, role)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        from .simulate import HEADER

        first = next((ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")), "")
        looks = (" (it is a readings CSV)" if first.replace(" ", "") == HEADER else "")
        raise FileFormatError(f"{path}: invalid JSON at line {e.lineno}, column {e.colno}: {e.msg}; {role} must be "
                              f"a RESULT.json written by `flexjoint identify`{looks}") from None


def _branches_for(kind: str, count: int) -> int | None:
    """The branch count whose ``kind`` model has ``count`` parameters, if any."""
    from .errors import JointError

    for n in range(2, 17):
        try:
            names = _core.parameter_names(kind, n)
        except JointError:  # beyond the model's branch limit
            break
        if len(names) == count:
            return n
    return None


def read_result(path_or_doc, model: Model | None = None, source: str | None = None) -> dict:
    """A RESULT.json (path or parsed dict) as {joint id: (model, values in parameter order)}.

    Values are read **by parameter name** (``joints.ID.parameters.NAME.value``) and put in the
    model's own parameter order; a missing or unexpected name, a missing key or a value that is
    not a finite number is a :class:`FileFormatError` naming the file (``source``, or the path)
    and the key. With ``model``, every joint must exist there; without it, the branch count is
    the one whose parameter count matches."""
    from .errors import FileFormatError, JointError

    if not is_path(path_or_doc):  # a parsed document (checked below: a JSON array is no result)
        doc, src = path_or_doc, source or "result"
    else:
        doc, src = _load_result_file(path_or_doc), source or str(path_or_doc)

    def bad(where: str, what: str) -> FileFormatError:
        return FileFormatError(f"{src}: {where}: {what}")

    if not isinstance(doc, dict):
        raise bad("top level", f"expected a JSON object, found {type(doc).__name__}")
    if "joints" not in doc:
        raise bad("top level", "missing key 'joints' (is this a RESULT.json of flexjoint identify?)")
    joints = doc["joints"]
    if not isinstance(joints, dict) or not joints:
        raise bad("'joints'", "expected a non-empty object {joint id: {model, parameters}}")
    info = None if model is None else {j["id"]: j for j in json.loads(model.info_json())["joints"]}
    out = {}
    for jid, j in joints.items():
        where = f"joints.{jid}"
        if not isinstance(j, dict):
            raise bad(where, f"expected an object, found {type(j).__name__}")
        for key in ("model", "parameters"):
            if key not in j:
                raise bad(where, f"missing key '{key}'")
        kind = j["model"]
        if kind not in _core.JOINT_MODELS:
            raise bad(f"{where}.model", f"'{kind}' is not 'uncoupled', 'coupled' or 'full'")
        params = j["parameters"]
        if not isinstance(params, dict):
            raise bad(f"{where}.parameters", f"expected an object {{name: {{value, std}}}}, found "
                                              f"{type(params).__name__}")
        if info is None and any(_ZONE.fullmatch(str(nm)) for nm in params):
            params = {nm: v for nm, v in params.items() if not _ZONE.fullmatch(str(nm))}
        if info is not None:
            if jid not in info:
                raise JointError(f"{src}: result joint '{jid}' is not a joint of model '{model.name}' "
                                 f"(joints: {', '.join(info)})")
            n = len(info[jid]["branches"])
        else:
            n = _branches_for(kind, len(params))
            if n is None:
                raise bad(f"{where}.parameters", f"{len(params)} parameters is no {kind} joint's count")
        names = list(_core.parameter_names(kind, n))
        missing = [nm for nm in names if nm not in params]
        # Rigid-zone lengths (``zone<branch>``) are read by read_zones.
        extra = [nm for nm in params if nm not in names and not _ZONE.fullmatch(str(nm))]
        if missing or extra:
            raise bad(f"{where}.parameters", f"the {n}-branch {kind} joint has parameters {', '.join(names)}; "
                      + (f"missing {', '.join(missing)}" if missing else "")
                      + ("; " if missing and extra else "")
                      + (f"unexpected {', '.join(map(str, extra))}" if extra else ""))
        values = []
        for nm in names:
            p = params[nm]
            if not isinstance(p, dict) or "value" not in p:
                raise bad(f"{where}.parameters.{nm}", "missing key 'value'")
            v = p["value"]
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                raise bad(f"{where}.parameters.{nm}.value", f"{v!r} is not a finite number")
            values.append(float(v))
        out[jid] = (kind, np.array(values))
    return out


_ZONE = re.compile(r"zone(\d+)")


def read_zones(path_or_doc, model: Model, source: str | None = None) -> dict:
    """The rigid-zone lengths of a RESULT.json of ``identify --joint-model rigid-zone``, as
    {joint id: [length per branch, in the model's branch order]} (m); empty when the result has
    none. A joint with lengths for only some of its branches, or for a branch it does not have,
    is a :class:`FileFormatError` naming the file and the key."""
    from .errors import FileFormatError

    doc = _load_result_file(path_or_doc) if is_path(path_or_doc) else path_or_doc
    src = source or (str(path_or_doc) if is_path(path_or_doc) else "result")
    read_result(doc, model, src)  # the same checks of the springs
    branches = {j["id"]: j["branches"] for j in json.loads(model.info_json())["joints"]}
    out = {}
    for jid, j in doc["joints"].items():
        zones = {int(m.group(1)): v for nm, v in j["parameters"].items() if (m := _ZONE.fullmatch(str(nm)))}
        if not zones:
            continue
        where = f"{src}: joints.{jid}.parameters"
        unknown = sorted(set(zones) - set(branches[jid]))
        missing = [b for b in branches[jid] if b not in zones]
        if unknown or missing:
            raise FileFormatError(f"{where}: rigid-zone lengths are needed for every branch of the joint "
                                  f"({', '.join(f'zone{b}' for b in branches[jid])})"
                                  + (f"; missing {', '.join(f'zone{b}' for b in missing)}" if missing else "")
                                  + (f"; unexpected {', '.join(f'zone{b}' for b in unknown)}" if unknown else ""))
        vals = []
        for b in branches[jid]:
            v = zones[b].get("value") if isinstance(zones[b], dict) else None
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                raise FileFormatError(f"{where}.zone{b}.value: {v!r} is not a finite number")
            vals.append(float(v))
        out[jid] = vals
    return out


def joint_level(result_complex, result_simple, n_branches: int | None = None, joint: str | None = None,
                model: Model | None = None, sources: tuple[str, str] | None = None) -> MdseLevel:
    """MDSE at joint level: one branch (the last) clamped so that the joint is statically
    determinate; the reduced (3n-3)x(3n-3) matrices of both models are compared.

    The results are RESULT.json documents (:func:`~flexjoint.result_json`) or their paths, the
    complex (coupled) one first; ``joint`` (an id) defaults to the first joint, ``n_branches`` to
    that joint's branch count in ``model`` (or the count its parameters imply)."""
    from .errors import JointError

    sa, sb = sources or (None, None)
    a, b = read_result(result_complex, model, sa), read_result(result_simple, model, sb)
    if model is not None:
        for r, src in ((result_complex, sa), (result_simple, sb)):
            if read_zones(r, model, src):
                raise JointError(f"{src or 'result'}: a rigid-zone result changes the branch members as well as "
                                 "the joint's springs, so its joint matrix alone is not comparable; compare at "
                                 "assembly level (--level assembly)")
    jid = joint or next(iter(a))
    for r, src in ((a, sa), (b, sb)):
        if jid not in r:
            raise JointError(f"{src or 'result'}: no joint '{jid}' (joints: {', '.join(r)})")
        if r[jid][0] == "full":
            raise JointError(f"{src or 'result'}: joint '{jid}' is a full joint, whose 6(n-1) x 6(n-1) matrix acts "
                             "on its branches' far nodes, not on the branch rotations the joint level compares; "
                             "compare at assembly level (--level assembly)")
    if n_branches is None:
        if model is not None:
            n_branches = next(len(j["branches"]) for j in json.loads(model.info_json())["joints"] if j["id"] == jid)
        else:
            n_branches = _branches_for(a[jid][0], len(a[jid][1]))
    Ka = _core.reduced_stiffness(a[jid][0], n_branches, a[jid][1])
    Kb = _core.reduced_stiffness(b[jid][0], n_branches, b[jid][1])
    m = mdse(Ka, Kb)
    return _summary(m, [f"theta_{'xyz'[i % 3]}{i // 3 + 1}" for i in range(Ka.shape[0])], level="joint", joint=jid)


def loaded_dofs(model: Model, spec: str = "far-ends") -> list[int]:
    """Global DOFs loaded in the assembly-level comparison: ``far-ends`` = all six DOFs of the
    far ends of every joint's branches; ``free`` = every free DOF, the joint's branch rotations
    included (section VII: "among all possible loadings"); or a sensor-set name."""
    if spec == "free":
        return [g for g, fixed in enumerate(model.fixed) if not fixed]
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


def assembly_level(model: Model, result_complex, result_simple, loaded: str = "far-ends",
                   sources: tuple[str, str] | None = None) -> MdseLevel:
    """MDSE at assembly level on the ``loaded`` DOFs: each identified joint model assembled with
    the rest of the structure, plus the energy of an infinitely flexible joint (K_J = 0). Either
    result may be a rigid-zone one (its zone lengths are written into its model) or a full one
    (``--joint-model full``: the loaded DOFs are matched by label, and the infinitely flexible
    joint's energy, ``energy_flexible``, is the paper model's, absent when both are full): any two
    of the four joint models compare here."""
    from .errors import JointError

    sa, sb = sources or (None, None)
    a, b = read_result(result_complex, model, sa), read_result(result_simple, model, sb)
    for r, src in ((a, sa), (b, sb)):
        missing = [j for j in model.joint_ids if j not in r]
        if missing:
            raise JointError(f"{src or 'result'}: no result for joint(s) {', '.join(missing)} of model "
                             f"'{model.name}'")
        if len({r[j][0] for j in r}) > 1:
            raise JointError(f"{src or 'result'}: joints with different models; assembly level needs one")
    kinds = {a[j][0] for j in a}, {b[j][0] for j in b}
    ka, kb = kinds[0].pop(), kinds[1].pop()
    ma = _with_result(_for_flexibility(model, ka), ka, a, read_zones(result_complex, model, sa))
    mb = _with_result(_for_flexibility(model, kb), kb, b, read_zones(result_simple, model, sb))
    labels = model.dof_labels()
    loaded_labels = [labels[g] for g in loaded_dofs(model, loaded)]

    def at(m: Model) -> list[int]:
        # by label: a full joint's model numbers its DOFs differently (its centre has none, and a
        # load there is a named ModelError)
        return [m.dof_index(n, d, b) for (n, b, d) in loaded_labels]

    Ca, Cb = ma.flexibility(at(ma)), mb.flexibility(at(mb))
    m = _core.mdse_flexibility(Ca, Cb)
    names = [f"node{n}" + ("" if b is None else f".b{b}") + f".{d}" for (n, b, d) in loaded_labels]
    out = _summary(m, names, level="assembly")
    f = m["load"]
    # the paper's infinitely flexible joint (K_J = 0: its branch rotations free); a full joint
    # with K_f = 0 would free its whole region, so it is taken from a paper model when there is one
    paper = next((mm for mm, k in ((ma, ka), (mb, kb)) if k != "full"), None)
    if paper is not None:
        from .errors import MechanismError

        try:
            C0 = paper.flexibility(at(paper), flexible_joints=True)
        except MechanismError as e:
            # a tree (the shell joints): with K_J = 0 a branch hangs free, so that energy is infinite
            out["energy_flexible_note"] = f"no infinitely flexible joint energy: {e}"
        else:
            out["energy_flexible"] = float(0.5 * f @ C0 @ f)
            out["energy_flexible_paper"] = 2 * out["energy_flexible"]
    out["loaded_dofs"] = names
    return out


def _for_flexibility(model: Model, kind: str) -> Model:
    """``model`` as the comparison needs it: for a full result without its load cases and
    sensors (only flexibilities are computed, and loads or sensors at a joint's centre, inside
    a full joint's region, would stop the conversion); unchanged otherwise."""
    if kind != "full":
        return model
    d = json.loads(model.to_json())
    d["load_cases"], d["sensors"] = [], {}
    return Model.from_json(json.dumps(d), model.name)


def _with_result(model: Model, kind: str, result: dict, zones: dict) -> Model:
    """``model`` with the result's joint model and springs, and its rigid zones if it has any."""
    m = with_joint_model(model, kind, [result[j][1] for j in model.joint_ids])
    if zones:
        # The core checks the lengths (finite, >= 0, shorter than 0.9 x the member).
        branches = [j["branches"] for j in json.loads(model.info_json())["joints"]]
        m = with_joint_model(m, "rigid-zone", zone=[zones.get(j, [0.0] * len(b)) for j, b in
                                                    zip(model.joint_ids, branches)])
    return m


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
