"""Evaluation episodes as MCAP files that Foxglove and Rerun open directly.

One file is one episode. ``EpisodeRecorder`` writes one message per control step on each per-step
channel, with zstd-compressed chunks and protobuf encoding:

========================  ==========================  =============================================
channel                   schema                      content
========================  ==========================  =============================================
``/episode/step``         ``tactile.EpisodeStep``     step, time, qpos, ctrl, action, the 19 region
                                                      wrenches, reward terms, flags, errors
``/tf``                   ``foxglove.FrameTransforms`` world -> each hand body, object, target and
                                                      region frame (``region:<name>``)
``/object/pose``          ``foxglove.PoseInFrame``    the object's pose in ``world``
``/target/pose``          ``foxglove.PoseInFrame``    the target's pose in ``world``
``/scene``                ``foxglove.SceneUpdate``    object, target ghost, hand bodies, region
                                                      boxes coloured by force, force arrows
``/regions/points``       ``foxglove.PointCloud``     region centres coloured by force (+ force
                                                      magnitude, active); Rerun shows these
``/hand/points``          ``foxglove.PointCloud``     hand body origins
``/object/points``        ``foxglove.PointCloud``     points on the object's and the target's
                                                      surfaces (the object's shape in Rerun)
``/episode/events``       ``foxglove.Log``            only at steps with a success or a drop
========================  ==========================  =============================================

Message log and publish times are ``time_base_ns`` (0 by default) plus the step's simulated time
in ns, strictly increasing. Run information is in the MCAP metadata records ``tactile.run``
(the caller's dict), ``tactile.model`` (joint, region and body names, object shape and size, as
JSON) and ``tactile.summary`` (written on close). ``docs/episodes.md`` describes everything.

The file is written to ``<path>.tmp`` and renamed to ``<path>`` by ``close()``, so a finished file
is always complete; ``abort()`` (or an exception inside ``with``) removes the temporary file.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from mcap.reader import make_reader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import build_file_descriptor_set

from tactile.episodes.colours import INACTIVE_RGBA, force_rgb
from tactile.episodes.proto import episode_file_descriptor_set, episode_messages
from tactile.shared import core
from tactile.shared import quat as Q
from tactile.shared.fsio import fsync_dir

__all__ = [
    "CHANNELS",
    "EpisodeRecorder",
    "SceneStyle",
    "read_episode",
]

WORLD_FRAME = "world"
OBJECT_FRAME = "object"
TARGET_FRAME = "target"

META_RUN = "tactile.run"
META_MODEL = "tactile.model"
META_SUMMARY = "tactile.summary"

TOPIC_STEP = "/episode/step"
TOPIC_TF = "/tf"
TOPIC_OBJECT = "/object/pose"
TOPIC_TARGET = "/target/pose"
TOPIC_SCENE = "/scene"
TOPIC_REGION_POINTS = "/regions/points"
TOPIC_HAND_POINTS = "/hand/points"
TOPIC_OBJECT_POINTS = "/object/points"
TOPIC_EVENTS = "/episode/events"

CHANNELS: dict[str, str] = {
    TOPIC_STEP: "tactile.EpisodeStep",
    TOPIC_TF: "foxglove.FrameTransforms",
    TOPIC_OBJECT: "foxglove.PoseInFrame",
    TOPIC_TARGET: "foxglove.PoseInFrame",
    TOPIC_SCENE: "foxglove.SceneUpdate",
    TOPIC_REGION_POINTS: "foxglove.PointCloud",
    TOPIC_HAND_POINTS: "foxglove.PointCloud",
    TOPIC_OBJECT_POINTS: "foxglove.PointCloud",
    TOPIC_EVENTS: "foxglove.Log",
}
"""Every channel of an episode file and its schema name."""

PER_STEP_TOPICS = (
    TOPIC_STEP,
    TOPIC_TF,
    TOPIC_OBJECT,
    TOPIC_TARGET,
    TOPIC_SCENE,
    TOPIC_REGION_POINTS,
    TOPIC_HAND_POINTS,
    TOPIC_OBJECT_POINTS,
)
"""Channels with exactly one message per recorded step."""

OBJECT_SHAPES = ("sphere", "ellipsoid", "box")

_REQUIRED_KEYS = (
    "time", "step", "joint_names", "qpos", "ctrl", "object_pos", "object_quat", "target_pos",
    "target_quat", "region_names", "active", "region_wrench", "region_pos", "region_quat",
    "body_names", "body_pos", "body_quat", "object_shape", "object_size",
)  # fmt: skip



@dataclass(frozen=True)
class SceneStyle:
    """How ``/scene`` and the point clouds draw things (the look only; data are unaffected)."""

    force_color_full_n: float = 5.0
    """N: a region's box is red at this force magnitude, yellow at half, blue-grey at zero."""
    arrow_m_per_n: float = 0.01
    """m of arrow per N of force (1 N draws a 1 cm arrow)."""
    arrow_max_m: float = 0.05
    """m, longest arrow drawn."""
    arrow_min_n: float = 0.01
    """N, smaller forces get no arrow."""
    body_sphere_m: float = 0.012
    """m, diameter of the sphere drawn at each hand body origin."""


