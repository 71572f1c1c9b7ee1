"""``tactile.episodes.viewer``: episodes and learning curves as Rerun recordings, checked with Rerun's CLI.

``make_run`` builds a small run folder (spec.json, scene.xml, metrics.jsonl and one episode of the
real environment, recorded with ``tactile.episodes.recording``); ``tests/view.rs`` uses it too.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tactile.episodes import viewer

RERUN = viewer.find_viewer()
STEPS = 24


def make_run(run_dir: str | os.PathLike[str], steps: int = STEPS, seed: int = 0, epochs: int = 5) -> Path:
    """A run folder with one recorded episode of the real environment (random actions): ``steps``
    steps, or fewer when the episode ends first; a success at step 5 and a drop at the last step
    are marked by hand. ``episode_length(run_dir)`` is the number of steps recorded."""
    from tactile.episodes.recording import EpisodeRecorder
    from tactile.shared import core
    from tactile.sim.factory import make_batch_env

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    regions = ["FFdis", "THdis", "MFdis"]
    obj = {**core.object_spec("tennis"), "com_offset": [0.0, 0.0, 0.004]}
    spec = {
        "schema_version": 1, "run_id": run_dir.name, "sweep": "viewer-test",
        "config": {"id": core.config_id(regions), "label": "+".join(regions), "regions": regions},
        "object": obj, "seed": seed,
    }  # fmt: skip
    (run_dir / "spec.json").write_text(json.dumps(spec, indent=2))
    env = make_batch_env(obj, regions, 5, 1, seed)
    (run_dir / "scene.xml").write_text(env.scene_xml())
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    meta = {"run_id": run_dir.name, "config": json.dumps(spec["config"]), "object": json.dumps(obj),
            "seed": str(seed), "epoch": str(epochs - 1), "episode": "0"}  # fmt: skip
    path = run_dir / "episodes" / f"epoch-{epochs - 1:05d}-ep-00.mcap"
    with EpisodeRecorder(path, meta) as rec:
        for i in range(steps):
            frame = env.frame(0)
            r = env.step(rng.uniform(-1, 1, size=(1, 20)))
            frame = {**frame, "rot_error": float(r.rot_error[0]), "pos_error": float(r.pos_error[0])}
            rec.add_step(
                frame,
                rng.uniform(-1, 1, 20),
                {k: float(v[0]) for k, v in r.reward_terms.items()},
                goal_reached=bool(r.goal_reached[0]) or i == 5,
                dropped=i == steps - 1 or bool(r.dropped[0]),
            )
            if bool(r.terminated[0]) or bool(r.truncated[0]):
                break  # the env resets itself: the episode is over
    with open(run_dir / "metrics.jsonl", "w") as f:
        for e in range(epochs):
            f.write(json.dumps({"epoch": e, "env_steps": 1000 * (e + 1), "consecutive_successes": 0.1 * e,
                                "episode_return": -5.0 + e, "kl": 0.01}) + "\n")  # fmt: skip
    return run_dir


def episode_length(run_dir: Path) -> int:
    from tactile.episodes.reader import read_episode

    return int(read_episode(next((Path(run_dir) / "episodes").glob("*.mcap"))).summary["steps"])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_run(tmp_path_factory.mktemp("viewer") / "run-a")


def rrd_print(path: Path) -> str:
    assert RERUN is not None, "the rerun CLI is missing"
    out = subprocess.run([RERUN, "rrd", "print", "-v", os.fspath(path)], capture_output=True, text=True,
                         env=viewer.analytics_off_env(), timeout=60)  # fmt: skip
    assert out.returncode == 0, out.stderr
    return out.stdout + out.stderr


def chunk_rows(text: str) -> dict[str, int]:
    """``entity@Archetype:component`` -> rows over all chunks, from `rerun rrd print -v`."""
    rows: dict[str, int] = {}
    for m in re.finditer(r"Chunk\(\S+\) with (\d+) rows \([^)]*\) - \S+ - data columns: \[([^\]]*)\]", text):
        for col in m.group(2).split():
            rows[col] = rows.get(col, 0) + int(m.group(1))
    return rows


def test_save_writes_a_recording_rerun_accepts(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "ep.rrd"
    assert viewer.main([os.fspath(run_dir), "--save", os.fspath(out), "--quiet"]) == 0
    assert RERUN is not None
    v = subprocess.run([RERUN, "rrd", "verify", os.fspath(out)], capture_output=True, text=True, env=viewer.analytics_off_env(), timeout=60)
    assert v.returncode == 0, v.stderr
    text = rrd_print(out)
    for entity in ("/world/hand/ffdistal", "/world/hand/palm", "/world/hand/thdistal", "/world/object", "/world/object/shape",
                   "/world/object/com", "/world/target", "/world/target/shape", "/world/regions/FFdis", "/world/regions/THpalm",
                   "/world/forces/FFdis", "/plots/force/FFdis", "/plots/reward/total", "/plots/error/rotation", "/events",
                   "/plots/events/success", "/plots/events/drop", "/curves/consecutive_successes"):  # fmt: skip
        assert entity in text, f"{entity} missing in rrd print output"
    assert "Mesh3D" in text and "Transform3D" in text and "Arrows3D" in text and "Boxes3D" in text
    rows = chunk_rows(text)
    n = episode_length(run_dir)
    assert n == STEPS  # the random episode is not cut short (else the drop below is the env's)
    # One transform per step for a body, one force sample per step for a region.
    assert rows.get("/world/hand/ffdistal@Transform3D:translation") == STEPS, rows
    assert rows.get("/world/hand/ffdistal@Mesh3D:vertex_positions") == 1, rows
    assert rows.get("/world/object@Transform3D:quaternion") == STEPS, rows
    assert rows.get("/world/regions/FFdis@Boxes3D:colors") == STEPS, rows
    assert rows.get("/world/forces/FFdis@Arrows3D:vectors") == STEPS, rows
    assert rows.get("/plots/force/FFdis@Scalars:scalars") == STEPS, rows
    assert rows.get("/plots/reward/total@Scalars:scalars") == STEPS, rows
    assert rows.get("/plots/events/success@Scalars:scalars") == 1, rows
    assert rows.get("/plots/events/drop@Scalars:scalars") == 1, rows


def test_meshes_come_from_the_installed_hand(run_dir: Path) -> None:
    from tactile.episodes.viewer_meshes import load_scene_model, scene_geometry

    model, source, warnings = load_scene_model(run_dir, None)
    assert model is not None and source.endswith("scene.xml") and not warnings
    geo = scene_geometry(model, source)
    assert {"robot0:ffdistal", "robot0:palm", "robot0:thdistal", "robot0:forearm"} <= set(geo.bodies)
    m = geo.bodies["robot0:ffdistal"]
    assert m.vertices.shape[1] == 3 and m.triangles.max() < len(m.vertices) and len(m.triangles) > 100
    # The distal phalanx mesh sits within a few cm of its body origin.
    assert np.abs(m.vertices).max() < 0.05
    assert np.allclose(geo.object_com, [0.0, 0.0, 0.004])
    assert set(geo.region_half_size) >= {"FFdis", "THdis", "THpalm"}


def test_no_episodes_tells_how_to_record(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "spec.json").write_text("{}")
    assert viewer.main([os.fspath(tmp_path), "--save", os.fspath(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err
    assert "no recorded episodes" in err and "evaluate --run-dir" in err and "--record" in err


def test_damaged_episode_is_a_clear_error(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "run" / "episodes" / "epoch-00000-ep-00.mcap"
    bad.parent.mkdir(parents=True)
    data = next((run_dir / "episodes").glob("*.mcap")).read_bytes()
    bad.write_bytes(data[: len(data) // 2])
    (tmp_path / "run" / "spec.json").write_text("{}")
    assert viewer.main([os.fspath(tmp_path / "run"), "--save", os.fspath(tmp_path / "x.rrd")]) == 2
    err = capsys.readouterr().err
    assert "damaged" in err and "Record the episode again" in err
    assert not (tmp_path / "x.rrd").exists()


def test_missing_display_suggests_save(run_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert viewer.main([os.fspath(run_dir)]) == 2
    assert "--save FILE.rrd" in capsys.readouterr().err


def test_unknown_epoch_lists_the_recorded_ones(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert viewer.main([os.fspath(run_dir), "--epoch", "99", "--save", os.fspath(tmp_path / "x.rrd")]) == 2
    assert "recorded epochs: 4" in capsys.readouterr().err


def test_curves_of_two_runs(run_dir: Path, tmp_path: Path) -> None:
    other = tmp_path / "run-b"
    other.mkdir()
    (other / "spec.json").write_text(json.dumps({"run_id": "run-b", "config": {"label": "none"}, "object": {"name": "tennis"}, "seed": 1}))
    (other / "metrics.jsonl").write_text("".join(json.dumps({"epoch": e, "consecutive_successes": 0.2 * e}) + "\n" for e in range(3)))
    out = tmp_path / "curves.rrd"
    assert viewer.main([os.fspath(run_dir), os.fspath(other), "--curves", "--save", os.fspath(out), "--quiet"]) == 0
    rows = chunk_rows(rrd_print(out))
    a = [k for k in rows if k.startswith("/curves/consecutive_successes/") and k.endswith("Scalars:scalars") and "none" not in k]
    b = [k for k in rows if k.startswith("/curves/consecutive_successes/") and k.endswith("Scalars:scalars") and "none" in k]
    assert len(a) == 1 and rows[a[0]] == 5 and len(b) == 1 and rows[b[0]] == 3, rows


def test_errors_from_poses_match_the_env(run_dir: Path) -> None:
    """Recordings without errors get them from the poses, with the task's definition. make_run
    records the errors after each step with the frame before it, hence the shift by one."""
    ep = viewer.load_episode(next((run_dir / "episodes").glob("*.mcap")))
    d = viewer.pose_errors(ep)
    assert d is not None
    rot = np.array([s["rot_error"] for s in ep.steps])
    pos = np.array([s["pos_error"] for s in ep.steps])
    assert np.allclose(d["rot_error"][1:], rot[:-1], atol=1e-6) and np.allclose(d["pos_error"][1:], pos[:-1], atol=1e-6)


def test_analytics_are_off_for_children() -> None:
    env = viewer.analytics_off_env({"FORCE_RERUN_ANALYTICS": "1", "PATH": "/bin"})
    assert "FORCE_RERUN_ANALYTICS" not in env and env["CI"]


def test_force_colours() -> None:
    c = viewer.force_colors(np.array([0.0, 2.5, 5.0, 50.0]), 5.0, True)
    assert tuple(c[2, :3]) == (255, 0, 0) and tuple(c[3, :3]) == (255, 0, 0)
    assert c[1, 0] == 255 and c[1, 1] > 200 and c[1, 2] == 0  # yellow at half
    assert c[0, 2] > c[0, 0]  # blue-grey at zero
    assert (viewer.force_colors(np.array([3.0]), 5.0, False)[0, 3]) < 100


if __name__ == "__main__":  # `python test_viewer.py DIR [STEPS]`: make a run folder (tests/view.rs)
    made = make_run(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else STEPS)
    print(json.dumps({"run_dir": os.fspath(made), "steps": episode_length(made)}))
