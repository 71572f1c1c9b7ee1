"""Typed views of the shared definitions that the Rust core owns (``tactile._core``).

Nothing here re-declares a region, an object or a schema: everything is read from the native
module, which embeds ``mjcf/regions.toml`` and ``mjcf/objects.toml``.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, fields
from typing import Any, TypeVar

from tactile import _core

PROTOCOL_VERSION: int = _core.PROTOCOL_VERSION
EXIT_FINISHED: int = _core.EXIT_FINISHED
EXIT_BAD_INPUT: int = _core.EXIT_BAD_INPUT
EXIT_INTERRUPTED: int = _core.EXIT_INTERRUPTED
RESULT_SCHEMA_VERSION: int = _core.RESULT_SCHEMA_VERSION
NUM_REGIONS: int = _core.NUM_REGIONS
REGION_SITE_PREFIX: str = _core.REGION_SITE_PREFIX
"""Prefix of each region's box site, contact sensor and recorded frame (``region:FFdis``)."""
REGION_OBJECT_SENSOR_PREFIX: str = _core.REGION_OBJECT_SENSOR_PREFIX
"""Prefix of each region's object-only contact sensor (``region_obj:FFdis``)."""
SMOOTHING_WINDOW: int = _core.SMOOTHING_WINDOW
"""Moving-average window of learning curves (epochs)."""
VERSION: str = _core.VERSION
"""Version of the tactile crates (the version a run records)."""
DEFAULT_OBJECT: str = _core.DEFAULT_OBJECT
"""The catalog object a command or an environment uses when none is named."""
STUDY_DENSE_UNITS: int = _core.STUDY_DENSE_UNITS
"""The study's network: units of the Dense+ReLU layer (``learner.dense_units``)."""
STUDY_LSTM_UNITS: int = _core.STUDY_LSTM_UNITS
"""The study's network: LSTM units (``learner.lstm_units``)."""
EPISODE_SUFFIX: str = _core.EPISODE_SUFFIX
"""What a recorded episode's file name in a run's ``episodes/`` ends with (``.mcap``)."""

D = TypeVar("D")


def _from_record(cls: type[D], record: dict[str, Any], **extra: Any) -> D:
    """``cls`` from one JSON record of the core: its fields are the record's keys (lists as
    tuples); a key the record has and ``cls`` lacks, or the other way round, is an error, so that
    a field the core adds or drops is never silently left behind here."""
    names = [f.name for f in fields(cls) if f.name not in extra]  # type: ignore[arg-type]
    if set(names) != set(record):
        raise RuntimeError(f"{cls.__name__}: the core gives {sorted(record)}, the worker reads {sorted(names)}; rebuild with `tactile setup --force`")

    def freeze(v: Any) -> Any:
        return tuple(freeze(x) for x in v) if isinstance(v, list) else v

    return cls(**extra, **{k: freeze(record[k]) for k in names})


@dataclass(frozen=True)
class Region:
    """One tactile region: a box site on ``body`` reporting contacts of collision geom ``geom``."""

    index: int
    name: str
    finger: str
    latitude: str
    body: str
    geom: str
    pos: tuple[float, float, float]
    half_size: tuple[float, float, float]
    draw: tuple[float, float]

    @property
    def site_name(self) -> str:
        """Name of the MJCF site and sensor of this region."""
        return REGION_SITE_PREFIX + self.name


@dataclass(frozen=True)
class ObjectKind:
    """A catalog object (sizes are MuJoCo sizes in metres, mass in kg)."""

    name: str
    shape: str
    size: tuple[float, float, float]
    mass: float
    shell: bool
    friction: float
    hold_region: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    note: str


@functools.cache
def regions() -> tuple[Region, ...]:
    """The 19 regions in catalog order."""
    return tuple(_from_record(Region, r, index=i) for i, r in enumerate(json.loads(_core.regions_json())))


def region_names() -> list[str]:
    """Region names in catalog order."""
    return [r.name for r in regions()]


