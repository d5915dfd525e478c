"""Helpers shared by the interop writers and the reader: number formatting, ids in comments, the
joint springs from the core's G_i, branch-end offsets."""

from __future__ import annotations

import json
import math

import numpy as np

from .._core import Model
from ..errors import JointError, ModelError

DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")


def _f(x: float) -> str:
    """A float literal that reads back to the same double."""
    return repr(float(x))


def _vec(v) -> str:
    """A tuple literal of floats (a 1-tuple keeps its comma)."""
    items = [_f(x) for x in v]
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def _springs(model: Model, j: int, n: int):
    """(branch a, branch b, axis c) of each uncoupled spring of joint ``j``, 0-based, read off
    the core's G_i (entries +1 on the two rotations it joins)."""
    G = np.asarray(model.joint_G(j))
    out = []
    for g in G:
        ends = [i for i in range(3 * n) if g[i, i] != 0.0]
        if len(ends) != 2 or ends[0] % 3 != ends[1] % 3:
            raise JointError(f"joint {model.joint_ids[j]}: spring matrix is not a two-rotation spring; "
                             "cannot export it as a zeroLength element")
        out.append((ends[0] // 3, ends[1] // 3, ends[0] % 3))
    return out


def _label(text: str) -> str:
    """An id in a deck comment: a JSON string without spaces (no id can end the comment line)."""
    return json.dumps(text, ensure_ascii=True).replace(" ", "\\u0020")


def _unlabel(text: str):
    """The id of :func:`_label` (None when the comment is not one)."""
    try:
        v = json.loads(text)
    except json.JSONDecodeError:
        return None
    return v if isinstance(v, str) else None


def _check_ids(d: dict, limit: int, what: str, extra: int) -> None:
    """A :class:`ModelError` when a node or element id (or one of the ``extra`` ids the writer
    adds above the largest) does not fit ``what``'s ids (at most ``limit``)."""
    ids = [n["id"] for n in d["nodes"]] + [e["id"] for e in d["elements"]]
    top = max(ids)
    if top + extra > limit:
        kind = "node" if top in {n["id"] for n in d["nodes"]} else "element"
        raise ModelError(f"{kind} id {top} (with the {extra} ids the writer adds above it) exceeds {what}'s largest "
                         f"id {limit}; renumber the model")


def _end_offset(jt, e, node, xyz):
    """Rigid offset (global) of element ``e``'s end at joint ``jt``'s node: the joint's
    ``offsets`` entry, or its ``zone`` length along the member axis away from the node."""
    if jt is None:
        return [0.0, 0.0, 0.0]
    p = jt["branches"].index(e["id"])
    if jt.get("zone"):
        other = e["nodes"][1] if e["nodes"][0] == node else e["nodes"][0]
        v = np.array(xyz[other]) - np.array(xyz[node])
        u = v / math.sqrt(float(v @ v))
        return [float(jt["zone"][p] * x) for x in u]
    if jt.get("offsets"):
        return [float(x) for x in jt["offsets"][p]]
    return [0.0, 0.0, 0.0]


def _vecxz(e, xyz, offs):
    """The element's vecxz: its ``orientation``, or the format's default (docs/model-format.md)."""
    if e.get("orientation") is not None:
        return [float(v) for v in e["orientation"]]
    a = np.array(xyz[e["nodes"][0]]) + offs[0]
    b = np.array(xyz[e["nodes"][1]]) + offs[1]
    x = (b - a) / np.linalg.norm(b - a)
    return [1.0, 0.0, 0.0] if abs(x[2]) > 1.0 - 1e-9 else [0.0, 0.0, 1.0]


def with_result(model: Model, result) -> Model:
    """``model`` with the joint models and parameters of a RESULT.json (a path or a parsed
    document of ``flexjoint identify``), and its rigid zones if it has any. The result is read
    by name (``compare.read_result``): a joint it does not know is a :class:`JointError`, a
    malformed file a :class:`FileFormatError`."""
    from ..compare import _with_result, is_path, read_result, read_zones

    source = "result"
    if is_path(result):
        from ..compare import _load_result_file

        source = str(result)
        result = _load_result_file(result, "--result")
    res = read_result(result, model, source=source)
    missing = [j for j in model.joint_ids if j not in res]
    if missing:
        raise JointError(f"the result has no parameters for joint(s) {', '.join(missing)} of model '{model.name}'")
    kinds = {k for k, _ in res.values()}
    if len(kinds) != 1:
        raise JointError(f"the result mixes joint models ({', '.join(sorted(kinds))}); export takes one joint "
                         "model for every joint")
    return _with_result(model, kinds.pop(), res, read_zones(result, model, source=source))
