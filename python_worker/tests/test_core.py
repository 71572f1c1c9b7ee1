"""The shared definitions reach Python from the Rust core, and the stubs describe the module."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tactile import _core, core


def test_stubs_list_exactly_what_the_native_module_exports():
    stub = (Path(core.__file__).parent / "_core.pyi").read_text()
    declared = set(re.findall(r"^def (\w+)\(", stub, re.M)) | set(re.findall(r"^(\w+): ", stub, re.M))
    exported = {n for n in dir(_core) if not n.startswith("_")}
    assert declared == exported


def test_catalog_views():
    regions = core.regions()
    assert len(regions) == 19 and regions[0].name == "FFdis" and regions[-1].name == "THpalm"
    assert core.region("THprox").body == "robot0:thmiddle"
    assert core.resolve_regions(["fingertips"]) == ["FFdis", "MFdis", "RFdis", "LFdis", "THdis"]
    assert {o.name for o in core.objects()} == {"tennis", "golf", "softball", "ellipsoid", "cube"}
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
