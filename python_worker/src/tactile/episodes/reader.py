"""Read an episode file that ``tactile.episodes.recording`` wrote: ``read_episode`` gives an
``Episode`` (what the viewer, the painted hand's forces and the tests read)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Log_pb2 import Log
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from tactile.episodes import messages as M


@dataclass(frozen=True)
class Episode:
    """One episode file, decoded."""

    path: Path
    header: dict[str, str]
    """``profile`` and ``library`` of the MCAP header."""
    metadata: dict[str, dict[str, str]]
    """Every metadata record, name -> dict of str."""
    model: dict[str, Any]
    """``tactile.model`` decoded: names as lists, object size as a list; ``{}`` for an episode without steps."""
    summary: dict[str, Any]
    """``tactile.summary`` with its numbers parsed."""
    channels: dict[str, dict[str, Any]]
    """topic -> ``schema``, ``schema_encoding``, ``message_encoding``, ``message_count``."""
    compression: list[str]
    """The chunk compressions used."""
    message_count: int | None
    start_time_ns: int | None
    end_time_ns: int | None
    steps: list[dict[str, Any]]
    """One dict per ``/episode/step`` message: step, time, log_time_ns, qpos, ctrl, action,
    region_names, active, region_wrench ``[R, 6]``, force_magnitude ``[R]``, region_sensed
    ``[R, 6]`` (the readings as the policy sensed them; ``None`` in files without them),
    reward_terms, reward, goal_reached, dropped, rot_error, pos_error (the errors ``None`` when not
    recorded)."""
    events: list[dict[str, Any]]
    """``/episode/events``: log_time_ns, level, message."""
    object_pose: dict[str, np.ndarray]
    """log_time_ns ``[T]``, position ``[T, 3]``, orientation_xyzw ``[T, 4]`` (Foxglove order)."""
    target_pose: dict[str, np.ndarray]
    """The same for the target."""
    tf: dict[int, dict[str, tuple[list[float], list[float]]]] = field(default_factory=dict)
    """``/tf`` (``read_episode(transforms=True)``, else empty): log time (ns) -> child frame ->
    (translation, rotation xyzw)."""

    @property
    def tactile_encoding(self) -> str | None:
        """The sensing model's encoding that produced the steps' ``region_sensed`` (``tactile.model``),
        ``None`` when the recording does not name it."""
        value = self.model.get("tactile_encoding")
        return None if value is None else str(value)


def read_episode(path: str | os.PathLike[str], transforms: bool = False) -> Episode:
    """The episode file ``path``, read with the ``mcap`` reader and the schemas stored in the file
    (``Episode`` has what each field holds); ``transforms``: ``/tf`` too (the viewer's frames)."""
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
            M.TOPIC_OBJECT: [],
            M.TOPIC_TARGET: [],
        }
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=[M.TOPIC_STEP, M.TOPIC_EVENTS, M.TOPIC_OBJECT, M.TOPIC_TARGET], log_time_order=True
        ):
            if channel.topic == M.TOPIC_STEP:
                steps.append(_step_dict(decoded, message.log_time))
            elif channel.topic == M.TOPIC_EVENTS:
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
    if M.META_MODEL in metadata:
        model = {k: json.loads(v) for k, v in metadata[M.META_MODEL].items()}
    summary_meta: dict[str, Any] = {}
    if M.META_SUMMARY in metadata:
        raw = metadata[M.META_SUMMARY]
        summary_meta = {
            k: (float(v) if k in ("return", "sim_time_s") else int(v)) for k, v in raw.items()
        }
    stats = summary.statistics
    return Episode(
        path=path,
        header={"profile": header.profile, "library": header.library},
        metadata=metadata,
        model=model,
        summary=summary_meta,
        channels=channels,
        compression=sorted({c.compression for c in summary.chunk_indexes}),
        message_count=stats.message_count if stats else None,
        start_time_ns=stats.message_start_time if stats else None,
        end_time_ns=stats.message_end_time if stats else None,
        steps=steps,
        events=events,
        object_pose=_pose_arrays(poses[M.TOPIC_OBJECT]),
        target_pose=_pose_arrays(poses[M.TOPIC_TARGET]),
        tf=_read_transforms(path) if transforms else {},
    )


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
        "region_sensed": _sensed(regions),
        "reward_terms": {t.name: t.value for t in msg.reward_terms},
        "reward": msg.reward,
        "goal_reached": msg.goal_reached,
        "dropped": msg.dropped,
        "rot_error": msg.rot_error if msg.HasField("rot_error") else None,
        "pos_error": msg.pos_error if msg.HasField("pos_error") else None,
    }


def _sensed(regions: list[Any]) -> np.ndarray | None:
    """``[R, 6]`` readings as the policy sensed them (``RegionWrench.sensed``, field 11), ``None``
    when the step has none: a file whose schema predates the field decodes its regions without the
    attribute, and a newer file leaves it empty when the recorder was given no readings."""
    rows = [list(getattr(r, "sensed", ())) for r in regions]
    if not any(rows):
        return None
    if any(len(row) != 6 for row in rows):
        raise ValueError(f"a step's regions carry sensed readings of {sorted({len(row) for row in rows})} values; expected 6 for every region")
    return np.array(rows, dtype=np.float64).reshape(len(regions), 6)


def _pose_arrays(rows: list[tuple[int, list[float], list[float]]]) -> dict[str, np.ndarray]:
    return {
        "log_time_ns": np.array([r[0] for r in rows], dtype=np.int64),
        "position": np.array([r[1] for r in rows], dtype=np.float64).reshape(-1, 3),
        "orientation_xyzw": np.array([r[2] for r in rows], dtype=np.float64).reshape(-1, 4),
    }


def _read_transforms(path: Path) -> dict[int, dict[str, tuple[list[float], list[float]]]]:
    """``/tf`` of an episode: log time (ns) -> child frame -> (translation, rotation xyzw)."""
    out: dict[int, dict[str, tuple[list[float], list[float]]]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _s, _c, message, decoded in reader.iter_decoded_messages(topics=[M.TOPIC_TF], log_time_order=True):
            frames = out.setdefault(message.log_time, {})
            for t in decoded.transforms:
                tr, q = t.translation, t.rotation
                frames[t.child_frame_id] = ([tr.x, tr.y, tr.z], [q.x, q.y, q.z, q.w])
    return out
