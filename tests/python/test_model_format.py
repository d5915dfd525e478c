"""The model-file format flexjoint.model/1: JSON Schema, documentation and loader agree."""

from __future__ import annotations

import json
import re
from pathlib import Path

import flexjoint
import jsonschema
import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "model-format.md"
# The one copy: the package resource, generated from the Rust types (tests/model_schema.rs).
SCHEMA = ROOT / "python" / "flexjoint" / "model.schema.json"


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(SCHEMA.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def doc_example() -> str:
    """The single ```json block of docs/model-format.md."""
    blocks = re.findall(r"^```json\n(.*?)^```", DOC.read_text(encoding="utf-8"), re.DOTALL | re.MULTILINE)
    assert len(blocks) == 1, f"expected one ```json block in {DOC.name}, found {len(blocks)}"
    return blocks[0]


def errors(validator, doc) -> list[str]:
    return [e.message for e in validator.iter_errors(doc)]


def test_packaged_schema_is_a_package_resource():
    from importlib.resources import files

    text = (files("flexjoint") / "model.schema.json").read_text(encoding="utf-8")
    assert json.loads(text) == json.loads(SCHEMA.read_text(encoding="utf-8"))


@pytest.mark.parametrize("name", ["cube", "car"])
def test_examples_validate(validator, name):
    doc = json.loads(flexjoint.example(name).to_json())
    assert errors(validator, doc) == []


def test_doc_example_loads_with_stated_dof_count(validator):
    text = doc_example()
    assert errors(validator, json.loads(text)) == []
    model = flexjoint.Model.from_json(text)
    assert model.n_dofs == 21
    assert model.n_free == 15
    assert model.case_names == ["tip", "joint-moment"]
    assert model.joint_parameter_names(0) == ["kx12", "ky12", "kz12"]
    # The doc states this count next to the example.
    assert "**21 DOFs**, 15 of them free" in DOC.read_text(encoding="utf-8")


def test_doc_example_roundtrips(validator):
    model = flexjoint.Model.from_json(doc_example())
    again = flexjoint.Model.from_json(model.to_json())
    assert json.loads(again.to_json()) == json.loads(model.to_json())
    assert errors(validator, json.loads(model.to_json())) == []


def test_doc_coupled_variant_loads(validator):
    doc = json.loads(doc_example())
    doc["joints"][0]["model"] = "coupled"
    doc["joints"][0]["parameters"] = [1.0e4, 0.0, 0.0, 2.0e4, 0.0, 1.5e4]
    assert errors(validator, doc) == []
    model = flexjoint.Model.from_json(json.dumps(doc))
    assert model.joint_parameter_names(0) == ["k11", "k12", "k13", "k22", "k23", "k33"]


def mutate(path, value=None, delete=False):
    """A copy of the doc example with one key replaced or removed."""
    doc = json.loads(doc_example())
    target = doc
    for key in path[:-1]:
        target = target[key]
    if delete:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return doc


INVALID = {
    "wrong format tag": mutate(["format"], "flexjoint.model/2"),
    "missing format": mutate(["format"], delete=True),
    "missing nodes": mutate(["nodes"], delete=True),
    "empty nodes": mutate(["nodes"], []),
    "negative E": mutate(["sections", 0, "E"], -2.1e11),
    "zero A": mutate(["sections", 0, "A"], 0.0),
    "negative shear area": mutate(["sections", 1, "Asy"], -1.0e-4),
    "two coordinates": mutate(["nodes", 0, "xyz"], [0.0, 0.0]),
    "negative node id": mutate(["nodes", 0, "id"], -1),
    "float node id": mutate(["nodes", 0, "id"], 1.5),
    "unknown dof name": mutate(["supports", 0, "fixed"], ["UX"]),
    "misspelt key": mutate(["elements", 1, "orientaton"], [0.0, 0.0, 1.0]),
    "one branch": mutate(["joints", 0, "branches"], [1]),
    "repeated branch": mutate(["joints", 0, "branches"], [1, 1]),
    "unknown joint model": mutate(["joints", 0, "model"], "rigid"),
    "non-positive uncoupled spring": mutate(["joints", 0, "parameters"], [1.0e4, 0.0, 1.5e4]),
    "wrong uncoupled count": mutate(["joints", 0, "parameters"], [1.0e4, 2.0e4]),
    "bad rigid name": mutate(["joints", 0, "rigid"], ["kq12"]),
    "zero ground spring": mutate(["supports", 0, "springs"], [{"dof": "uz", "k": 0.0}]),
    "load without value": mutate(["load_cases", 0, "loads"], [{"node": 3, "dof": "uz"}]),
    "load case without loads": mutate(["load_cases"], [{"name": "c"}]),
    # Constraints the generated schema carries from schemars attributes in src/frame/model.rs.
    "unknown key in a node": mutate(["nodes", 0, "label"], "a"),
    "unknown key in a dof label": mutate(["sensors", "joint", 0, "brnach"], 1),
    "missing section J": mutate(["sections", 0, "J"], delete=True),
    "node id above u64": mutate(["nodes", 0, "id"], 2**64),
    "zero orientation": mutate(["elements", 1, "orientation"], [0.0, 0.0, 0.0]),
    "repeated fixed dof": mutate(["supports", 0, "fixed"], ["ux", "ux"]),
    "non-positive kt": mutate(["joints", 0, "kt"], [[1.0e6, 1.0e6, 0.0], [1.0e6, 1.0e6, 1.0e6]]),
    "negative zone": mutate(["joints", 0, "zone"], [-0.01, 0.0]),
    "zero correction gain": mutate(["sensor_corrections"], [{"node": 3, "dof": "uz", "gain": 0.0}]),
}


@pytest.mark.parametrize("label", sorted(INVALID))
def test_invalid_documents_rejected_by_schema(validator, label):
    assert errors(validator, INVALID[label]), f"schema accepted: {label}"


def test_coupled_rules_in_schema(validator):
    doc = json.loads(doc_example())
    doc["joints"][0]["model"] = "coupled"
    doc["joints"][0]["parameters"] = [1.0e4, 2.0e4, 1.5e4]  # needs 6
    assert errors(validator, doc)
    doc["joints"][0]["parameters"] = [1.0e4, 0.0, 0.0, 2.0e4, 0.0, 1.5e4]
    doc["joints"][0]["rigid"] = ["kx12"]  # rigid only with the uncoupled model
    assert errors(validator, doc)


def test_rigid_springs_drop_from_parameters(validator):
    doc = json.loads(doc_example())
    doc["joints"][0]["rigid"] = ["kx12"]
    doc["joints"][0]["parameters"] = [2.0e4, 1.5e4]
    assert errors(validator, doc) == []
    model = flexjoint.Model.from_json(json.dumps(doc))
    assert model.joint_parameter_names(0) == ["ky12", "kz12"]
    assert model.n_dofs == 20  # rx of both branches tied into one DOF


@pytest.mark.parametrize("label", ["wrong format tag", "missing nodes", "negative E", "wrong uncoupled count"])
def test_invalid_documents_rejected_by_loader_too(label):
    with pytest.raises(flexjoint.FlexjointError):
        flexjoint.Model.from_json(json.dumps(INVALID[label]))