class EpisodeRecorder:
    """Writes one evaluation episode to an MCAP file (see the module docstring)."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        metadata: dict[str, str],
        *,
        time_base_ns: int = 0,
        chunk_size: int = 1 << 20,
        style: SceneStyle | None = None,
    ) -> None:
        self._path = Path(path)
        self._tmp = self._path.with_name(self._path.name + ".tmp")
        self._run_metadata = _check_metadata(metadata)
        if time_base_ns < 0:
            raise ValueError(f"time_base_ns must be >= 0, got {time_base_ns}")
        self._time_base_ns = int(time_base_ns)
        self._style = style or SceneStyle()
        self._msgs = episode_messages()
        self._last_log_time: int | None = None
        self._steps = 0
        self._successes = 0
        self._drops = 0
        self._return = 0.0
        self._last_time = 0.0
        self._layout: dict[str, Any] | None = None
        self._region_half: np.ndarray | None = None
        """Region box half-sizes from the catalog, for frames without their own ``region_half_size``."""
        self._finished = False
        self._file: IO[bytes] | None = None

        self._path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self._tmp, "wb")  # noqa: SIM115 -- closed by close()/abort()
        try:
            self._writer = McapWriter(
                self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD
            )
            self._writer.start(profile="", library="tactile.episodes.recording (mcap-python)")
            self._channels = self._register_channels()
            self._writer.add_metadata(META_RUN, self._run_metadata)
        except BaseException:
            self.abort()
            raise

    # -- public API ---------------------------------------------------------------------------

    @property
    def path(self) -> Path:
        """The final path (the file exists there only after ``close()``)."""
        return self._path

    @property
    def tmp_path(self) -> Path:
        """Where the file is written until ``close()``."""
        return self._tmp

    @property
    def steps(self) -> int:
        """Steps recorded so far."""
        return self._steps

    def add_step(
        self,
        frame: Mapping[str, Any],
        action: np.ndarray,
        reward_terms: Mapping[str, float],
        goal_reached: bool,
        dropped: bool,
    ) -> None:
        """Records one control step: one message on each per-step channel, events if any."""
        self._check_open()
        f = self._parse_frame(frame)
        t_ns = self._time_base_ns + round(f["time"] * 1e9)
        if self._last_log_time is not None and t_ns <= self._last_log_time:
            raise ValueError(
                f"frame['time'] = {f['time']!r} s (step {f['step']}) is not after the previous "
                f"step's time; episode times must strictly increase"
            )
        action_arr = np.asarray(action, dtype=np.float64).ravel()
        if not np.all(np.isfinite(action_arr)):
            raise ValueError(f"action contains non-finite values: {action_arr}")
        terms = {str(k): float(v) for k, v in reward_terms.items()}
        goal_reached = bool(goal_reached)
        dropped = bool(dropped)
        stamp = _timestamp(t_ns)

        # Build every message first, so that a failure writes nothing of this step.
        step_msg = self._step_message(f, action_arr, terms, goal_reached, dropped)
        out: list[tuple[str, Any]] = [
            (TOPIC_STEP, step_msg),
            (TOPIC_TF, self._tf_message(f, stamp)),
            (TOPIC_OBJECT, _pose_in_frame(f["object_pos"], f["object_quat"], stamp)),
            (TOPIC_TARGET, _pose_in_frame(f["target_pos"], f["target_quat"], stamp)),
            (TOPIC_SCENE, self._scene_message(f, stamp)),
            (TOPIC_REGION_POINTS, self._region_points(f, stamp)),
            (TOPIC_HAND_POINTS, _hand_points(f, stamp)),
            (TOPIC_OBJECT_POINTS, _object_points(f, stamp)),
        ]
        successes = self._successes + goal_reached
        if goal_reached:
            text = f"success {successes} at step {f['step']} (t = {f['time']:.3f} s)"
            out.append((TOPIC_EVENTS, _log(stamp, Log.Level.INFO, text)))
        if dropped:
            text = f"drop at step {f['step']} (t = {f['time']:.3f} s)"
            out.append((TOPIC_EVENTS, _log(stamp, Log.Level.WARNING, text)))
        payloads = [(topic, msg.SerializeToString()) for topic, msg in out]

        for topic, data in payloads:
            self._write(topic, data, t_ns)
        self._successes = successes
        self._drops += dropped

        self._last_log_time = t_ns
        self._last_time = f["time"]
        self._return += step_msg.reward
        self._steps += 1

    def close(self) -> Path:
        """Writes the summary record, the MCAP summary and statistics, renames; the final path."""
        self._check_open()
        try:
            self._writer.add_metadata(META_SUMMARY, self._summary())
            self._writer.finish()
            assert self._file is not None
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            self._file = None
            os.replace(self._tmp, self._path)
            fsync_dir(self._path.parent)
        except BaseException:
            self.abort()
            raise
        self._finished = True
        return self._path

    def abort(self) -> None:
        """Stops recording and removes the temporary file; no final file is created."""
        self._finished = True
        if self._file is not None:
            try:
                self._file.close()
            finally:
                self._file = None
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            self.abort()
        elif not self._finished:
            self.close()

    # -- internals ----------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._finished:
            raise RuntimeError(f"the recorder of {self._path} is already closed or aborted")

    def _register_channels(self) -> dict[str, int]:
        schema_ids: dict[str, int] = {}
        fds_by_name = {
            "tactile.EpisodeStep": episode_file_descriptor_set(),
            "foxglove.FrameTransforms": build_file_descriptor_set(FrameTransforms),
            "foxglove.PoseInFrame": build_file_descriptor_set(PoseInFrame),
            "foxglove.SceneUpdate": build_file_descriptor_set(SceneUpdate),
            "foxglove.PointCloud": build_file_descriptor_set(PointCloud),
            "foxglove.Log": build_file_descriptor_set(Log),
        }
        channels = {}
        for topic, schema_name in CHANNELS.items():
            if schema_name not in schema_ids:
                schema_ids[schema_name] = self._writer.register_schema(
                    name=schema_name,
                    encoding=SchemaEncoding.Protobuf,
                    data=fds_by_name[schema_name].SerializeToString(),
                )
            channels[topic] = self._writer.register_channel(
                topic=topic,
                message_encoding=MessageEncoding.Protobuf,
                schema_id=schema_ids[schema_name],
            )
        return channels

    def _write(self, topic: str, data: bytes, t_ns: int) -> None:
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=t_ns,
            publish_time=t_ns,
            data=data,
            sequence=self._steps,
        )

    def _parse_frame(self, frame: Mapping[str, Any]) -> dict[str, Any]:
        missing = [k for k in _REQUIRED_KEYS if k not in frame]
        if missing:
            raise ValueError(f"frame is missing keys {missing}; it needs {list(_REQUIRED_KEYS)}")
        f: dict[str, Any] = {}
        f["time"] = float(frame["time"])
        if not math.isfinite(f["time"]) or f["time"] < 0:
            raise ValueError(f"frame['time'] must be a finite time >= 0 s, got {f['time']!r}")
        f["step"] = int(frame["step"])
        if f["step"] < 0:
            raise ValueError(f"frame['step'] must be >= 0, got {f['step']}")
        joints = [str(n) for n in frame["joint_names"]]
        regions = [str(n) for n in frame["region_names"]]
        bodies = [str(n) for n in frame["body_names"]]
        nj, nr, nb = len(joints), len(regions), len(bodies)
        f["qpos"] = _array(frame, "qpos", (nj,))
        f["ctrl"] = _array(frame, "ctrl", (-1,))
        f["object_pos"] = _array(frame, "object_pos", (3,))
        f["object_quat"] = _array(frame, "object_quat", (4,))
        f["target_pos"] = _array(frame, "target_pos", (3,))
        f["target_quat"] = _array(frame, "target_quat", (4,))
        f["region_wrench"] = _array(frame, "region_wrench", (nr, 6))
        f["region_pos"] = _array(frame, "region_pos", (nr, 3))
        f["region_quat"] = _array(frame, "region_quat", (nr, 4))
        f["body_pos"] = _array(frame, "body_pos", (nb, 3))
        f["body_quat"] = _array(frame, "body_quat", (nb, 4))
        f["object_size"] = _array(frame, "object_size", (3,))
        for key in ("object_quat", "target_quat", "region_quat", "body_quat"):
            norms = np.linalg.norm(f[key].reshape(-1, 4), axis=1)
            if np.any(norms < 1e-9):
                raise ValueError(f"frame[{key!r}] holds a zero quaternion (expected unit w x y z)")
        active = np.asarray(frame["active"])
        if active.shape != (nr,):
            raise ValueError(f"frame['active']: expected shape ({nr},), got {active.shape}")
        f["active"] = active.astype(bool)
        if "region_half_size" in frame:
            f["region_half_size"] = _array(frame, "region_half_size", (nr, 3))
        for key in ("rot_error", "pos_error"):
            value = frame.get(key)
            f[key] = None if value is None else float(value)
        shape = str(frame["object_shape"])
        if shape not in OBJECT_SHAPES:
            raise ValueError(f"frame['object_shape'] = {shape!r}; expected one of {OBJECT_SHAPES}")
        f["object_shape"] = shape

        layout = {
            "joint_names": joints,
            "region_names": regions,
            "body_names": bodies,
            "ctrl_size": f["ctrl"].shape[0],
            "object_shape": shape,
            "object_size": f["object_size"].tolist(),
        }
        if self._layout is None:
            self._layout = layout
            self._writer.add_metadata(META_MODEL, _model_metadata(layout, self._time_base_ns))
        elif layout != self._layout:
            changed = [k for k in layout if layout[k] != self._layout[k]]
            raise ValueError(
                f"frame of step {f['step']} changes {changed} within the episode; names, "
                f"sizes and the object must stay the same for a whole episode"
            )
        if "region_half_size" not in f and self._region_half is None:
            self._region_half = _region_half_sizes(regions)
        return f

    def _step_message(
        self,
        f: dict[str, Any],
        action: np.ndarray,
        terms: dict[str, float],
        goal_reached: bool,
        dropped: bool,
    ) -> Any:
        assert self._layout is not None
        msg = self._msgs.EpisodeStep(
            step=f["step"],
            time=f["time"],
            reward=math.fsum(terms.values()),
            goal_reached=goal_reached,
            dropped=dropped,
        )
        msg.qpos.extend(f["qpos"].tolist())
        msg.ctrl.extend(f["ctrl"].tolist())
        msg.action.extend(action.tolist())
        wrench = f["region_wrench"]
        fmag = np.linalg.norm(wrench[:, :3], axis=1)
        tmag = np.linalg.norm(wrench[:, 3:], axis=1)
        for i, name in enumerate(self._layout["region_names"]):
            w = wrench[i].tolist()
            msg.regions.add(
                name=name,
                active=bool(f["active"][i]),
                force_x=w[0],
                force_y=w[1],
                force_z=w[2],
                torque_x=w[3],
                torque_y=w[4],
                torque_z=w[5],
                force_magnitude=float(fmag[i]),
                torque_magnitude=float(tmag[i]),
            )
        for name, value in terms.items():
            msg.reward_terms.add(name=name, value=value)
        if f["rot_error"] is not None:
            msg.rot_error = f["rot_error"]
        if f["pos_error"] is not None:
            msg.pos_error = f["pos_error"]
        return msg

    def _tf_message(self, f: dict[str, Any], stamp: Timestamp) -> FrameTransforms:
        assert self._layout is not None
        msg = FrameTransforms()
        children = (
            list(zip(self._layout["body_names"], f["body_pos"], f["body_quat"]))
            + [(OBJECT_FRAME, f["object_pos"], f["object_quat"])]
            + [(TARGET_FRAME, f["target_pos"], f["target_quat"])]
            + [
                (core.REGION_SITE_PREFIX + name, p, q)
                for name, p, q in zip(
                    self._layout["region_names"], f["region_pos"], f["region_quat"]
                )
            ]
        )
        for child, pos, quat in children:
            msg.transforms.append(
                FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=WORLD_FRAME,
                    child_frame_id=child,
                    translation=_vec(pos),
                    rotation=_quat_wxyz(quat),
                )
            )
        return msg

    def _scene_message(self, f: dict[str, Any], stamp: Timestamp) -> SceneUpdate:
        assert self._layout is not None
        st = self._style
        shape, size = f["object_shape"], f["object_size"]
        # MuJoCo sizes are radii / semi-axes / half-sizes; Foxglove sizes are full extents.
        extent = np.full(3, 2.0 * size[0]) if shape == "sphere" else 2.0 * size
        obj = SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="object")
        tgt = SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="target")
        for ent, pos, quat, color in (
            (obj, f["object_pos"], f["object_quat"], Color(r=0.85, g=0.95, b=0.2, a=1.0)),
            (tgt, f["target_pos"], f["target_quat"], Color(r=0.3, g=0.9, b=0.4, a=0.3)),
        ):
            pose = Pose(position=_vec(pos), orientation=_quat_wxyz(quat))
            if shape == "box":
                ent.cubes.append(CubePrimitive(pose=pose, size=_vec(extent), color=color))
            else:
                ent.spheres.append(SpherePrimitive(pose=pose, size=_vec(extent), color=color))

        hand = SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="hand")
        d = st.body_sphere_m
        for pos, quat in zip(f["body_pos"], f["body_quat"]):
            hand.spheres.append(
                SpherePrimitive(
                    pose=Pose(position=_vec(pos), orientation=_quat_wxyz(quat)),
                    size=Vector3(x=d, y=d, z=d),
                    color=Color(r=0.75, g=0.75, b=0.78, a=0.8),
                )
            )

        regions = SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="regions")
        forces = SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id="forces")
        wrench = f["region_wrench"]
        fmag = np.linalg.norm(wrench[:, :3], axis=1)
        half = f.get("region_half_size", self._region_half)
        assert half is not None  # the catalog's sizes were taken with the first frame without its own
        force_world = np.einsum("nij,nj->ni", Q.to_matrix(f["region_quat"]), wrench[:, :3])
        for i in range(len(self._layout["region_names"])):
            pose = Pose(
                position=_vec(f["region_pos"][i]), orientation=_quat_wxyz(f["region_quat"][i])
            )
            color = _force_color(fmag[i], st.force_color_full_n, bool(f["active"][i]))
            regions.cubes.append(CubePrimitive(pose=pose, size=_vec(2.0 * half[i]), color=color))
            if fmag[i] >= st.arrow_min_n:
                length = min(fmag[i] * st.arrow_m_per_n, st.arrow_max_m)
                head = min(0.006, 0.5 * length)
                forces.arrows.append(
                    ArrowPrimitive(
                        pose=Pose(
                            position=_vec(f["region_pos"][i]),
                            orientation=_quat_x_to(force_world[i] / fmag[i]),
                        ),
                        shaft_length=length - head,
                        shaft_diameter=0.0015,
                        head_length=head,
                        head_diameter=0.004,
                        color=Color(r=1.0, g=0.2, b=0.1, a=1.0)
                        if f["active"][i]
                        else Color(r=0.6, g=0.6, b=0.6, a=0.8),
                    )
                )
        return SceneUpdate(entities=[obj, tgt, hand, regions, forces])

    def _region_points(self, f: dict[str, Any], stamp: Timestamp) -> PointCloud:
        fmag = np.linalg.norm(f["region_wrench"][:, :3], axis=1)
        points = np.zeros(len(fmag), dtype=_REGION_POINT)
        points["x"], points["y"], points["z"] = f["region_pos"].T
        full = self._style.force_color_full_n
        for i, (m, a) in enumerate(zip(fmag, f["active"])):
            c = _force_color(m, full, bool(a))
            points["red"][i], points["green"][i], points["blue"][i] = (
                round(255 * c.r), round(255 * c.g), round(255 * c.b)
            )
            points["alpha"][i] = 255 if f["active"][i] else 96
        points["force_magnitude"] = fmag
        points["active"] = f["active"]
        return _point_cloud(points, stamp)

    def _summary(self) -> dict[str, str]:
        return {
            "steps": str(self._steps),
            "successes": str(self._successes),
            "drops": str(self._drops),
            "return": repr(self._return),
            "sim_time_s": repr(self._last_time),
        }


# -- reading ----------------------------------------------------------------------------------


def read_episode(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads an episode file with the ``mcap`` reader and the schemas stored in the file.

    Returns a dict with:
    ``path``; ``header`` (profile, library); ``metadata`` (every metadata record, name -> dict of
    str); ``model`` (``tactile.model`` decoded: names as lists, object size as a list; ``{}`` for
    an episode without steps); ``summary`` (``tactile.summary`` with numbers parsed);
    ``channels`` (topic -> schema, schema_encoding, message_encoding, message_count);
    ``compression`` (the chunk compressions used); ``message_count``, ``start_time_ns``,
    ``end_time_ns``; ``steps`` (one dict per ``/episode/step`` message: step, time,
    log_time_ns, qpos, ctrl, action, region_names, active, region_wrench ``[R, 6]``,
    force_magnitude ``[R]``, reward_terms, reward, goal_reached, dropped, rot_error, pos_error,
    the errors ``None`` when not recorded); ``events`` (log_time_ns, level, message);
    ``object_pose`` and ``target_pose`` (log_time_ns ``[T]``, position ``[T, 3]``,
    orientation_xyzw ``[T, 4]``, Foxglove order).
    """
    path = Path(path)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise ValueError(f"{path}: no MCAP summary section (the file was not finished)")
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        channels = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            channels[ch.topic] = {
                "schema": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "message_encoding": ch.message_encoding,
                "message_count": int(counts.get(cid, 0)),
            }
        steps: list[dict[str, Any]] = []
        events: list[dict[str, Any]] = []
        poses: dict[str, list[tuple[int, list[float], list[float]]]] = {
            TOPIC_OBJECT: [],
            TOPIC_TARGET: [],
        }
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=[TOPIC_STEP, TOPIC_EVENTS, TOPIC_OBJECT, TOPIC_TARGET], log_time_order=True
        ):
            if channel.topic == TOPIC_STEP:
                steps.append(_step_dict(decoded, message.log_time))
            elif channel.topic == TOPIC_EVENTS:
                events.append(
                    {
                        "log_time_ns": message.log_time,
                        "level": Log.Level.Name(decoded.level),
                        "message": decoded.message,
                    }
                )
            else:
                p, q = decoded.pose.position, decoded.pose.orientation
                row = (message.log_time, [p.x, p.y, p.z], [q.x, q.y, q.z, q.w])
                poses[channel.topic].append(row)
    model: dict[str, Any] = {}
    if META_MODEL in metadata:
        model = {k: json.loads(v) for k, v in metadata[META_MODEL].items()}
    summary_meta: dict[str, Any] = {}
    if META_SUMMARY in metadata:
        raw = metadata[META_SUMMARY]
        summary_meta = {
            k: (float(v) if k in ("return", "sim_time_s") else int(v)) for k, v in raw.items()
        }
    stats = summary.statistics
    return {
        "path": path,
        "header": {"profile": header.profile, "library": header.library},
        "metadata": metadata,
        "model": model,
        "summary": summary_meta,
        "channels": channels,
        "compression": sorted({c.compression for c in summary.chunk_indexes}),
        "message_count": stats.message_count if stats else None,
        "start_time_ns": stats.message_start_time if stats else None,
        "end_time_ns": stats.message_end_time if stats else None,
        "steps": steps,
        "events": events,
        "object_pose": _pose_arrays(poses[TOPIC_OBJECT]),
        "target_pose": _pose_arrays(poses[TOPIC_TARGET]),
    }


