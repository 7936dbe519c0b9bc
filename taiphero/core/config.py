"""Scenario configuration: TOML files -> the typed, frozen dataclasses of taiphero.core.scenario.

SI units throughout (m, s, rad), except where a key's name says otherwise (`_deg`).
The loader is generic: it walks the dataclass fields and their type hints, so a new
key or section is just a new field. Per-field limits live in the field metadata
(see `_f`); checks across fields live in each class's `_problems` method.

Every bad input raises `InputError(source, "dotted.key", message)`, where source is
the scenario file (or "--set" for a command-line override).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import re
import tomllib
import types
from collections.abc import Sequence
from dataclasses import MISSING
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from taiphero import scenarios
from taiphero.core.errors import InputError, did_you_mean
from taiphero.core.scenario import (
    BehaviourConfig,
    Circle,
    LidarConfig,
    LocalizationConfig,
    MapConfig,
    NavigationConfig,
    PheromoneConfig,
    Resource,
    RobotsConfig,
    Scenario,
    SensorConfig,
)

__all__ = [
    "BehaviourConfig",
    "Circle",
    "LidarConfig",
    "LocalizationConfig",
    "MapConfig",
    "NavigationConfig",
    "PheromoneConfig",
    "Resource",
    "RobotsConfig",
    "Scenario",
    "SensorConfig",
    "apply_overrides",
    "from_dict",
    "load_scenario",
    "parse_override",
    "to_dict",
]


# ---------------------------------------------------------------- public functions


def load_scenario(path_or_name: str | os.PathLike, overrides: Sequence[str] = ()) -> Scenario:
    """Load a built-in scenario by name, or a `.toml` file, apply `overrides`, validate."""
    path = _locate(path_or_name)
    source = str(path)
    raw = _read_toml(path, source)
    for key in _internal_keys(Scenario):
        if key in raw:
            raise InputError(source, key, f'unknown key; "{key}" is set by the loader')
    raw, overridden = _apply(raw, overrides, "--set")
    raw.update(source=source, base_dir=os.path.dirname(os.path.abspath(path)))
    try:
        return from_dict(raw, source)
    except InputError as error:
        # A bad value that came from the command line should not blame the file.
        if error.field and any(_is_within(error.field, key) for key in overridden):
            raise InputError("--set", error.field, error.message) from None
        raise


def parse_override(text: str, source: str = "--set") -> tuple[str, Any]:
    """Split `section.key=value` into ("section.key", value).

    The value is read as a TOML value (numbers, booleans, strings, arrays, inline
    tables) and falls back to the plain text, so `map.yaml=maps/a.yaml` works unquoted.
    """
    key, sep, text_value = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part.strip() for part in key.split(".")):
        raise InputError(source, text or None, "expected section.key=value")
    try:
        parsed = tomllib.loads("v = " + text_value)
    except tomllib.TOMLDecodeError:
        parsed = {}
    value = parsed["v"] if list(parsed) == ["v"] else text_value.strip()
    return ".".join(part.strip() for part in key.split(".")), value


def apply_overrides(raw: dict, overrides: Sequence[str], source: str = "--set") -> dict:
    """A copy of the raw scenario dict with each `section.key=value` override set.

    Keys are checked against the schema; an array of tables is indexed from 0
    (`resources.1.quality=15`) or by name (`resources.B.quality=15`). Tables missing
    from the file are created. Values are checked later, when the dict is loaded.
    """
    return _apply(raw, overrides, source)[0]


def to_dict(scenario: Scenario) -> dict:
    """The resolved scenario as plain JSON-able data (tables as dicts, arrays as lists)."""
    return _plain(scenario)


def from_dict(data: dict, source: str | None = None) -> Scenario:
    """Build and validate a Scenario from a dict in the TOML (or `to_dict`) layout.

    `source` names the origin in error messages (default: the dict's own "source").
    A relative map.yaml is resolved against the dict's "base_dir" and must exist.
    """
    if source is None and isinstance(data, dict) and isinstance(data.get("source"), str):
        source = data["source"]
    scenario = _build(Scenario, data, source, "")
    if scenario.map.yaml is not None:
        yaml_path = os.path.normpath(os.path.join(scenario.base_dir or "", scenario.map.yaml))
        if not os.path.isfile(yaml_path):
            raise InputError(source, "map.yaml", f"no such file: {yaml_path}")
        scenario = dataclasses.replace(
            scenario, map=dataclasses.replace(scenario.map, yaml=yaml_path)
        )
    return scenario


# ---------------------------------------------------------------- reading files


def _locate(path_or_name: str | os.PathLike) -> Path:
    text = os.fspath(path_or_name)
    if not isinstance(path_or_name, os.PathLike) and text in scenarios.names():
        return scenarios.path(text)
    looks_like_path = (
        isinstance(path_or_name, os.PathLike)
        or text.endswith(".toml")
        or "/" in text
        or os.sep in text
        or os.path.exists(text)
    )
    if looks_like_path:
        return Path(text)
    return scenarios.path(text)  # raises InputError, with a "did you mean"


def _read_toml(path: Path, source: str) -> dict:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(source, None, "no such file") from None
    except IsADirectoryError:
        raise InputError(source, None, "is a directory, not a TOML file") from None
    except OSError as error:
        raise InputError(source, None, f"cannot read: {error.strerror or error}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError(source, None, "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        where = re.search(r"\s*\(at (line \d+, column \d+)\)", message)
        if where:
            message = message[: where.start()] + message[where.end() :]
        raise InputError(
            source, where.group(1) if where else None, f"invalid TOML: {message}"
        ) from None


# ---------------------------------------------------------------- the generic loader


@functools.cache
def _schema(cls: type) -> dict[str, tuple[dataclasses.Field, Any]]:
    """Field name -> (field, resolved type hint)."""
    hints = get_type_hints(cls)
    return {f.name: (f, hints[f.name]) for f in dataclasses.fields(cls)}


def _toml_keys(cls: type) -> list[str]:
    return [name for name, (f, _) in _schema(cls).items() if not f.metadata.get("internal")]


def _internal_keys(cls: type) -> list[str]:
    return [name for name, (f, _) in _schema(cls).items() if f.metadata.get("internal")]


def _has_default(f: dataclasses.Field) -> bool:
    return f.default is not MISSING or f.default_factory is not MISSING


def _join(prefix: str, key: str | int) -> str:
    return f"{prefix}.{key}" if prefix else str(key)


def _is_within(field_key: str, key: str) -> bool:
    return field_key == key or field_key.startswith(key + ".")


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a number ({value:g})"
    if isinstance(value, str):
        return f'a string ("{value}")' if len(value) <= 40 else "a string"
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    if value is None:
        return "nothing (null)"
    return f"a {type(value).__name__}"


def _expected(hint: Any) -> str:
    if dataclasses.is_dataclass(hint):
        return "a table"
    if get_origin(hint) is tuple:
        return "an array"
    if get_origin(hint) is Literal:
        return "one of " + ", ".join(f'"{choice}"' for choice in get_args(hint))
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}
    return names.get(hint, str(hint))


def _build(cls: type, raw: Any, source: str | None, prefix: str) -> Any:
    """An instance of dataclass `cls` from the table `raw` found at key `prefix`."""
    if not isinstance(raw, dict):
        raise InputError(source, prefix or None, f"expected a table, got {_describe(raw)}")
    schema = _schema(cls)
    # Internal keys (source, base_dir) are only accepted at the top (from_dict).
    known = _toml_keys(cls) if prefix else list(schema)
    for key in raw:
        if key not in known:
            raise _unknown_key(source, prefix, str(key), _toml_keys(cls))
    values = {}
    for name, (f, hint) in schema.items():
        key = _join(prefix, name)
        if name in raw:
            values[name] = _convert(hint, raw[name], source, key)
            _check_limits(values[name], f.metadata, source, key)
        elif not _has_default(f):
            values[name] = _default_table(hint, source, key)
    obj = cls(**values)
    problems = obj._problems() if hasattr(obj, "_problems") else ()
    for key, message in problems:
        raise InputError(source, _join(prefix, key) if key else prefix or None, message)
    return obj


def _default_table(hint: Any, source: str | None, key: str) -> Any:
    """A left-out table is all defaults; it is required when those are not valid."""
    if dataclasses.is_dataclass(hint):
        try:
            return _build(hint, {}, source, key)
        except InputError:
            raise InputError(source, key, f"missing required table [{key}]") from None
    if get_origin(hint) is tuple and dataclasses.is_dataclass(get_args(hint)[0]):
        raise InputError(source, key, f"missing: at least one [[{key}]] table is required")
    raise InputError(source, key, "missing required key")


def _unknown_key(source: str | None, prefix: str, key: str, known: list[str]) -> InputError:
    hint = did_you_mean(key, known) or "; expected one of: " + ", ".join(known)
    return InputError(source, _join(prefix, key), f"unknown key{hint}")


def _convert(hint: Any, value: Any, source: str | None, key: str) -> Any:
    """`value` checked against the type `hint` (and made immutable)."""
    origin, args = get_origin(hint), get_args(hint)

    def wrong_type() -> InputError:
        return InputError(source, key, f"expected {_expected(hint)}, got {_describe(value)}")

    if dataclasses.is_dataclass(hint):
        return _build(hint, value, source, key)
    if origin in (Union, types.UnionType):  # only `X | None` is used
        if value is None and type(None) in args:
            return None
        (inner,) = [arg for arg in args if arg is not type(None)]
        return _convert(inner, value, source, key)
    if origin is Literal:
        if not isinstance(value, str):
            raise wrong_type()
        if value not in args:
            choices = [str(choice) for choice in args]
            raise InputError(
                source,
                key,
                f'must be one of {", ".join(choices)}, got "{value}"{did_you_mean(value, choices)}',
            )
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise wrong_type()
        if len(args) == 2 and args[1] is Ellipsis:
            item_hints = [args[0]] * len(value)
        else:
            if len(value) != len(args):
                what = "numbers" if all(arg is float for arg in args) else "items"
                raise InputError(
                    source, key, f"expected an array of {len(args)} {what}, got {len(value)}"
                )
            item_hints = list(args)
        return tuple(
            _convert(item_hint, item, source, _join(key, i))
            for i, (item_hint, item) in enumerate(zip(item_hints, value, strict=True))
        )
    if hint is bool:
        if not isinstance(value, bool):
            raise wrong_type()
        return value
    if hint is int:
        # bool is a subclass of int in Python, but `count = true` is a mistake.
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong_type()
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong_type()
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise InputError(source, key, f"must be a finite number, got {value}")
        return number
    if hint is str:
        if not isinstance(value, str):
            raise wrong_type()
        return value
    raise TypeError(f"config: unsupported type hint {hint!r} for {key}")


def _check_limits(value: Any, limits: dict, source: str | None, key: str) -> None:
    def fail(message: str) -> None:
        raise InputError(source, key, message)

    if value is None:
        return
    shown = f"{value:g}" if isinstance(value, float) else str(value)
    if "gt" in limits and not value > limits["gt"]:
        fail(f"must be > {limits['gt']}, got {shown}")
    if "ge" in limits and not value >= limits["ge"]:
        fail(f"must be >= {limits['ge']}, got {shown}")
    if "le" in limits and not value <= limits["le"]:
        fail(f"must be <= {limits['le']}, got {shown}")
    if limits.get("odd") and value % 2 != 1:
        fail(f"must be odd (so that there is a centre cell), got {shown}")
    if limits.get("nonempty") and len(value) == 0:
        fail("must have at least one entry" if isinstance(value, tuple) else "must not be empty")


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value


# ---------------------------------------------------------------- overrides


def _apply(raw: dict, overrides: Sequence[str], source: str) -> tuple[dict, list[str]]:
    """apply_overrides, also returning each override's key with names turned into indexes."""
    raw = copy.deepcopy(raw)
    keys = [_set(raw, *parse_override(text, source), source) for text in overrides]
    return raw, keys


def _set(raw: dict, dotted: str, value: Any, source: str) -> str:
    """Set raw[dotted] = value, walking the schema alongside the dict; the key set."""
    node: Any = raw
    hint: Any = Scenario
    done = ""
    parts = dotted.split(".")
    for depth, part in enumerate(parts):
        if dataclasses.is_dataclass(hint):
            keys = _toml_keys(hint)
            if part not in keys:
                raise _unknown_key(source, done, part, keys)
            slot: str | int = part
            hint = _schema(hint)[part][1]
        elif get_origin(hint) is tuple:
            slot = _index(node, part, source, done)
            args = get_args(hint)
            variadic = len(args) == 2 and args[1] is Ellipsis
            hint = args[0] if variadic else args[min(slot, len(args) - 1)]
        else:
            raise InputError(source, _join(done, part), f"{done} is a single value, not a table")
        while get_origin(hint) in (Union, types.UnionType):  # `X | None`: walk into X
            (hint,) = [arg for arg in get_args(hint) if arg is not type(None)]
        done = _join(done, slot)

        if depth == len(parts) - 1:
            node[slot] = value
            return done
        if isinstance(node, dict) and slot not in node and dataclasses.is_dataclass(hint):
            node[slot] = {}  # a table the file left out (all defaults)
        node = node[slot] if isinstance(node, list) else node.get(slot)
        if dataclasses.is_dataclass(hint) and not isinstance(node, dict):
            raise InputError(source, done, f"is not a table in the scenario, cannot set {dotted}")
    raise AssertionError("unreachable")


def _index(node: Any, part: str, source: str, done: str) -> int:
    """The position in the array `node` named by `part`: a 0-based index or a name."""
    if not isinstance(node, list):
        raise InputError(source, done, "is not an array in the scenario")
    if part.isascii() and part.isdigit():
        if int(part) < len(node):
            return int(part)
        raise InputError(
            source, _join(done, part), f"no such entry: {done} has {len(node)} (indexed from 0)"
        )
    names = [str(item.get("name")) for item in node if isinstance(item, dict) and "name" in item]
    for i, item in enumerate(node):
        if isinstance(item, dict) and item.get("name") == part:
            return i
    raise InputError(
        source,
        _join(done, part),
        f'no entry named "{part}"{did_you_mean(part, names)}; use an index from 0 or a name',
    )
