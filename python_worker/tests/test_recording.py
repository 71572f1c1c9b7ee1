"""Episode recordings: written by ``EpisodeRecorder``, read back with the plain ``mcap`` reader and
the protobuf schemas stored in the file (not the writer's message classes)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from tactile.episodes import proto
from tactile.episodes.messages import CHANNELS, PER_STEP_TOPICS
from tactile.episodes.reader import read_episode
from tactile.episodes.recording import EpisodeRecorder

from dummy_env import BODIES, DT, JOINTS, REGIONS, make_frame

N_STEPS = 30
SUCCESS_STEPS = {7, 19}
DROP_STEP = 29
TERMS = ("dist", "rot", "action", "success", "drop")
METADATA = {"run_id": "tennis-ffdis-s0", "config": "FFdis+THdis", "object": "tennis", "seed": "0"}


def record(path, n_steps: int = N_STEPS, shape: str = "sphere", **kwargs):
    """Writes an episode; returns (final path, frames, actions, reward terms)."""
    rng = np.random.default_rng(1)
    frames, actions, terms = [], [], []
    with EpisodeRecorder(path, METADATA, **kwargs) as rec:
        for step in range(n_steps):
            frame = make_frame(step, rng, shape)
            if step % 2:
                del frame["rot_error"], frame["pos_error"]  # optional keys
            action = rng.uniform(-1, 1, size=20).astype(np.float32)
            rt = {name: float(rng.normal()) for name in TERMS}
            rec.add_step(
                frame, action, rt, goal_reached=step in SUCCESS_STEPS, dropped=step == DROP_STEP
            )
            frames.append(frame)
            actions.append(action)
            terms.append(rt)
        assert rec.tmp_path.exists() and not rec.path.exists()
        final = rec.close()
    return final, frames, actions, terms


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    path = tmp_path_factory.mktemp("ep") / "episode_000.mcap"
    return record(path)


def decoded(path, topic):
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        it = reader.iter_decoded_messages(topics=[topic])
        return [(m.log_time, m.publish_time, d) for _, _, m, d in it]


def test_file_is_renamed_atomically(episode):
    final, *_ = episode
    assert final.name == "episode_000.mcap" and final.exists()
    assert not final.with_name(final.name + ".tmp").exists()


def test_channels_schemas_counts(episode):
    final, *_ = episode
    with open(final, "rb") as fh:
        summary = make_reader(fh).get_summary()
    topics = {ch.topic: ch for ch in summary.channels.values()}
    assert set(topics) == set(CHANNELS)
    stats = summary.statistics.channel_message_counts
    counts = {ch.topic: stats.get(cid, 0) for cid, ch in summary.channels.items()}
    for topic, ch in topics.items():
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "protobuf"
        assert schema.encoding == "protobuf"
        assert schema.name == CHANNELS[topic]
    for topic in PER_STEP_TOPICS:
        assert counts[topic] == N_STEPS, topic
    assert counts["/episode/events"] == len(SUCCESS_STEPS) + 1
    assert summary.statistics.message_count == N_STEPS * len(PER_STEP_TOPICS) + 3


def test_zstd_chunks(episode):
    final, *_ = episode
    with open(final, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary.chunk_indexes
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert sum(c.compressed_size for c in summary.chunk_indexes) < sum(
        c.uncompressed_size for c in summary.chunk_indexes
    )


def test_metadata_records(episode):
    final, frames, _, terms = episode
    with open(final, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert meta["tactile.run"] == METADATA
    model = meta["tactile.model"]
    assert json.loads(model["joint_names"]) == JOINTS
    assert json.loads(model["region_names"]) == REGIONS
    assert json.loads(model["body_names"]) == BODIES
    assert json.loads(model["region_frames"])[0] == "region:FFdis"
    assert json.loads(model["object_shape"]) == "sphere"
    assert json.loads(model["object_size"]) == pytest.approx([0.035, 0, 0])
    s = meta["tactile.summary"]
    assert s["steps"] == str(N_STEPS) and s["successes"] == "2" and s["drops"] == "1"
    assert float(s["return"]) == pytest.approx(sum(sum(t.values()) for t in terms))
    assert float(s["sim_time_s"]) == pytest.approx(frames[-1]["time"])


def test_step_messages_decode_to_what_was_written(episode):
    final, frames, actions, terms = episode
    msgs = decoded(final, "/episode/step")
    assert len(msgs) == N_STEPS
    times = [t for t, _, _ in msgs]
    assert all(b > a for a, b in zip(times, times[1:]))
    for (log_time, pub_time, m), frame, action, rt in zip(msgs, frames, actions, terms):
        assert log_time == pub_time == round(frame["time"] * 1e9)
        assert m.step == frame["step"] and m.time == frame["time"]
        np.testing.assert_array_equal(m.qpos, frame["qpos"])
        np.testing.assert_array_equal(m.ctrl, frame["ctrl"])
        np.testing.assert_array_equal(m.action, action.astype(np.float64))
        assert [r.name for r in m.regions] == REGIONS
        assert [r.active for r in m.regions] == frame["active"].tolist()
        for r, w in zip(m.regions, frame["region_wrench"]):
            got = [r.force_x, r.force_y, r.force_z, r.torque_x, r.torque_y, r.torque_z]
            assert got == w.tolist()
            assert r.force_magnitude == pytest.approx(np.linalg.norm(w[:3]))
            assert r.torque_magnitude == pytest.approx(np.linalg.norm(w[3:]))
        assert {t.name: t.value for t in m.reward_terms} == rt
        assert [t.name for t in m.reward_terms] == list(TERMS)
        assert m.reward == pytest.approx(sum(rt.values()))
        assert m.goal_reached == (frame["step"] in SUCCESS_STEPS)
        assert m.dropped == (frame["step"] == DROP_STEP)
        if "rot_error" in frame:
            assert m.HasField("rot_error") and m.rot_error == frame["rot_error"]
            assert m.pos_error == frame["pos_error"]
        else:
            assert not m.HasField("rot_error") and not m.HasField("pos_error")


def test_poses_convert_wxyz_to_xyzw(episode):
    final, frames, *_ = episode
    for topic, key in (("/object/pose", "object"), ("/target/pose", "target")):
        msgs = decoded(final, topic)
        assert len(msgs) == N_STEPS
        for (_, _, m), frame in zip(msgs, frames):
            assert m.frame_id == "world"
            p, q = m.pose.position, m.pose.orientation
            assert [p.x, p.y, p.z] == frame[f"{key}_pos"].tolist()
            w, x, y, z = frame[f"{key}_quat"]
            assert [q.x, q.y, q.z, q.w] == [x, y, z, w]
            assert m.timestamp.ToNanoseconds() == round(frame["time"] * 1e9)


def test_tf_has_every_frame(episode):
    final, frames, *_ = episode
    msgs = decoded(final, "/tf")
    assert len(msgs) == N_STEPS
    _, _, m = msgs[3]
    frame = frames[3]
    by_child = {t.child_frame_id: t for t in m.transforms}
    expected = set(BODIES) | {"object", "target"} | {f"region:{r}" for r in REGIONS}
    assert set(by_child) == expected and len(m.transforms) == len(expected)
    assert {t.parent_frame_id for t in m.transforms} == {"world"}
    t = by_child["region:THdis"]
    i = REGIONS.index("THdis")
    assert [t.translation.x, t.translation.y, t.translation.z] == frame["region_pos"][i].tolist()
    w, x, y, z = frame["region_quat"][i]
    assert [t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w] == [x, y, z, w]
    b = by_child["robot0:ffdistal"]
    w, x, y, z = frame["body_quat"][BODIES.index("robot0:ffdistal")]
    assert [b.rotation.x, b.rotation.y, b.rotation.z, b.rotation.w] == [x, y, z, w]


def _rotate(q_wxyz, v):
    w, x, y, z = q_wxyz
    u = np.array([x, y, z])
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def test_scene_draws_object_target_regions_and_forces(episode):
    final, frames, *_ = episode
    msgs = decoded(final, "/scene")
    assert len(msgs) == N_STEPS
    _, _, m = msgs[5]
    frame = frames[5]
    ents = {e.id: e for e in m.entities}
    assert set(ents) == {"object", "target", "hand", "regions", "forces"}
    (ball,) = ents["object"].spheres
    assert [ball.size.x, ball.size.y, ball.size.z] == pytest.approx([0.07] * 3)
    (ghost,) = ents["target"].spheres
    assert ghost.color.a < 1.0
    assert len(ents["hand"].spheres) == len(BODIES)
    cubes = ents["regions"].cubes
    assert len(cubes) == len(REGIONS)
    fmag = np.linalg.norm(frame["region_wrench"][:, :3], axis=1)
    # an unsensed region is grey and faint; sensed ones are coloured
    assert cubes[1].color.a < cubes[0].color.a
    arrows = ents["forces"].arrows
    drawn = np.flatnonzero(fmag >= 0.01)
    assert len(arrows) == len(drawn) > 0
    for arrow, i in zip(arrows, drawn):
        tail = arrow.pose.position
        assert [tail.x, tail.y, tail.z] == frame["region_pos"][i].tolist()
        o = arrow.pose.orientation
        along = _rotate([o.w, o.x, o.y, o.z], np.array([1.0, 0, 0]))  # arrows point along +x
        world_force = _rotate(frame["region_quat"][i], frame["region_wrench"][i, :3])
        np.testing.assert_allclose(along, world_force / np.linalg.norm(world_force), atol=1e-9)
        assert arrow.shaft_length + arrow.head_length == pytest.approx(min(fmag[i] * 0.01, 0.05))
    from tactile.shared import core  # region box sizes come from the catalog
    half = core.region("FFdis").half_size
    assert [cubes[0].size.x, cubes[0].size.y, cubes[0].size.z] == pytest.approx([2 * h for h in half])


@pytest.mark.parametrize("shape", ["box", "ellipsoid"])
def test_scene_object_shapes(tmp_path, shape):
    final, frames, *_ = record(tmp_path / f"{shape}.mcap", n_steps=2, shape=shape)
    _, _, m = decoded(final, "/scene")[0]
    obj = {e.id: e for e in m.entities}["object"]
    prim = obj.cubes if shape == "box" else obj.spheres
    assert len(obj.cubes) + len(obj.spheres) == 1
    (p,) = prim
    assert [p.size.x, p.size.y, p.size.z] == pytest.approx((2 * frames[0]["object_size"]).tolist())


def test_events_only_at_success_and_drop(episode):
    final, frames, *_ = episode
    msgs = decoded(final, "/episode/events")
    expected = sorted(SUCCESS_STEPS) + [DROP_STEP]
    assert [t for t, _, _ in msgs] == [round(frames[s]["time"] * 1e9) for s in expected]
    levels = [m.level for _, _, m in msgs]
    assert levels == [2, 2, 3]  # foxglove.Log: INFO = 2, WARNING = 3
    assert msgs[0][2].message.startswith("success 1 at step 7")
    assert msgs[-1][2].message.startswith("drop at step 29")


def test_read_episode(episode):
    final, frames, actions, terms = episode
    ep = read_episode(final)
    assert ep.metadata["tactile.run"] == METADATA
    assert ep.model["region_names"] == REGIONS and ep.model["joint_names"] == JOINTS
    assert ep.summary["steps"] == N_STEPS and ep.summary["successes"] == 2
    assert ep.compression == ["zstd"]
    assert {t: c["message_count"] for t, c in ep.channels.items()} == {
        **{t: N_STEPS for t in PER_STEP_TOPICS},
        "/episode/events": 3,
    }
    assert ep.channels["/episode/step"]["schema"] == "tactile.EpisodeStep"
    assert len(ep.steps) == N_STEPS
    s = ep.steps[4]
    np.testing.assert_array_equal(s["region_wrench"], frames[4]["region_wrench"])
    np.testing.assert_array_equal(s["qpos"], frames[4]["qpos"])
    assert s["reward_terms"] == terms[4] and s["rot_error"] == frames[4]["rot_error"]
    assert ep.steps[5]["rot_error"] is None
    w, x, y, z = frames[4]["object_quat"]
    np.testing.assert_array_equal(ep.object_pose["orientation_xyzw"][4], [x, y, z, w])
    assert ep.object_pose["position"].shape == (N_STEPS, 3)
    assert [e["level"] for e in ep.events] == ["INFO", "INFO", "WARNING"]
    assert ep.start_time_ns == round(DT * 1e9)
    assert ep.end_time_ns == round(N_STEPS * DT * 1e9)


def test_time_base_offsets_log_times(tmp_path):
    base = 1_700_000_000 * 10**9
    final, frames, *_ = record(tmp_path / "based.mcap", n_steps=3, time_base_ns=base)
    msgs = decoded(final, "/episode/step")
    assert [t for t, _, _ in msgs] == [base + round(f["time"] * 1e9) for f in frames]
    assert read_episode(final).model["time_base_ns"] == base


def test_exception_mid_episode_leaves_no_file(tmp_path):
    path = tmp_path / "crash.mcap"
    rng = np.random.default_rng(0)
    with pytest.raises(RuntimeError, match="simulated crash"), EpisodeRecorder(path, METADATA) as rec:
        for step in range(5):
            rec.add_step(make_frame(step, rng), np.zeros(20), {"dist": -1.0}, False, False)
        assert rec.tmp_path.exists()
        raise RuntimeError("simulated crash")
    assert list(tmp_path.iterdir()) == []


def test_bad_frame_inside_with_leaves_no_file(tmp_path):
    path = tmp_path / "bad.mcap"
    rng = np.random.default_rng(0)
    frame = make_frame(0, rng)
    frame["region_wrench"] = frame["region_wrench"][:, :3]
    with pytest.raises(ValueError, match=r"region_wrench.*\(19, 6\)"), EpisodeRecorder(path, METADATA) as rec:
        rec.add_step(frame, np.zeros(20), {}, False, False)
    assert list(tmp_path.iterdir()) == []


def test_input_errors(tmp_path):
    rng = np.random.default_rng(0)
    with pytest.raises(TypeError, match="seed"):
        EpisodeRecorder(tmp_path / "m.mcap", {"seed": 0})
    assert list(tmp_path.iterdir()) == []
    rec = EpisodeRecorder(tmp_path / "e.mcap", METADATA)
    frame = make_frame(0, rng)
    del frame["target_quat"]
    with pytest.raises(ValueError, match="target_quat"):
        rec.add_step(frame, np.zeros(20), {}, False, False)
    rec.add_step(make_frame(0, rng), np.zeros(20), {}, False, False)
    with pytest.raises(ValueError, match="strictly increase"):
        rec.add_step(make_frame(0, rng), np.zeros(20), {}, False, False)
    renamed = make_frame(1, rng)
    renamed["region_names"] = REGIONS[::-1]
    with pytest.raises(ValueError, match="region_names"):
        rec.add_step(renamed, np.zeros(20), {}, False, False)
    zero = make_frame(1, rng)
    zero["region_quat"][3] = 0.0
    with pytest.raises(ValueError, match="region_quat.*zero quaternion"):
        rec.add_step(zero, np.zeros(20), {}, False, False)
    cone = make_frame(1, rng)
    cone["object_shape"] = "cone"
    with pytest.raises(ValueError, match="object_shape"):
        rec.add_step(cone, np.zeros(20), {}, False, False)
    assert rec.steps == 1
    rec.abort()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError, match="closed"):
        rec.add_step(make_frame(2, rng), np.zeros(20), {}, False, False)


def test_empty_episode_is_valid(tmp_path):
    with EpisodeRecorder(tmp_path / "empty.mcap", METADATA) as rec:
        pass
    ep = read_episode(rec.path)
    assert ep.steps == [] and ep.summary["steps"] == 0
    assert set(ep.channels) == set(CHANNELS)


def test_proto_text_matches_runtime_schema():
    """``episode.proto`` (documentation) declares exactly the fields the runtime descriptor has."""
    text = re.sub(r"//[^\n]*", "", proto.PROTO_PATH.read_text())
    assert re.search(r'\bpackage\s+tactile\s*;', text)
    parsed = {}
    for name, body in re.findall(r"message\s+(\w+)\s*\{([^}]*)\}", text):
        parsed[name] = [
            (fname, int(num), ftype, label)
            for label, ftype, fname, num in re.findall(
                r"(repeated|optional)?\s*(\w+)\s+(\w+)\s*=\s*(\d+)\s*;", body
            )
        ]
    assert parsed == proto.schema_fields()
    fd = proto.episode_file_descriptor()
    assert fd.package == "tactile" and fd.syntax == "proto3"


def test_point_clouds(episode):
    """``/regions/points`` and ``/hand/points``: packed float32 xyz (world), RGBA, extra fields;
    decoded here from the field table in each message."""
    final, frames, *_ = episode
    types = {7: "<f4", 1: "u1"}  # foxglove.PackedElementField: FLOAT32 = 7, UINT8 = 1
    clouds = (("/regions/points", len(REGIONS), "region_pos"), ("/hand/points", len(BODIES), "body_pos"))
    for topic, n, key in clouds:
        msgs = decoded(final, topic)
        assert len(msgs) == N_STEPS
        _, _, m = msgs[6]
        frame = frames[6]
        assert m.frame_id == "world"
        dt = np.dtype(
            {"names": [f.name for f in m.fields], "formats": [types[f.type] for f in m.fields],
             "offsets": [f.offset for f in m.fields], "itemsize": m.point_stride}
        )  # fmt: skip
        pts = np.frombuffer(m.data, dtype=dt)
        assert len(pts) == n
        assert {"x", "y", "z", "red", "green", "blue", "alpha"} <= set(dt.names)
        xyz = np.stack([pts["x"], pts["y"], pts["z"]], axis=1)
        np.testing.assert_array_equal(xyz, frame[key].astype(np.float32))
        if topic == "/regions/points":
            fmag = np.linalg.norm(frame["region_wrench"][:, :3], axis=1)
            np.testing.assert_allclose(pts["force_magnitude"], fmag, rtol=1e-6)
            assert pts["active"].astype(bool).tolist() == frame["active"].tolist()


def test_region_half_size_from_frame(tmp_path):
    rng = np.random.default_rng(0)
    frame = make_frame(0, rng)
    frame["region_half_size"] = np.full((19, 3), 0.004)
    with EpisodeRecorder(tmp_path / "half.mcap", METADATA) as rec:
        rec.add_step(frame, np.zeros(20), {}, False, False)
    _, _, m = decoded(rec.path, "/scene")[0]
    cubes = {e.id: e for e in m.entities}["regions"].cubes
    assert {(c.size.x, c.size.y, c.size.z) for c in cubes} == {(0.008, 0.008, 0.008)}


def test_a_region_outside_the_catalog_without_a_size_is_refused_not_drawn_as_a_default_box(tmp_path):
    frame = make_frame(0, np.random.default_rng(0))
    frame["region_names"] = ["FFdis_extra", *frame["region_names"][1:]]
    with EpisodeRecorder(tmp_path / "odd.mcap", METADATA) as rec, pytest.raises(ValueError, match="FFdis_extra are not in the region catalog"):
        rec.add_step(frame, np.zeros(20), {}, False, False)
    frame["region_half_size"] = np.full((19, 3), 0.004)  # with its own sizes it is drawn
    with EpisodeRecorder(tmp_path / "sized.mcap", METADATA) as rec:
        rec.add_step(frame, np.zeros(20), {}, False, False)


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid", "box"])
def test_object_points_lie_on_the_surface(tmp_path, shape):
    final, frames, *_ = record(tmp_path / f"{shape}.mcap", n_steps=1, shape=shape)
    frame = frames[0]
    _, _, m = decoded(final, "/object/points")[0]
    names = [f.name for f in m.fields]
    assert names[:3] == ["x", "y", "z"] and "target" in names
    dt = np.dtype(
        {"names": names, "formats": ["<f4" if f.type == 7 else "u1" for f in m.fields],
         "offsets": [f.offset for f in m.fields], "itemsize": m.point_stride}
    )  # fmt: skip
    pts = np.frombuffer(m.data, dtype=dt)
    for k, key in ((0, "object"), (1, "target")):
        sel = pts[pts["target"] == k]
        assert len(sel) == 64
        world = np.stack([sel["x"], sel["y"], sel["z"]], axis=1).astype(np.float64)
        w, x, y, z = frame[f"{key}_quat"]
        inv = np.array([w, -x, -y, -z])
        local = np.array([_rotate(inv, p - frame[f"{key}_pos"]) for p in world])
        size = frame["object_size"]
        if shape == "sphere":
            residual = np.linalg.norm(local, axis=1) - size[0]
        elif shape == "ellipsoid":
            residual = np.linalg.norm(local / size, axis=1) - 1.0
        else:
            residual = np.abs(local / size).max(axis=1) - 1.0
        np.testing.assert_allclose(residual, 0.0, atol=1e-4)


def test_rejected_step_writes_nothing(tmp_path):
    rng = np.random.default_rng(0)
    with EpisodeRecorder(tmp_path / "partial.mcap", METADATA) as rec:
        rec.add_step(make_frame(0, rng), np.zeros(20), {}, False, False)
        with pytest.raises(ValueError, match="action"):
            rec.add_step(make_frame(1, rng), np.full(20, np.nan), {}, True, False)
        rec.add_step(make_frame(1, rng), np.zeros(20), {}, False, False)
    ep = read_episode(rec.path)
    assert {t: c["message_count"] for t, c in ep.channels.items()} == {
        **{t: 2 for t in PER_STEP_TOPICS},
        "/episode/events": 0,
    }
    assert [s["step"] for s in ep.steps] == [0, 1] and ep.summary["successes"] == 0