def _step_dict(msg: Any, log_time: int) -> dict[str, Any]:
    regions = list(msg.regions)
    wrench = np.array(
        [[r.force_x, r.force_y, r.force_z, r.torque_x, r.torque_y, r.torque_z] for r in regions],
        dtype=np.float64,
    ).reshape(len(regions), 6)
    return {
        "step": msg.step,
        "time": msg.time,
        "log_time_ns": log_time,
        "qpos": np.array(msg.qpos, dtype=np.float64),
        "ctrl": np.array(msg.ctrl, dtype=np.float64),
        "action": np.array(msg.action, dtype=np.float64),
        "region_names": [r.name for r in regions],
        "active": np.array([r.active for r in regions], dtype=bool),
        "region_wrench": wrench,
        "force_magnitude": np.array([r.force_magnitude for r in regions], dtype=np.float64),
        "reward_terms": {t.name: t.value for t in msg.reward_terms},
        "reward": msg.reward,
        "goal_reached": msg.goal_reached,
        "dropped": msg.dropped,
        "rot_error": msg.rot_error if msg.HasField("rot_error") else None,
        "pos_error": msg.pos_error if msg.HasField("pos_error") else None,
    }


def _pose_arrays(rows: list[tuple[int, list[float], list[float]]]) -> dict[str, np.ndarray]:
    return {
        "log_time_ns": np.array([r[0] for r in rows], dtype=np.int64),
        "position": np.array([r[1] for r in rows], dtype=np.float64).reshape(-1, 3),
        "orientation_xyzw": np.array([r[2] for r in rows], dtype=np.float64).reshape(-1, 4),
    }