def region(name: str) -> Region:
    """The region called ``name``; ``ValueError`` with the valid names otherwise."""
    for r in regions():
        if r.name == name:
            return r
    resolve_regions([name])  # raises with a suggestion and the valid names
    raise ValueError(f"`{name}` is a group, not a single region")


@functools.cache
def objects() -> tuple[ObjectKind, ...]:
    """The object catalog."""
    return tuple(_from_record(ObjectKind, o) for o in json.loads(_core.objects_json()))


def object_kind(name: str) -> ObjectKind:
    """The catalog object called ``name``; ``ValueError`` listing the valid names otherwise."""
    for o in objects():
        if o.name == name:
            return o
    raise ValueError(f"unknown object `{name}`; expected one of {', '.join(o.name for o in objects())}")


def object_names() -> list[str]:
    return [o.name for o in objects()]


def object_shapes() -> list[str]:
    """Object shapes (MuJoCo geom type names) the catalog and plans use."""
    return list(_core.object_shapes())


def validate_object_spec(obj: dict[str, Any]) -> dict[str, Any]:
    """A run spec's ``object`` checked by the core; returns it canonicalised (``ValueError`` otherwise)."""
    return dict(json.loads(_core.validate_object_spec(json.dumps(obj))))


def position_rows() -> dict[str, list[str]]:
    """The five regions each row of ``task.position_points`` observes."""
    return {k: list(v) for k, v in _core.position_rows().items()}


def episode_file(epoch: int, episode: int) -> str:
    """File name of a recorded evaluation episode in a run's ``episodes/``."""
    return str(_core.episode_file(epoch, episode))


def checkpoint_file(epoch: int) -> str:
    """File name of the checkpoint of ``epoch`` in a run's ``checkpoints/``."""
    return str(_core.checkpoint_file(epoch))


def checkpoint_epoch(name: str) -> int | None:
    """The epoch of a checkpoint file name, ``None`` when it is not one (temporary files, files set aside)."""
    found = _core.checkpoint_epoch(name)
    return None if found is None else int(found)


def parse_episode_file(name: str) -> tuple[int, int] | None:
    """``(epoch, episode)`` of an episode file name, ``None`` when it is not one."""
    found = _core.parse_episode_file(name)
    return None if found is None else (int(found[0]), int(found[1]))


def curve_summary(curve: list[float]) -> dict[str, Any]:
    """What ``result.json`` records of a consecutive-successes curve (score, window, final and
    smoothed values), computed by the core as the report computes it."""
    return dict(json.loads(_core.curve_summary_json([float(x) for x in curve])))


def object_spec(name: str) -> dict[str, Any]:
    """The run spec's ``object`` for catalog object ``name`` without overrides."""
    return dict(json.loads(_core.object_spec_json(name)))


def resolve_regions(names: list[str]) -> list[str]:
    """Region or group names (``fingertips``, ``palm``, ...) to region names in catalog order."""
    return list(_core.resolve_regions(list(names)))


def config_id(names: list[str]) -> str:
    """Canonical id of a configuration."""
    return str(_core.config_id(list(names)))


def load_spec(text: str) -> dict[str, Any]:
    """Parse and validate a ``spec.json`` text (schema owned by the Rust core)."""
    return json.loads(_core.validate_spec(text))


def validate_result(result: dict[str, Any]) -> dict[str, Any]:
    """Check a ``result.json`` payload against the Rust schema; returns it canonicalised."""
    return json.loads(_core.validate_result(json.dumps(result)))


def encode_event(event: str, **fields: Any) -> str:
    """One protocol line for ``event`` (checked against the Rust enum)."""
    return str(_core.encode_event(json.dumps({"event": event, **fields})))


def catalog_hash() -> str:
    """Hash of the embedded catalogs, compared by ``tactile doctor``."""
    return str(_core.catalog_hash())


@functools.cache
def run_layout() -> dict[str, str]:
    """File names of a run folder by role (``spec``, ``result``, ``metrics``, ``checkpoints``, ...)."""
    return dict(_core.run_layout())
