"""The readings as the policy senses them (``TactileBatchEnv.sensed``, ``frame()["region_sensed"]``):
what the observation holds before its scales, recorded in the episode files (``RegionWrench.sensed``,
the encoding in ``tactile.model``), read back (``None`` for files without them), plotted by the
viewer and painted on the hand. A tennis ball rests on the still hand, so MFprox and MFpalm carry
its weight, RFprox touches it on and off, and FFdis feels nothing."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

os.environ.setdefault("MUJOCO_GL", "osmesa")

from tactile.episodes import handforces, viewer
from tactile.episodes import messages as M
from tactile.episodes.proto import episode_file_descriptor_set
from tactile.episodes.reader import read_episode
from tactile.episodes.recording import EpisodeRecorder
from tactile.shared import core
from tactile.sim.factory import make_batch_env
from tactile.sim.sensors import normal_axes, sense

from dummy_env import make_frame

REGIONS = ["MFprox", "MFpalm", "RFprox", "FFdis"]
NAMES = core.region_names()
ACTIVE = np.isin(NAMES, REGIONS)
QUIET = {"tactile_noise_force": 0.0, "tactile_noise_torque": 0.0}
STEPS = 16
META = {"run_id": "sensed-test", "object": json.dumps({"name": "tennis"}), "seed": "3"}


def record(path: Path, task: dict[str, Any], steps: int = STEPS) -> Any:
    """An episode of the still hand under ``task``, recorded as the evaluation records it (the frame
    before each step); the decoded ``Episode``."""
    env = make_batch_env({"name": "tennis"}, REGIONS, len(REGIONS), 1, 3, task)
    with EpisodeRecorder(path, META) as rec:
        for _ in range(steps):
            frame = env.frame(0)
            r = env.step(np.zeros((1, 20)))
            assert not r.extras["done"][0]
            rec.add_step(frame, np.zeros(20), {k: float(v[0]) for k, v in r.reward_terms.items()}, bool(r.goal_reached[0]), bool(r.dropped[0]))
    return read_episode(path)


def sensed(ep: Any) -> np.ndarray:
    return np.stack([s["region_sensed"] for s in ep.steps])


def wrench(ep: Any) -> np.ndarray:
    return np.stack([s["region_wrench"] for s in ep.steps])


def test_binary_readings_are_zero_or_one_in_slot_0(tmp_path: Path) -> None:
    ep = record(tmp_path / "binary.mcap", {"tactile_encoding": "binary"})  # with the default noise
    assert ep.tactile_encoding == "binary"
    s = sensed(ep)
    assert s.shape == (STEPS, 19, 6)
    assert set(np.unique(s[..., 0]).tolist()) == {0.0, 1.0}, "no contact switched on or none stayed off"
    assert not s[..., 1:].any()
    assert not s[:, ~ACTIVE].any(), "a region that is not sensed reads something"
    assert not s[:, NAMES.index("FFdis")].any()  # nothing touches it
    assert s[STEPS // 2 :, NAMES.index("MFpalm"), 0].all()  # the resting ball's weight


@pytest.mark.parametrize("k", [2])
def test_a_delayed_reading_is_the_clean_reading_of_k_steps_before(tmp_path: Path, k: int) -> None:
    ep = record(tmp_path / "late.mcap", {**QUIET, "tactile_encoding": "normal", "tactile_latency": k})
    assert ep.tactile_encoding == "normal"
    s, w = sensed(ep), wrench(ep)
    axes = normal_axes([NAMES[i] for i in np.flatnonzero(ACTIVE)])
    clean = np.zeros_like(w)
    clean[:, ACTIVE] = sense(w[:, ACTIVE].copy(), "normal", axes)
    for t in range(STEPS):
        np.testing.assert_array_equal(s[t], clean[max(0, t - k)], err_msg=f"step {t}")
    assert any(not np.array_equal(s[t], clean[t]) for t in range(STEPS)), "the delay never shows"
    assert not s[:, ~ACTIVE].any()


def test_a_saturated_normal_reading_never_exceeds_the_range(tmp_path: Path) -> None:
    rng_n = 0.25
    ep = record(tmp_path / "range.mcap", {"tactile_encoding": "normal", "tactile_range": rng_n, "tactile_resolution": 0.05})
    s, w = sensed(ep), wrench(ep)
    assert s[..., 0].max() <= rng_n and s[..., 0].min() >= 0.0
    assert s[..., 0].max() == pytest.approx(rng_n), "the range is never reached"
    assert np.linalg.norm(w[:, ACTIVE, :3], axis=-1).max() > 2 * rng_n  # the clean force goes well past it
    np.testing.assert_allclose(s[..., 0] / 0.05, np.round(s[..., 0] / 0.05), atol=1e-9)  # quantised
    assert not s[..., 1:].any() and not s[:, ~ACTIVE].any()


@pytest.mark.parametrize(
    "task",
    [
        {"tactile_encoding": "wrench6", "tactile_latency": 1},
        {"tactile_encoding": "binary"},
        {"tactile_encoding": "magnitude", "tactile_range": 0.3, "clip_obs": 0.05},
    ],
)
def test_the_readings_are_what_the_observation_holds_before_its_scales(task: dict[str, Any]) -> None:
    env = make_batch_env({"name": "tennis"}, REGIONS, 5, 3, 4, {"goal_timeout_s": 0.3, **task})  # auto-resets
    cfg = env.cfg
    for t in range(8):
        r = env.step(np.random.default_rng(t).uniform(-1, 1, (3, 20)))
        got = r.obs[:, env.base_dim : env.base_dim + 6 * len(REGIONS)].reshape(3, len(REGIONS), 6)
        want = env.sensed[:, env.active_idx].copy()
        if cfg.tactile_encoding != "binary":
            want[..., 0:3] *= cfg.tactile_force_scale
            want[..., 3:6] *= cfg.tactile_torque_scale
        want = want.astype(np.float32)
        if cfg.clip_obs > 0:
            want = want.clip(-cfg.clip_obs, cfg.clip_obs)
        np.testing.assert_array_equal(got, want, err_msg=f"step {t}")
        assert not env.sensed[:, ~ACTIVE].any()
        np.testing.assert_array_equal(env.frame(1)["region_sensed"], env.sensed[1])
    assert env.frame(0)["tactile_encoding"] == cfg.tactile_encoding


def _old_schema() -> Any:
    """The ``tactile.EpisodeStep`` schema as files were written before ``RegionWrench.sensed``."""
    fds = episode_file_descriptor_set()
    region = next(m for m in fds.file[0].message_type if m.name == "RegionWrench")
    keep = [f for f in region.field if f.name != "sensed"]
    del region.field[:]
    region.field.extend(keep)
    return fds


def test_a_file_written_before_the_readings_reads_with_none(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(0)
    with monkeypatch.context() as m:
        m.setattr(M, "schemas", lambda old=M.schemas: {**old(), "tactile.EpisodeStep": _old_schema()})
        run = tmp_path / "run"
        with EpisodeRecorder(run / "episodes" / "epoch-00000-ep-00.mcap", META) as rec:
            for step in range(3):
                rec.add_step(make_frame(step, rng), np.zeros(20), {"dist": -1.0}, False, False)
    with open(rec.path, "rb") as fh:  # the file's own schema has no field 11
        msg = next(iter(make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=[M.TOPIC_STEP])))[3]
    assert "sensed" not in msg.regions[0].DESCRIPTOR.fields_by_name and "force_x" in msg.regions[0].DESCRIPTOR.fields_by_name
    ep = read_episode(rec.path)
    assert len(ep.steps) == 3 and all(s["region_sensed"] is None for s in ep.steps)
    assert ep.tactile_encoding is None and "tactile_encoding" not in ep.model
    assert viewer.sensed_view_name(ep) is None
    with pytest.raises(ValueError, match="no sensed readings"):
        handforces.mean_readings(run, "sensed")
    assert handforces.mean_readings(run, "force")[1] == 3  # the clean force still paints
    # A file of today's schema whose frames carry no readings reads the same.
    with EpisodeRecorder(tmp_path / "new.mcap", META) as rec:
        rec.add_step(make_frame(0, rng), np.zeros(20), {}, False, False)
    assert read_episode(rec.path).steps[0]["region_sensed"] is None


def test_the_recorder_checks_the_readings(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    rec = EpisodeRecorder(tmp_path / "e.mcap", META)
    bad = make_frame(0, rng) | {"region_sensed": np.zeros((19, 3))}
    with pytest.raises(ValueError, match=r"region_sensed.*\(19, 6\)"):
        rec.add_step(bad, np.zeros(20), {}, False, False)
    nan = np.zeros((19, 6))
    nan[2, 0] = np.nan
    with pytest.raises(ValueError, match="region_sensed.*non-finite"):
        rec.add_step(make_frame(0, rng) | {"region_sensed": nan}, np.zeros(20), {}, False, False)
    with pytest.raises(ValueError, match="tactile_encoding"):
        rec.add_step(make_frame(0, rng) | {"region_sensed": np.zeros((19, 6)), "tactile_encoding": 3}, np.zeros(20), {}, False, False)
    reading = np.zeros((19, 6))
    reading[0, 0] = 1.0
    rec.add_step(make_frame(0, rng) | {"region_sensed": reading, "tactile_encoding": "binary"}, np.zeros(20), {}, False, False)
    with pytest.raises(ValueError, match="region_sensed.*within the episode"):
        rec.add_step(make_frame(1, rng) | {"tactile_encoding": "binary"}, np.zeros(20), {}, False, False)
    with pytest.raises(ValueError, match="tactile_encoding.*within the episode"):
        rec.add_step(make_frame(1, rng) | {"region_sensed": reading, "tactile_encoding": "normal"}, np.zeros(20), {}, False, False)
    path = rec.close()
    ep = read_episode(path)
    assert len(ep.steps) == 1 and ep.tactile_encoding == "binary"
    np.testing.assert_array_equal(ep.steps[0]["region_sensed"], reading)


class _Stream:
    """A stand-in for a Rerun recording stream that keeps what is sent."""

    def __init__(self) -> None:
        self.columns: dict[str, Any] = {}
        self.series: dict[str, Any] = {}

    def send_columns(self, path: str, indexes: Any, columns: Any) -> None:
        self.columns[path] = columns

    def log(self, path: str, value: Any, static: bool = False) -> None:
        self.series[path] = value

    def __getattr__(self, name: str) -> Any:
        return lambda *a, **k: None


def test_the_viewer_plots_each_sensed_region_next_to_the_clean_force(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    ep = record(tmp_path / "normal.mcap", {**QUIET, "tactile_encoding": "normal", "tactile_range": 0.25})
    viewer.load_episode(ep.path)  # readable as the viewer reads it
    ep = read_episode(ep.path, transforms=True)
    rec = _Stream()
    logged = viewer.log_episode(rec, viewer.Run(root=None, label="t"), ep, viewer.Style())
    for name in NAMES:
        assert (f"plots/sensed/{name}" in logged.entities) == (name in REGIONS), name
        assert f"plots/force/{name}" in logged.entities
    got = np.array(next(iter(rec.columns["plots/sensed/MFpalm"])).as_arrow_array().to_pylist(), dtype=np.float64).ravel()
    np.testing.assert_array_equal(got, sensed(ep)[:, NAMES.index("MFpalm"), 0])
    assert got.max() == pytest.approx(0.25)
    title = viewer.sensed_view_name(ep)
    assert title is not None and "F_n" in title and "normal, N)" in title
    viewer.blueprint(False, True, None, title)
    props = viewer.sensing_properties({"task": {"tactile_range": 0.25, "tactile_latency": 0}}, ep)
    assert props["tactile_encoding"] == "normal" and props["tactile_range"] == "0.25" and "F_n" in props["plots_sensed"]


def test_the_painted_hand_shows_the_fraction_of_steps_in_contact(tmp_path: Path) -> None:
    run = tmp_path / "run"
    eps = [record(run / "episodes" / f"epoch-00000-ep-0{i}.mcap", {"tactile_encoding": "binary"}, steps=8) for i in range(2)]
    (run / "spec.json").write_text(json.dumps({"object": {"name": "tennis"}}))
    means, steps, files, encoding = handforces.mean_readings(run, "sensed")
    assert steps == 16 and encoding == "binary" and len(files) == 2
    contact = np.concatenate([sensed(e)[..., 0] for e in eps]).mean(axis=0)
    for i, name in enumerate(NAMES):
        assert means[name] == (pytest.approx(contact[i]) if ACTIVE[i] else None), name
    assert 0.0 < means["MFpalm"] <= 1.0 and means["FFdis"] == 0.0
    job = handforces.force_job(str(run), str(tmp_path / "s.png"), "sensed")
    assert "fraction of steps in contact" in job["scale"] and "binary" in job["scale"]
    assert job["tactile_encoding"] == "binary" and job["reading"] == "sensed"
    assert handforces.force_job(str(run), str(tmp_path / "f.png"))["scale"] == "mean contact force (N) over the recorded episodes"
    out = tmp_path / "sensed.png"
    try:
        handforces.run_jobs([{"run": str(run), "out": str(out), "size": [180, 200], "reading": "sensed"}])
    except RuntimeError as e:  # no OpenGL context on this machine
        pytest.skip(f"offscreen rendering unavailable ({e}); install OSMesa: apt-get install libosmesa6")
    side = json.loads(Path(f"{out}.json").read_text())
    assert "fraction of steps in contact" in side["scale"] and side["tactile_encoding"] == "binary" and side["reading"] == "sensed"