# -- helpers ----------------------------------------------------------------------------------


def _check_metadata(metadata: Mapping[str, str]) -> dict[str, str]:
    if not isinstance(metadata, Mapping):
        raise TypeError(f"metadata must be a dict[str, str], got {type(metadata).__name__}")
    bad = {
        k: type(v).__name__
        for k, v in metadata.items()
        if not isinstance(k, str) or not isinstance(v, str)
    }
    if bad:
        raise TypeError(
            f"metadata must map str to str (MCAP metadata records hold strings); "
            f"convert these entries first: {bad}"
        )
    return dict(metadata)


def _model_metadata(layout: dict[str, Any], time_base_ns: int) -> dict[str, str]:
    return {
        "joint_names": json.dumps(layout["joint_names"]),
        "region_names": json.dumps(layout["region_names"]),
        "body_names": json.dumps(layout["body_names"]),
        "region_frames": json.dumps([core.REGION_SITE_PREFIX + n for n in layout["region_names"]]),
        "object_shape": json.dumps(layout["object_shape"]),
        "object_size": json.dumps(layout["object_size"]),
        "time_base_ns": json.dumps(time_base_ns),
    }


def _array(frame: Mapping[str, Any], key: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(frame[key], dtype=np.float64)
    ok = arr.ndim == len(shape) and all(s in (-1, a) for s, a in zip(shape, arr.shape))
    if not ok:
        dims = ", ".join("n" if s == -1 else str(s) for s in shape)
        want = f"({dims},)" if len(shape) == 1 else f"({dims})"
        raise ValueError(f"frame[{key!r}]: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"frame[{key!r}] contains non-finite values")
    return arr


def _region_half_sizes(names: list[str]) -> np.ndarray:
    """Region box half-sizes from the region catalog; ``ValueError`` naming any region it does not
    hold (a frame with other regions gives their sizes as ``region_half_size``)."""
    by_name = {r.name: r.half_size for r in core.regions()}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(
            f"region(s) {', '.join(unknown)} are not in the region catalog ({', '.join(by_name)}) and the frame gives no "
            "region_half_size: their boxes have no size to draw"
        )
    return np.array([by_name[n] for n in names], dtype=np.float64).reshape(len(names), 3)


_POINT_FIELDS = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
_COLOR_FIELDS = [("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1")]
_REGION_POINT = np.dtype(
    _POINT_FIELDS + _COLOR_FIELDS + [("force_magnitude", "<f4"), ("active", "u1")]
)
"""A ``/regions/points`` point: centre (m, world), colour by force, force magnitude (N), sensed."""
_HAND_POINT = np.dtype(_POINT_FIELDS + _COLOR_FIELDS)
_PACKED_TYPES = {
    np.dtype("<f4"): PackedElementField.FLOAT32,
    np.dtype("u1"): PackedElementField.UINT8,
}


def _point_cloud(points: np.ndarray, stamp: Timestamp) -> PointCloud:
    """A ``foxglove.PointCloud`` in ``world`` of a structured array (packed, little-endian)."""
    dt = points.dtype
    assert dt.names is not None and dt.fields is not None
    layout = dt.fields
    fields = [PackedElementField(name=name, offset=layout[name][1], type=_PACKED_TYPES[layout[name][0]]) for name in dt.names]
    return PointCloud(
        timestamp=stamp,
        frame_id=WORLD_FRAME,
        pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
        point_stride=dt.itemsize,
        fields=fields,
        data=points.tobytes(),
    )


def _hand_points(f: dict[str, Any], stamp: Timestamp) -> PointCloud:
    points = np.zeros(len(f["body_pos"]), dtype=_HAND_POINT)
    points["x"], points["y"], points["z"] = f["body_pos"].T
    points["red"], points["green"], points["blue"], points["alpha"] = 190, 190, 200, 255
    return _point_cloud(points, stamp)


SURFACE_POINTS = 64
"""Points per shape on ``/object/points`` (object and target each)."""
_OBJECT_POINT = np.dtype(_POINT_FIELDS + _COLOR_FIELDS + [("target", "u1")])


def _fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly evenly spread unit vectors ``[n, 3]``."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


_UNIT_SPHERE = _fibonacci_sphere(SURFACE_POINTS)


def _surface_points(shape: str, size: np.ndarray) -> np.ndarray:
    """Points on a MuJoCo geom's surface in its own frame (size: radius/semi-axes/half-sizes)."""
    if shape == "sphere":
        return size[0] * _UNIT_SPHERE
    if shape == "ellipsoid":
        return size * _UNIT_SPHERE
    # box: project the sphere's directions onto the cube surface, then scale to the half-sizes
    return size * (_UNIT_SPHERE / np.abs(_UNIT_SPHERE).max(axis=1, keepdims=True))


def _object_points(f: dict[str, Any], stamp: Timestamp) -> PointCloud:
    local = _surface_points(f["object_shape"], f["object_size"])
    n = len(local)
    points = np.zeros(2 * n, dtype=_OBJECT_POINT)
    for k, (pos, quat) in enumerate(
        ((f["object_pos"], f["object_quat"]), (f["target_pos"], f["target_quat"]))
    ):
        world = local @ Q.to_matrix(quat[None])[0].T + pos
        sl = slice(k * n, (k + 1) * n)
        points["x"][sl], points["y"][sl], points["z"][sl] = world.T
        points["target"][sl] = k
    for name, obj_value, target_value in (
        ("red", 216, 77), ("green", 242, 230), ("blue", 51, 102), ("alpha", 255, 110)
    ):  # the object yellow, the target a translucent green (as on /scene)
        points[name][:n], points[name][n:] = obj_value, target_value
    return _point_cloud(points, stamp)


def _timestamp(t_ns: int) -> Timestamp:
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def _vec(v: Any) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat_wxyz(q: Any) -> Quaternion:
    """A MuJoCo quaternion (w, x, y, z) as a Foxglove quaternion (fields x, y, z, w)."""
    return Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))


