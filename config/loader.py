"""Parse YAML into frozen dataclasses, rejecting anything that does not fit the schema.

A schema is a frozen dataclass whose fields carry their limits in ``metadata``::

    mass: float = field(metadata=bounds(100.0, 10_000.0))

Unknown keys, missing keys, wrong types and out-of-range numbers raise :class:`ConfigError` whose
message is one line naming the file and the dotted key. Programs turn it into exit code 78.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import sys
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

EX_CONFIG = 78  # sysexits.h: configuration error

T = TypeVar("T")


class ConfigError(Exception):
    """A configuration file does not match its schema; the message is one line."""


def bounds(minimum: float | None = None, maximum: float | None = None) -> dict[str, float | None]:
    """Field metadata for an inclusive numeric range."""
    return {"min": minimum, "max": maximum}


def load_file(path: str | Path, schema: type[T]) -> T:
    """Read ``path`` and build ``schema`` from it, or raise :class:`ConfigError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}") from None
    return build(schema, document, source=str(path))


def build(schema: type[T], document: Any, source: str = "<config>", prefix: str = "") -> T:
    """Build a dataclass instance from a parsed YAML mapping."""
    if not isinstance(document, dict):
        raise ConfigError(f"{source}: {prefix or '<top>'}: expected a mapping")
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema) if f.init}
    unknown = sorted(set(document) - set(fields))
    if unknown:
        raise ConfigError(f"{source}: {_join(prefix, str(unknown[0]))}: unknown key")
    values = {}
    for name, field in fields.items():
        key = _join(prefix, name)
        if name not in document:
            if field.default is not dataclasses.MISSING:
                continue
            if field.default_factory is not dataclasses.MISSING:
                continue
            raise ConfigError(f"{source}: {key}: missing key")
        values[name] = _convert(hints[name], document[name], field.metadata, source, key)
    instance = schema(**values)
    check = getattr(instance, "validate", None)
    if check is not None:
        problem = check()
        if problem:
            raise ConfigError(f"{source}: {_join(prefix, problem)}")
    return instance


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _convert(hint: Any, value: Any, metadata: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        return build(hint, value, source, key)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        choices = [member.value for member in hint]
        if value not in choices:
            raise ConfigError(f"{source}: {key}: expected one of {choices}, got {value!r}")
        return hint(value)
    if origin is tuple:
        (item_hint, _ellipsis) = typing.get_args(hint)
        if not isinstance(value, list):
            raise ConfigError(f"{source}: {key}: expected a list")
        return tuple(_convert(item_hint, item, metadata, source, f"{key}[{i}]")
                     for i, item in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {key}: expected a mapping")
        _key_hint, item_hint = typing.get_args(hint)
        return {
            str(k): _convert(item_hint, v, metadata, source, f"{key}.{k}") for k, v in value.items()
        }
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        (inner,) = [option for option in options if option is not type(None)]
        return _convert(inner, value, metadata, source, key)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {key}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: {key}: expected an integer, got {value!r}")
        return _in_range(value, metadata, source, key)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{source}: {key}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{source}: {key}: expected a finite number, got {value!r}")
        return _in_range(float(value), metadata, source, key)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {key}: expected a string, got {value!r}")
        return value
    raise TypeError(f"schema type {hint!r} of {key} is not supported")


def _in_range(value: float, metadata: Any, source: str, key: str) -> Any:
    low, high = metadata.get("min"), metadata.get("max")
    if low is not None and value < low:
        raise ConfigError(f"{source}: {key}: {value} is below the minimum {low}")
    if high is not None and value > high:
        raise ConfigError(f"{source}: {key}: {value} is above the maximum {high}")
    return value


def exit_on_config_error(error: ConfigError) -> typing.NoReturn:
    """Print the one-line message and exit with EX_CONFIG (78)."""
    print(f"config error: {error}", file=sys.stderr)
    raise SystemExit(EX_CONFIG)
