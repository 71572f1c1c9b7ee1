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


def _owned_strings() -> set[str]:
    """Names the core owns that no code spells as a literal: run-folder files, region prefixes,
    catalog object names (the default object among them), the version and the episode suffix."""
    files = {v for role, v in core.run_layout().items() if v != role}  # a role named like its folder is a key
    objects = set(core.object_names()) - set(core.object_shapes())  # the `ellipsoid` object is named after its shape
    return {_core.REGION_SITE_PREFIX, _core.REGION_OBJECT_SENSOR_PREFIX, _core.EPISODE_SUFFIX, _core.VERSION, *files, *objects}


def _vocabularies() -> dict[str, set[str]]:
    """Names the core owns that code compares one at a time (``if shape == "sphere"``) but never
    lists: a literal collection of two or more of them is a copy of the core's list."""
    return {"object shapes": set(core.object_shapes()), "region names": set(core.region_names())}


def _folder_copies(tree: ast.AST, name: str) -> list[str]:
    """A run folder's entry spelt in a path: ``root / "episodes"``, ``p.name == "episodes"``,
    ``Path(root, "episodes")``, ``os.path.join(root, "episodes")``."""
    entries = set(core.run_layout().values())
    out = []
    for node in ast.walk(tree):
        operands: list[ast.AST] = []
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            operands = [node.left, node.right]
        elif isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
        elif isinstance(node, ast.Call):
            f = node.func
            callee = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            operands = list(node.args) if callee in ("Path", "join", "joinpath", "PurePath") else []
        out += [f"{name}: line {getattr(node, 'lineno', '?')}: {o.value!r} is a run folder's entry (RunPaths)" for o in operands
                if isinstance(o, ast.Constant) and o.value in entries]  # fmt: skip
    return out


