"""Evaluation episodes as MCAP files that Foxglove and Rerun open directly.

One file is one episode. ``EpisodeRecorder`` checks each control step's frame and writes one message
per step on each per-step channel (``tactile.episodes.messages`` has the channels, their schemas and
the builders), with zstd-compressed chunks and protobuf encoding.

Message log and publish times are ``time_base_ns`` (0 by default) plus the step's simulated time
in ns, strictly increasing. Run information is in the MCAP metadata records ``tactile.run``
(the caller's dict), ``tactile.model`` (joint, region and body names, object shape and size, the
``tactile_encoding`` when the frames name it, as JSON) and ``tactile.summary`` (written on close).
``docs/episodes.md`` describes everything.

The file is written to ``<path>.tmp`` and renamed to ``<path>`` by ``close()``, so a finished file
is always complete; ``abort()`` (or an exception inside ``with``) removes the temporary file.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
from foxglove_schemas_protobuf.Log_pb2 import Log
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from tactile.episodes import messages as M
from tactile.episodes.messages import SceneStyle
from tactile.episodes.proto import episode_messages
from tactile.shared import core
from tactile.shared.fsio import fsync_dir

__all__ = ["EpisodeRecorder", "SceneStyle"]

OBJECT_SHAPES = tuple(core.object_shapes())

_REQUIRED_KEYS = (
    "time", "step", "joint_names", "qpos", "ctrl", "object_pos", "object_quat", "target_pos",
    "target_quat", "region_names", "active", "region_wrench", "region_pos", "region_quat",
    "body_names", "body_pos", "body_quat", "object_shape", "object_size",
)  # fmt: skip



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
            self._writer.add_metadata(M.META_RUN, self._run_metadata)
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
        stamp = M.timestamp(t_ns)
        half = f.get("region_half_size", self._region_half)
        assert half is not None  # the catalog's sizes were taken with the first frame without its own

        # Build every message first, so that a failure writes nothing of this step.
        step_msg = M.step_message(self._msgs, f, action_arr, terms, goal_reached, dropped)
        out: list[tuple[str, Any]] = [
            (M.TOPIC_STEP, step_msg),
            (M.TOPIC_TF, M.tf_message(f, stamp)),
            (M.TOPIC_OBJECT, M.pose_in_frame(f["object_pos"], f["object_quat"], stamp)),
            (M.TOPIC_TARGET, M.pose_in_frame(f["target_pos"], f["target_quat"], stamp)),
            (M.TOPIC_SCENE, M.scene_message(f, half, self._style, stamp)),
            (M.TOPIC_REGION_POINTS, M.region_points(f, self._style, stamp)),
            (M.TOPIC_HAND_POINTS, M.hand_points(f, stamp)),
            (M.TOPIC_OBJECT_POINTS, M.object_points(f, stamp)),
        ]
        successes = self._successes + goal_reached
        if goal_reached:
            text = f"success {successes} at step {f['step']} (t = {f['time']:.3f} s)"
            out.append((M.TOPIC_EVENTS, M.log_message(stamp, Log.Level.INFO, text)))
        if dropped:
            text = f"drop at step {f['step']} (t = {f['time']:.3f} s)"
            out.append((M.TOPIC_EVENTS, M.log_message(stamp, Log.Level.WARNING, text)))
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
            self._writer.add_metadata(M.META_SUMMARY, self._summary())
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
        fds_by_name = M.schemas()
        channels = {}
        for topic, schema_name in M.CHANNELS.items():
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
        f["region_names"], f["body_names"] = regions, bodies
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
        # The readings as the policy sensed them and their encoding: optional (a frame without
        # them records the clean wrench only), but the same for a whole episode (the layout).
        f["region_sensed"] = None if frame.get("region_sensed") is None else _array(frame, "region_sensed", (nr, 6))
        encoding = frame.get("tactile_encoding")
        if encoding is not None and (not isinstance(encoding, str) or not encoding):
            raise ValueError(f"frame['tactile_encoding'] must be the encoding's name (e.g. 'wrench6'), got {encoding!r}")
        f["tactile_encoding"] = encoding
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
            "tactile_encoding": encoding,
            "region_sensed": f["region_sensed"] is not None,
        }
        if self._layout is None:
            self._layout = layout
            self._writer.add_metadata(M.META_MODEL, M.model_metadata(layout, self._time_base_ns))
        elif layout != self._layout:
            changed = [k for k in layout if layout[k] != self._layout[k]]
            raise ValueError(
                f"frame of step {f['step']} changes {changed} within the episode; names, "
                f"sizes, the object and the sensing (tactile_encoding, whether region_sensed is "
                f"given) must stay the same for a whole episode"
            )
        if "region_half_size" not in f and self._region_half is None:
            self._region_half = _region_half_sizes(regions)
        return f

    def _summary(self) -> dict[str, str]:
        return {
            "steps": str(self._steps),
            "successes": str(self._successes),
            "drops": str(self._drops),
            "return": repr(self._return),
            "sim_time_s": repr(self._last_time),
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
