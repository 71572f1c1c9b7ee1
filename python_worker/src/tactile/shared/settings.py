"""Task and learner settings as the Rust core declares them (``orchestrator/core/src/settings.rs``).

The worker declares no setting of its own: the schema (every key, its type, bounds, default and
documentation) comes from ``tactile._core``, and values are checked there too, so a plan that
``tactile plan check`` accepts is exactly what the worker accepts. ``Settings`` is an immutable,
attribute-style view over one complete, validated set of values: ``cfg.control_dt``.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar, TypeVar

from tactile import _core

S = TypeVar("S", bound="Settings")

SETTINGS_VERSION: int = _core.SETTINGS_VERSION


@functools.cache
def schema(section: str) -> dict[str, Any]:
    """``{"version", "section", "settings": [{"key", "kind", "default", "group", "doc"}]}``."""
    out = json.loads(_core.settings_schema_json(section))
    if out["version"] != SETTINGS_VERSION:
        raise RuntimeError(f"settings schema version {out['version']} is not {SETTINGS_VERSION}; rebuild with `tactile setup --force`")
    return dict(out)


def resolve(section: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every setting of ``section`` with ``overrides`` applied, checked by the core; ``ValueError``
    naming the key (with a did-you-mean) otherwise."""
    return dict(json.loads(_core.resolve_settings(section, json.dumps(dict(overrides or {})))))


def choices(section: str, key: str) -> list[str]:
    """The values a choice setting takes (``task.touch``: skin, object, object_native)."""
    for s in schema(section)["settings"]:
        if s["key"] == key and s["kind"].get("type") == "choice":
            return list(s["kind"]["choices"])
    raise KeyError(f"{section}.{key} is not a choice setting")


def not_a_choice(section: str, key: str, value: Any) -> ValueError:
    """The error for a value of a choice setting that the code does not handle, naming the allowed ones."""
    return ValueError(f"{section}.{key} = {value!r} is not one of {', '.join(choices(section, key))}")


class Settings(Mapping[str, Any]):
    """A complete, validated, read-only set of one section's settings (see the module doc)."""

    SECTION: ClassVar[str] = ""

    __slots__ = ("_values",)

    def __init__(self, values: Mapping[str, Any] | None = None, **changes: Any) -> None:
        """The defaults with ``values`` and then ``changes`` applied."""
        object.__setattr__(self, "_values", resolve(self.SECTION, {**(values or {}), **changes}))

    @classmethod
    def from_overrides(cls: type[S], overrides: Mapping[str, Any] | None = None) -> S:
        """The defaults with ``overrides`` applied (unknown keys and bad values raise ``ValueError``)."""
        return cls(overrides or {})

    @classmethod
    def field_names(cls) -> list[str]:
        return [s["key"] for s in schema(cls.SECTION)["settings"]]

    def replace(self: S, **changes: Any) -> S:
        """A copy with ``changes`` applied (checked like any override)."""
        return type(self)({**self._values, **changes})

    def as_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(self._values))

    def __getattr__(self, name: str) -> Any:
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(f"no {self.SECTION} setting `{name}`") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{self.SECTION} settings are read-only; use .replace({name}=...)")

    def __getitem__(self, key: str) -> Any:
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Settings) and other.SECTION == self.SECTION and other._values == self._values

    def __hash__(self) -> int:
        return hash(json.dumps(self._values, sort_keys=True))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._values!r})"