def _pose_in_frame(pos: Any, quat: Any, stamp: Timestamp) -> PoseInFrame:
    return PoseInFrame(
        timestamp=stamp,
        frame_id=WORLD_FRAME,
        pose=Pose(position=_vec(pos), orientation=_quat_wxyz(quat)),
    )


def _log(stamp: Timestamp, level: Any, text: str) -> Log:
    """A ``foxglove.Log`` line; ``level`` is a ``Log.Level`` value."""
    return Log(timestamp=stamp, level=level, message=text, name="tactile.episode")


def _quat_x_to(d: np.ndarray) -> Quaternion:
    """The shortest rotation taking +x to the unit vector ``d`` (Foxglove arrows point along +x)."""
    w = 1.0 + float(d[0])
    if w < 1e-9:  # d is -x: half a turn about z
        return Quaternion(x=0.0, y=0.0, z=1.0, w=0.0)
    x, y, z = 0.0, -float(d[2]), float(d[1])  # cross((1, 0, 0), d)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return Quaternion(x=x / n, y=y / n, z=z / n, w=w / n)


def _force_color(magnitude: float, full_n: float, active: bool) -> Color:
    """The shared force scale (``tactile.episodes.colours``); grey when the region is not sensed."""
    if not active:
        r, g, b, a = INACTIVE_RGBA
        return Color(r=r, g=g, b=b, a=a)
    r, g, b = (float(c) for c in force_rgb(magnitude, full_n))
    return Color(r=r, g=g, b=b, a=0.7)

