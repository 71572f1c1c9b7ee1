"""The messages of an episode file: its channels and their schemas, the metadata records and frame
names, and a builder of each message from one checked frame (``tactile.episodes.recording`` checks
the frames and writes the messages; ``tactile.episodes.reader`` decodes them).

One file is one episode. ``EpisodeRecorder`` writes one message per control step on each per-step
channel, with zstd-compressed chunks and protobuf encoding:

========================  ==========================  =============================================
channel                   schema                      content
========================  ==========================  =============================================
``/episode/step``         ``tactile.EpisodeStep``     step, time, qpos, ctrl, action, the 19 region
                                                      wrenches (and readings as the policy sensed
                                                      them), reward terms, flags, errors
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
(the caller's dict), ``tactile.model`` (joint, region and body names, object shape and size, the
sensing model's ``tactile_encoding`` when the frames name it, as JSON) and ``tactile.summary``
(written on close). ``docs/episodes.md`` describes everything.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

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
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.timestamp_pb2 import Timestamp
from mcap_protobuf.schema import build_file_descriptor_set

from tactile.episodes.colours import INACTIVE_RGBA, force_rgb
from tactile.episodes.proto import episode_file_descriptor_set
from tactile.shared import core
from tactile.shared import quat as Q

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


SENSED_SCALAR: dict[str, tuple[str, str]] = {
    "wrench6": ("|F| sensed", "N"),
    "force3": ("|F| sensed", "N"),
    "normal": ("F_n sensed", "N"),
    "magnitude": ("|F| sensed", "N"),
    "binary": ("contact", "0/1"),
}
"""What ``sensed_scalar`` is for each ``tactile_encoding``: a label and its unit."""


def sensed_scalar(sensed: np.ndarray) -> np.ndarray:
    """One number per region of sensed readings ``[..., R, 6]`` (``region_sensed``): |F| of slots
    0:3, i.e. the sensed force's magnitude under ``wrench6`` and ``force3``, and slot 0 itself under
    ``normal``, ``magnitude`` and ``binary`` (their slot 0 is >= 0 and slots 1 and 2 are 0)."""
    return np.linalg.norm(np.asarray(sensed, dtype=np.float64)[..., 0:3], axis=-1)


def sensed_label(encoding: str | None) -> tuple[str, str]:
    """``SENSED_SCALAR`` of ``encoding``, a generic label for an encoding it does not know (or none)."""
    if encoding in SENSED_SCALAR:
        return SENSED_SCALAR[encoding]
    return ("|slots 0:3| sensed", "encoding " + (encoding or "not recorded"))


def schemas() -> dict[str, FileDescriptorSet]:
    """Each schema name of ``CHANNELS`` and the protobuf file descriptors that define it."""
    return {
        "tactile.EpisodeStep": episode_file_descriptor_set(),
        "foxglove.FrameTransforms": build_file_descriptor_set(FrameTransforms),
        "foxglove.PoseInFrame": build_file_descriptor_set(PoseInFrame),
        "foxglove.SceneUpdate": build_file_descriptor_set(SceneUpdate),
        "foxglove.PointCloud": build_file_descriptor_set(PointCloud),
        "foxglove.Log": build_file_descriptor_set(Log),
    }


def model_metadata(layout: dict[str, Any], time_base_ns: int) -> dict[str, str]:
    """The ``tactile.model`` metadata record of an episode's layout (``tactile_encoding`` only when
    the frames name it)."""
    record = {
        "joint_names": json.dumps(layout["joint_names"]),
        "region_names": json.dumps(layout["region_names"]),
        "body_names": json.dumps(layout["body_names"]),
        "region_frames": json.dumps([core.REGION_SITE_PREFIX + n for n in layout["region_names"]]),
        "object_shape": json.dumps(layout["object_shape"]),
        "object_size": json.dumps(layout["object_size"]),
        "time_base_ns": json.dumps(time_base_ns),
    }
    if layout.get("tactile_encoding") is not None:
        record["tactile_encoding"] = json.dumps(layout["tactile_encoding"])
    return record


def step_message(msgs: Any, f: dict[str, Any], action: np.ndarray, terms: dict[str, float], goal_reached: bool, dropped: bool) -> Any:
    """``/episode/step``: a ``tactile.EpisodeStep`` of ``msgs`` (``episode_messages()``) from a checked frame."""
    msg = msgs.EpisodeStep(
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
    sensed = f.get("region_sensed")
    for i, name in enumerate(f["region_names"]):
        w = wrench[i].tolist()
        region = msg.regions.add(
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
        if sensed is not None:
            region.sensed.extend(sensed[i].tolist())
    for name, value in terms.items():
        msg.reward_terms.add(name=name, value=value)
    if f["rot_error"] is not None:
        msg.rot_error = f["rot_error"]
    if f["pos_error"] is not None:
        msg.pos_error = f["pos_error"]
    return msg


def tf_message(f: dict[str, Any], stamp: Timestamp) -> FrameTransforms:
    """``/tf``: world -> each hand body, the object, the target and each region frame."""
    msg = FrameTransforms()
    children = (
        list(zip(f["body_names"], f["body_pos"], f["body_quat"]))
        + [(OBJECT_FRAME, f["object_pos"], f["object_quat"])]
        + [(TARGET_FRAME, f["target_pos"], f["target_quat"])]
        + [
            (core.REGION_SITE_PREFIX + name, p, q)
            for name, p, q in zip(
                f["region_names"], f["region_pos"], f["region_quat"]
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


def scene_message(f: dict[str, Any], region_half: np.ndarray, style: SceneStyle, stamp: Timestamp) -> SceneUpdate:
    """``/scene``: the object, the target ghost, the hand bodies, the region boxes (half-sizes
    ``region_half``, ``[R, 3]``) coloured by force and the force arrows."""
    st = style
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
    half = region_half
    force_world = np.einsum("nij,nj->ni", Q.to_matrix(f["region_quat"]), wrench[:, :3])
    for i in range(len(f["region_names"])):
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


def region_points(f: dict[str, Any], style: SceneStyle, stamp: Timestamp) -> PointCloud:
    """``/regions/points``: region centres coloured by force, with the force magnitude and whether sensed."""
    fmag = np.linalg.norm(f["region_wrench"][:, :3], axis=1)
    points = np.zeros(len(fmag), dtype=_REGION_POINT)
    points["x"], points["y"], points["z"] = f["region_pos"].T
    full = style.force_color_full_n
    for i, (m, a) in enumerate(zip(fmag, f["active"])):
        c = _force_color(m, full, bool(a))
        points["red"][i], points["green"][i], points["blue"][i] = (
            round(255 * c.r), round(255 * c.g), round(255 * c.b)
        )
        points["alpha"][i] = 255 if f["active"][i] else 96
    points["force_magnitude"] = fmag
    points["active"] = f["active"]
    return _point_cloud(points, stamp)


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


def hand_points(f: dict[str, Any], stamp: Timestamp) -> PointCloud:
    """``/hand/points``: the hand body origins."""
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


def object_points(f: dict[str, Any], stamp: Timestamp) -> PointCloud:
    """``/object/points``: points on the object's and the target's surfaces."""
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


def timestamp(t_ns: int) -> Timestamp:
    """A protobuf timestamp of ``t_ns`` ns."""
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def _vec(v: Any) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quat_wxyz(q: Any) -> Quaternion:
    """A MuJoCo quaternion (w, x, y, z) as a Foxglove quaternion (fields x, y, z, w)."""
    return Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))


def pose_in_frame(pos: Any, quat: Any, stamp: Timestamp) -> PoseInFrame:
    """``/object/pose``, ``/target/pose``: a pose (MuJoCo position, wxyz quaternion) in ``world``."""
    return PoseInFrame(
        timestamp=stamp,
        frame_id=WORLD_FRAME,
        pose=Pose(position=_vec(pos), orientation=_quat_wxyz(quat)),
    )


def log_message(stamp: Timestamp, level: Any, text: str) -> Log:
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

