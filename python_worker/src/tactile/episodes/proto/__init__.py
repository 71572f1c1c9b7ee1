"""The project's own protobuf schema (package ``tactile``), built at run time.

There is no ``protoc`` in the toolchain, so the schema documented in ``episode.proto`` (next to
this file) is declared here as a ``google.protobuf.descriptor_pb2.FileDescriptorProto`` and turned
into message classes with ``message_factory.GetMessageClass``. The classes live in a private
``DescriptorPool``, so they never clash with other copies of the schema (for example the one a
reader builds from an MCAP file). ``tests/test_recording.py`` checks that ``episode.proto`` and
this descriptor declare the same messages, fields, numbers and labels.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE = "tactile"
FILE_NAME = "tactile/episode.proto"
PROTO_PATH = Path(__file__).with_name("episode.proto")
"""The documentation copy of the schema, in ``.proto`` syntax."""

_F = descriptor_pb2.FieldDescriptorProto
_TYPES = {
    "double": _F.TYPE_DOUBLE,
    "bool": _F.TYPE_BOOL,
    "string": _F.TYPE_STRING,
    "uint32": _F.TYPE_UINT32,
}

# (message, [(field name, number, type or message name, label)]), label in {"", "repeated",
# "optional"}; a type that is not a scalar names a message of this package. Fields are only ever
# added, with new numbers, so that files written before a field existed still decode (the field is
# then unset, or empty when repeated).
_MESSAGES: tuple[tuple[str, tuple[tuple[str, int, str, str], ...]], ...] = (
    (
        "RegionWrench",
        (
            ("name", 1, "string", ""),
            ("active", 2, "bool", ""),
            ("force_x", 3, "double", ""),
            ("force_y", 4, "double", ""),
            ("force_z", 5, "double", ""),
            ("torque_x", 6, "double", ""),
            ("torque_y", 7, "double", ""),
            ("torque_z", 8, "double", ""),
            ("force_magnitude", 9, "double", ""),
            ("torque_magnitude", 10, "double", ""),
            ("sensed", 11, "double", "repeated"),
        ),
    ),
    (
        "RewardTerm",
        (
            ("name", 1, "string", ""),
            ("value", 2, "double", ""),
        ),
    ),
    (
        "EpisodeStep",
        (
            ("step", 1, "uint32", ""),
            ("time", 2, "double", ""),
            ("qpos", 3, "double", "repeated"),
            ("ctrl", 4, "double", "repeated"),
            ("action", 5, "double", "repeated"),
            ("regions", 6, "RegionWrench", "repeated"),
            ("reward_terms", 7, "RewardTerm", "repeated"),
            ("reward", 8, "double", ""),
            ("goal_reached", 9, "bool", ""),
            ("dropped", 10, "bool", ""),
            ("rot_error", 11, "double", "optional"),
            ("pos_error", 12, "double", "optional"),
        ),
    ),
)


def schema_fields() -> dict[str, list[tuple[str, int, str, str]]]:
    """The declared fields per message, ``{message: [(name, number, type, label)]}``."""
    return {name: list(fields) for name, fields in _MESSAGES}


def episode_file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    """A fresh ``FileDescriptorProto`` of ``tactile/episode.proto`` (proto3)."""
    fd = descriptor_pb2.FileDescriptorProto(name=FILE_NAME, package=PACKAGE, syntax="proto3")
    for msg_name, fields in _MESSAGES:
        msg = fd.message_type.add(name=msg_name)
        for name, number, type_name, label in fields:
            f = msg.field.add(name=name, number=number, json_name=_json_name(name))
            if type_name in _TYPES:
                f.type = _TYPES[type_name]
            else:
                f.type = _F.TYPE_MESSAGE
                f.type_name = f".{PACKAGE}.{type_name}"
            f.label = _F.LABEL_REPEATED if label == "repeated" else _F.LABEL_OPTIONAL
            if label == "optional":
                # proto3 `optional`: explicit presence through a synthetic one-field oneof.
                f.proto3_optional = True
                f.oneof_index = len(msg.oneof_decl)
                msg.oneof_decl.add(name=f"_{name}")
    return fd


def episode_file_descriptor_set() -> descriptor_pb2.FileDescriptorSet:
    """The ``FileDescriptorSet`` registered as the MCAP schema of ``tactile.EpisodeStep``."""
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(episode_file_descriptor())
    return fds


@dataclass(frozen=True)
class EpisodeMessages:
    """The generated message classes."""

    EpisodeStep: Any
    RegionWrench: Any
    RewardTerm: Any


@functools.cache
def episode_messages() -> EpisodeMessages:
    """Message classes for the schema, built once per process in a private pool."""
    pool = descriptor_pool.DescriptorPool()
    pool.Add(episode_file_descriptor())
    classes = {
        name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{PACKAGE}.{name}"))
        for name, _ in _MESSAGES
    }
    return EpisodeMessages(**classes)


def _json_name(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(part.capitalize() for part in rest)
