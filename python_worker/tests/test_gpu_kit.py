"""``tactile.gpu.kit``: which pins a GPU node's kit holds, read from the pins, the node's freeze and
the installed packages' dependencies (the kit itself is built and installed in ``tests/gpu_kit.rs``)."""

from __future__ import annotations

import pytest

from tactile.gpu import kit


def test_pins_and_freezes_are_read_by_canonical_name_and_bad_lines_are_placed() -> None:
    pins = kit.read_pins("# c\nMCAP_protobuf.support==0.6.0\nnumpy == 2.4.6 ; python_version>'3'\n-e .\ntactile @ file:///x\n\n", "f.txt")
    assert pins == {"mcap-protobuf-support": "0.6.0", "numpy": "2.4.6", "tactile": "(local)"}
    with pytest.raises(ValueError, match=r"freeze.txt:2: `torch>=2` is not `name==version`"):
        kit.read_pins("numpy==1\ntorch>=2\n", "freeze.txt")


def test_the_walk_stops_at_what_the_node_has_and_lists_other_versions() -> None:
    pins = kit.read_pins((__import__("pathlib").Path(__file__).parents[1] / "requirements.txt").read_text(), "requirements.txt")
    # A node with nothing: every package the worker's GPU path reaches, torch's CUDA libraries too.
    bare = kit.select(pins, {})
    assert {"mujoco", "mujoco-warp", "warp-lang", "rl-games", "torch", "numpy", "absl-py"} <= set(bare.kit)
    assert any(n.startswith("nvidia-") for n in bare.kit)
    assert "maturin" not in bare.kit and "rerun-sdk" not in bare.kit, "tools and the viewer stay here"
    # A node with torch and numpy (other versions): torch's own dependencies come with it.
    node = kit.select(pins, {"torch": "2.11.0", "numpy": "2.5.0"})
    assert not any(n.startswith("nvidia-") for n in node.kit), node.kit
    assert "torch" not in node.kit and "numpy" not in node.kit and "mujoco" in node.kit
    assert {"name": "torch", "pinned": pins["torch"], "node": "2.11.0"} in node.runs_with
    assert node.node == {"numpy": "2.5.0", "torch": "2.11.0"}


def test_a_wheel_fits_by_its_own_tags() -> None:
    assert kit.wheel_fits("glfw-2.11.1-py2.py3-none-manylinux_2_28_x86_64.whl", "cp312")
    assert kit.wheel_fits("mcap-1.6.0-py3-none-any.whl", "cp312")
    assert kit.wheel_fits("tactile-0.1.0-cp311-abi3-manylinux_2_34_x86_64.whl", "cp312")
    assert kit.wheel_fits("lz4-4.4.5-cp312-cp312-manylinux2014_x86_64.whl", "cp312")
    assert not kit.wheel_fits("lz4-4.4.5-cp311-cp311-manylinux2014_x86_64.whl", "cp312")
    assert not kit.wheel_fits("old-1.0-py2-none-any.whl", "cp312")


def test_only_cpython_versions_are_taken() -> None:
    assert kit.python_tags("3.12") == ("3.12", "cp312")
    with pytest.raises(ValueError, match="MAJOR.MINOR"):
        kit.python_tags("3.12.1")