def _listed_vocabulary(tree: ast.AST, name: str) -> list[str]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            values = {e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
            out += [f"{name}: line {node.lineno}: a list of {what}" for what, vocab in _vocabularies().items() if len(values & vocab) >= 2]
    return out


def _owned_suffixes() -> set[str]:
    """File-name endings the core owns (a glob such as ``"*.mcap"`` spells one)."""
    names = [*core.run_layout().values(), core.checkpoint_file(0), core.episode_file(0, 0)]
    return {Path(n).suffix for n in names if Path(n).suffix}


def _exit_codes() -> set[int]:
    return {_core.EXIT_BAD_INPUT, _core.EXIT_INTERRUPTED}


def _owned_numbers() -> dict[int, str]:
    """Core constants that a bare number in arithmetic, a shape or a setting's value would copy."""
    return {_core.NUM_REGIONS: "NUM_REGIONS", _core.STUDY_DENSE_UNITS: "STUDY_DENSE_UNITS", _core.STUDY_LSTM_UNITS: "STUDY_LSTM_UNITS"}


def _string_parts(tree: ast.AST, docs: set[int]) -> list[str]:
    """Every string constant outside docstrings, the literal parts of f-strings included."""
    return [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs]


def _docstrings(tree: ast.AST) -> set[int]:
    return {id(n.body[0].value) for n in ast.walk(tree) if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}  # fmt: skip


def _int(node: ast.AST | None) -> int | None:
    return node.value if isinstance(node, ast.Constant) and type(node.value) is int else None


def _number_copies(tree: ast.AST, name: str, setting_keys: set[str]) -> list[str]:
    """Core constants spelt as numbers where they mean the constant: an operand of arithmetic, an
    element of a tuple or list (a shape), a setting's value (``{"dense_units": 1024}``,
    ``lstm_units=512``), or an exit code given to ``sys.exit``/``exit``/``SystemExit`` or returned
    by a ``main``."""
    owned, codes, out = _owned_numbers(), _exit_codes(), []
    for node in ast.walk(tree):
        found: list[tuple[int | None, set[int] | dict[int, str]]] = []
        if isinstance(node, ast.BinOp):
            found += [(_int(node.left), owned), (_int(node.right), owned)]
        elif isinstance(node, (ast.Tuple, ast.List)):
            found += [(_int(e), owned) for e in node.elts]
        elif isinstance(node, ast.Dict):
            found += [(_int(v), owned) for k, v in zip(node.keys, node.values) if isinstance(k, ast.Constant) and k.value in setting_keys]
        elif isinstance(node, ast.Call):
            found += [(_int(k.value), owned) for k in node.keywords if k.arg in setting_keys]
            f = node.func
            callee = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
            if callee in ("exit", "_exit", "SystemExit") and node.args:
                found.append((_int(node.args[0]), codes))
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("main"):
            found += [(_int(r.value), codes) for r in ast.walk(node) if isinstance(r, ast.Return)]
        for value, kind in found:
            if value is not None and value in kind:
                what = owned[value] if isinstance(kind, dict) else "an exit code (core.EXIT_*)"
                out.append(f"{name}: line {getattr(node, 'lineno', '?')}: {value} is {what}")
    return out


def copies_in(source: str, name: str) -> list[str]:
    """What a module re-declares of the core: a name the core owns spelt as a literal (a run-folder
    file, a region prefix, an object name, the default object, the version), a run folder's entry
    spelt in a path, a list of the core's shapes or regions, a glob or file name pattern of the
    core's files, a core constant as a bare number where it means the constant, a setting's key
    declared as a class field, a module constant that `_core` exports assigned a literal."""
    setting_keys = {s["key"] for section in ("task", "learner") for s in settings.schema(section)["settings"]}
    exported = {n for n in dir(_core) if n.isupper()}
    tree = ast.parse(source, name)
    strings = _string_parts(tree, _docstrings(tree))
    problems = [f"{name}: literal {v!r}" for v in sorted(_owned_strings() & set(strings))]
    suffixes = tuple(_owned_suffixes())
    problems += [f"{name}: pattern {v!r} of the core's file names" for v in sorted(set(strings))
                 if ("*" in v and v.endswith(suffixes)) or core.checkpoint_epoch(v) is not None or core.parse_episode_file(v) is not None]  # fmt: skip
    problems += _number_copies(tree, name, setting_keys) + _folder_copies(tree, name) + _listed_vocabulary(tree, name)
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            fields = {t.target.id for t in node.body if isinstance(t, ast.AnnAssign) and isinstance(t.target, ast.Name)}
            problems += [f"{name}: class {node.name} declares setting `{k}`" for k in sorted(fields & setting_keys)]
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and isinstance(node.value, ast.Constant):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            problems += [f"{name}: {t.id} = {node.value.value!r}" for t in targets if isinstance(t, ast.Name) and t.id in exported]
    return problems


PENDING: dict[str, list[str]] = {}
"""Copies known and being removed in their own change: exactly these, so that a new one still fails."""


def test_python_declares_no_copy_of_the_cores_definitions():
    problems = {}
    for path in _python_sources():
        rel = str(path.relative_to(PACKAGE))
        found = copies_in(path.read_text(), rel)
        if found != PENDING.get(rel, []):
            problems[rel] = found
    assert problems == {}, "read these from tactile._core instead"


def test_the_copy_check_finds_copies():
    bad = 'NUM_REGIONS = 19\nclass T:\n    control_dt: float = 0.05\nX = "metrics.jsonl"\ndef f():\n    """region: in a docstring is fine"""\n'
    assert copies_in(bad, "bad.py") == ["bad.py: literal 'metrics.jsonl'", "bad.py: class T declares setting `control_dt`", "bad.py: NUM_REGIONS = 19"]


@pytest.mark.parametrize(
    ("source", "found"),
    [
        ('def f(object="tennis"):\n    pass\n', "literal 'tennis'"),
        ('SHAPES = ("sphere", "ellipsoid", "box")\n', "a list of object shapes"),
        ('FINGERTIPS = ["FFdis", "MFdis", "RFdis"]\n', "a list of region names"),
        ('def f(p):\n    return p.parent.name == "episodes"\n', "'episodes' is a run folder's entry"),
        ('VERSION_SEEN = "0.1.0"\n', "literal '0.1.0'"),
        ('def f(root):\n    return root / "episodes"\n', "'episodes' is a run folder's entry"),
        ('def f(d):\n    return d.glob("*.mcap")\n', "pattern '*.mcap'"),
        ('def f(d):\n    return sorted(d.glob("*.pt"))\n', "pattern '*.pt'"),
        ('NAME = "epoch-00012.pt"\n', "pattern 'epoch-00012.pt'"),
        ('import sys\ndef f():\n    sys.exit(2)\n', "2 is an exit code"),
        ('def main():\n    return 2\n', "2 is an exit code"),
        ('def f():\n    raise SystemExit(3)\n', "3 is an exit code"),
        ('LAYOUT = [("region_wrench", 6 * 19)]\n', "19 is NUM_REGIONS"),
        ('import numpy as np\nW = np.zeros((4, 19, 6))\n', "19 is NUM_REGIONS"),
        ('NET = {"dense_units": 1024, "lstm_units": 512}\n', "1024 is STUDY_DENSE_UNITS"),
        ('def f(cls):\n    return cls(lstm_units=512)\n', "512 is STUDY_LSTM_UNITS"),
    ],
)
def test_the_copy_check_finds_each_kind_of_copy(source: str, found: str) -> None:
    problems = copies_in(source, "bad.py")
    assert any(found in p for p in problems), problems


def test_the_copy_check_leaves_what_is_not_a_copy():
    fine = (
        'import sys\nNJMAX = 512\ndef main():\n    return 0\ndef f(x, shape):\n    """tennis and *.mcap in a docstring"""\n'
        '    return x * 2, shape == "sphere", {"episodes": 3}, sys.exit(0)\n'
    )
    assert copies_in(fine, "fine.py") == []


def test_region_and_object_views_hold_exactly_the_cores_fields():
    import dataclasses
    import json

    region_keys = set(json.loads(_core.regions_json())[0])
    object_keys = set(json.loads(_core.objects_json())[0])
    assert {f.name for f in dataclasses.fields(core.Region)} - {"index"} == region_keys
    assert {f.name for f in dataclasses.fields(core.ObjectKind)} == object_keys
    with pytest.raises(RuntimeError, match="rebuild"):
        core._from_record(core.ObjectKind, {"name": "x"})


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
