"""The shared definitions reach Python from the Rust core (the stubs are checked against the module by
``mypy.stubtest`` in tests/run_all.sh), and Python declares no copy of them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tactile import _core
from tactile.shared import core, settings

PACKAGE = Path(core.__file__).resolve().parents[1]


def _python_sources() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "proto" not in p.parts)


def _literals(tree: ast.AST) -> set[object]:
    """Constant values in a module, docstrings left out."""
    docs = {id(n.body[0].value) for n in ast.walk(tree) if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    return {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and id(n) not in docs}


def copies_in(source: str, name: str) -> list[str]:
    """What a module re-declares of the core: a run-folder file name or region prefix spelt as a
    literal, a setting's key declared as a class field, a module constant that `_core` exports
    assigned a literal."""
    files = {v for role, v in core.run_layout().items() if v != role}  # a role named like its folder is a key
    owned_strings = {_core.REGION_SITE_PREFIX, _core.REGION_OBJECT_SENSOR_PREFIX, *files}
    setting_keys = {s["key"] for section in ("task", "learner") for s in settings.schema(section)["settings"]}
    exported = {n for n in dir(_core) if n.isupper()}
    tree = ast.parse(source, name)
    problems = [f"{name}: literal {v!r}" for v in sorted(owned_strings & {v for v in _literals(tree) if isinstance(v, str)})]
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            fields = {t.target.id for t in node.body if isinstance(t, ast.AnnAssign) and isinstance(t.target, ast.Name)}
            problems += [f"{name}: class {node.name} declares setting `{k}`" for k in sorted(fields & setting_keys)]
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and isinstance(node.value, ast.Constant):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            problems += [f"{name}: {t.id} = {node.value.value!r}" for t in targets if isinstance(t, ast.Name) and t.id in exported]
    return problems


def test_python_declares_no_copy_of_the_cores_definitions():
    problems = [p for path in _python_sources() for p in copies_in(path.read_text(), str(path.relative_to(PACKAGE)))]
    assert problems == [], "read these from tactile._core instead"


def test_the_copy_check_finds_copies():
    bad = 'NUM_REGIONS = 19\nclass T:\n    control_dt: float = 0.05\nX = "metrics.jsonl"\ndef f():\n    """region: in a docstring is fine"""\n'
    assert copies_in(bad, "bad.py") == ["bad.py: literal 'metrics.jsonl'", "bad.py: class T declares setting `control_dt`", "bad.py: NUM_REGIONS = 19"]


def test_catalog_views():
    regions = core.regions()
    assert len(regions) == 19 and regions[0].name == "FFdis" and regions[-1].name == "THpalm"
    assert core.region("THprox").body == "robot0:thmiddle"
    assert core.resolve_regions(["fingertips"]) == ["FFdis", "MFdis", "RFdis", "LFdis", "THdis"]
    assert {o.name for o in core.objects()} == {"tennis", "golf", "golf_real", "softball", "ellipsoid", "cube"}
    assert core.config_id(["THdis", "FFdis"]) == core.config_id(["FFdis", "THdis"])


def test_unknown_names_raise_with_a_suggestion():
    with pytest.raises(ValueError, match="did you mean `THdis`"):
        core.resolve_regions(["THdist"])
    with pytest.raises(ValueError, match="expected one of tennis"):
        core.object_kind("basketball")


def test_events_are_checked_against_the_rust_protocol():
    line = core.encode_event("finished", score=1.5, epochs=3)
    assert line == '{"v":1,"event":"finished","score":1.5,"epochs":3}'
    with pytest.raises(ValueError, match="not a worker event"):
        core.encode_event("finished", score=1.5)
