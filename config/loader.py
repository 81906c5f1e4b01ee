"""Parse YAML into frozen dataclasses, rejecting anything that does not fit the schema.

A schema is a frozen dataclass whose fields carry their limits in ``metadata``::

    mass: float = field(metadata=bounds(100.0, 10_000.0))

Unknown keys, missing keys, wrong types and out-of-range numbers raise :class:`ConfigError` whose
message is one line naming the file and the dotted key. Programs turn it into exit code 78.

The YAML is read by :class:`ConfigLoader`, PyYAML's safe loader narrowed to what a configuration
file needs, so that a hostile or mistyped file is refused quickly and with a short message:

- at most :data:`MAX_FILE_BYTES` bytes, strict UTF-8;
- YAML 1.2 core scalars only: ``true``/``false``, ``null``, decimal integers of at most
  :data:`MAX_INT_DIGITS` digits, decimal floats; no YAML 1.1 base-60 (``1:30`` is not 90), no
  octal ``010``, no ``yes``/``on``, no timestamps, no merge keys, no other tags;
- mapping keys are plain strings of printable characters, at most :data:`MAX_KEY_LENGTH` long,
  each once per mapping (a duplicate is an error, never "the last one wins");
- at most :data:`MAX_DEPTH` levels of nesting, :data:`MAX_ITEMS` entries per list or mapping
  and :data:`MAX_NODES` values in the whole document with every alias expanded (a "billion
  laughs" file is refused while it is being read, not after it has been built).

Messages never contain the repr of a value that can be large: :func:`describe` shows a short,
clipped form, and :func:`exit_on_config_error` clips and escapes the whole line once more.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
import sys
import types
import typing
from collections.abc import Hashable
from pathlib import Path
from typing import Any, TypeVar

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

EX_CONFIG = 78  # sysexits.h: configuration error

MAX_FILE_BYTES = 256 * 1024  # the largest shipped file is 10 KB
MAX_DEPTH = 16               # nesting levels of lists and mappings (the schemas use 3)
MAX_ITEMS = 1024             # entries of one list or mapping (cpu_affinity: 1024 CPUs)
MAX_NODES = 20_000           # values in a document, aliases expanded (controller.yaml: ~300)
MAX_INT_DIGITS = 20          # 2**64 has 20 digits
MAX_KEY_LENGTH = 64
MAX_MESSAGE = 300            # characters of a printed configuration error

if typing.TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")

_STR = "tag:yaml.org,2002:str"


class ConfigError(Exception):
    """A configuration file does not match its schema; the message is one line."""


def bounds(minimum: float | None = None, maximum: float | None = None) -> dict[str, float | None]:
    """Field metadata for an inclusive numeric range."""
    return {"min": minimum, "max": maximum}


# -- messages ----------------------------------------------------------------------------------
_UNPRINTABLE = re.compile(r"[^\x20-\x7e\u00a0-\ud7ff\ue000-\ufffd]")


def clip(text: str, limit: int = 40) -> str:
    """``text`` on one line with control characters escaped, at most about ``limit`` long."""
    shown = _UNPRINTABLE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"),
                             text[: limit + 1])
    if len(text) > limit:
        return f"{shown[:limit]}... ({len(text)} characters)"
    return shown


def describe(value: Any) -> str:
    """A short, bounded description of a parsed value for an error message (never its full
    repr: a list of a million items or a 5000-digit integer must not end up in a log)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        if value.bit_length() > 64:
            return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return repr(clip(value))
    if isinstance(value, list | tuple):
        return f"a list of {len(value)} items"
    if isinstance(value, dict):
        return f"a mapping of {len(value)} keys"
    return f"a {type(value).__name__}"


def _key_text(key: Any) -> str:
    return clip(key, MAX_KEY_LENGTH) if isinstance(key, str) else describe(key)


# -- the YAML loader ---------------------------------------------------------------------------
class ConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader narrowed to configuration files (see the module docstring).

    Pure Python on purpose: the C parser composes the whole document in C, where the nesting,
    size and alias bounds below could not be checked while reading."""

    yaml_implicit_resolvers: typing.ClassVar[dict] = {}  # type: ignore[misc]  # per class in PyYAML
    yaml_constructors: typing.ClassVar[dict] = {}
    yaml_multi_constructors: typing.ClassVar[dict] = {}

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0                      # values composed so far, aliases expanded
        self._sizes: dict[int, int] = {}     # id(node) -> its expanded size, once complete

    # Composition: nesting depth, entries per collection, expanded size.
    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        in_list = isinstance(index, int) and index >= MAX_ITEMS
        in_mapping = isinstance(parent, MappingNode) and index is None and \
            len(parent.value) >= MAX_ITEMS
        if in_list or in_mapping:
            raise ComposerError(None, None, f"more than {MAX_ITEMS} entries in one list or "
                                "mapping", event.start_mark)
        if isinstance(event, AliasEvent):
            node = super().compose_node(parent, index)
            size = self._sizes.get(id(node))
            if size is None:
                raise ComposerError(None, None, "recursive alias",
                                    event.start_mark)  # type: ignore[arg-type]  # C Mark
            self._count(size, event)
            return node
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels",
                                event.start_mark)
        before = self._nodes
        self._count(1, event)
        node = super().compose_node(parent, index)
        self._depth -= 1
        self._sizes[id(node)] = self._nodes - before
        return node

    def _count(self, size: int, event: Any) -> None:
        self._nodes += size
        if self._nodes > MAX_NODES:
            raise ComposerError(None, None, f"more than {MAX_NODES} values (aliases expanded)",
                                event.start_mark)

    # Construction: string keys, each once.
    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Hashable, Any]:
        if not isinstance(node, MappingNode):
            raise ConstructorError(None, None, "expected a mapping", node.start_mark)
        mapping: dict[Hashable, Any] = {}
        first_line: dict[str, int] = {}
        for key_node, value_node in node.value:
            if not (isinstance(key_node, ScalarNode) and key_node.tag == _STR):
                shown = clip(key_node.value) if isinstance(key_node, ScalarNode) else \
                    "a " + ("list" if isinstance(key_node, SequenceNode) else "mapping")
                raise ConstructorError(None, None, f"key {shown} is not a string",
                                       key_node.start_mark)
            key = key_node.value
            if not key or len(key) > MAX_KEY_LENGTH or _UNPRINTABLE.search(key):
                raise ConstructorError(None, None, f"key {clip(key)!r} is not a name (1 to "
                                       f"{MAX_KEY_LENGTH} printable characters)",
                                       key_node.start_mark)
            if key in mapping:
                raise ConstructorError(None, None, f"duplicate key {key!r} (first at line "
                                       f"{first_line[key] + 1})", key_node.start_mark)
            first_line[key] = key_node.start_mark.line
            mapping[key] = self.construct_object(value_node, deep=deep)
        return mapping

    def construct_int(self, node: Any) -> int:
        text = self.construct_scalar(node)
        digits = text.lstrip("+-")
        if not digits.isascii() or not digits.isdigit():
            raise ConstructorError(None, None, f"{clip(text)!r} is not a decimal integer",
                                   node.start_mark)
        if len(digits) > MAX_INT_DIGITS:
            raise ConstructorError(None, None, f"an integer of {len(digits)} digits (at most "
                                   f"{MAX_INT_DIGITS})", node.start_mark)
        return int(text, 10)

    def construct_float(self, node: Any) -> float:
        text = self.construct_scalar(node).lower()
        if text.lstrip("+-") == ".inf":
            return -math.inf if text.startswith("-") else math.inf
        if text == ".nan":
            return math.nan
        try:
            return float(text)
        except ValueError:
            raise ConstructorError(None, None, f"{clip(text)!r} is not a number",
                                   node.start_mark) from None

    def construct_bool(self, node: Any) -> bool:
        text = self.construct_scalar(node)
        if text.lower() not in ("true", "false"):
            raise ConstructorError(None, None, f"{clip(text)!r} is not true or false",
                                   node.start_mark)
        return text.lower() == "true"

    def construct_unknown(self, node: Any) -> None:
        raise ConstructorError(None, None, f"tag {clip(str(node.tag))!r} is not allowed in a "
                               "configuration file", node.start_mark)


# YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#1032-tag-resolution), decimal only.
# Integers come before floats: the first resolver that matches wins.
ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:null",
                                   re.compile(r"^(?:~|null|Null|NULL|)$"), ["~", "n", "N", ""])
ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:bool",
                                   re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                   list("tTfF"))
ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:int",
                                   re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$"), list("-+0123456789"))
ConfigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:\.[0-9]+|(?:0|[1-9][0-9]*)(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
                   |[-+]?\.(?:inf|Inf|INF)
                   |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))
ConfigLoader.add_constructor("tag:yaml.org,2002:null", yaml.SafeLoader.construct_yaml_null)  # type: ignore[type-var]  # stub
ConfigLoader.add_constructor("tag:yaml.org,2002:bool", ConfigLoader.construct_bool)
ConfigLoader.add_constructor("tag:yaml.org,2002:int", ConfigLoader.construct_int)
ConfigLoader.add_constructor("tag:yaml.org,2002:float", ConfigLoader.construct_float)
ConfigLoader.add_constructor(_STR, yaml.SafeLoader.construct_yaml_str)  # type: ignore[type-var]  # stub
ConfigLoader.add_constructor("tag:yaml.org,2002:seq", yaml.SafeLoader.construct_yaml_seq)  # type: ignore[type-var]  # stub
ConfigLoader.add_constructor("tag:yaml.org,2002:map", yaml.SafeLoader.construct_yaml_map)  # type: ignore[type-var]  # stub
ConfigLoader.add_constructor(None, ConfigLoader.construct_unknown)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """'line L, column C: problem' for a PyYAML error, bounded."""
    if isinstance(exc, yaml.reader.ReaderError):
        return f"character {exc.character!r} at offset {exc.position} is not allowed in YAML"
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or "syntax error"
    return f"{where}{clip(str(problem), 160)}"


def parse_text(text: str, source: str = "<config>") -> Any:
    """Parse one YAML document with :class:`ConfigLoader`, or raise :class:`ConfigError`."""
    loader = ConfigLoader(text)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML at {_yaml_problem(exc)}") from None
    except RecursionError:   # not expected below MAX_DEPTH; never a 3,000-line traceback
        raise ConfigError(f"{source}: nested too deeply") from None
    finally:
        loader.dispose()


def read_text(path: Path) -> str:
    """The file's text: at most MAX_FILE_BYTES, strict UTF-8, or :class:`ConfigError`."""
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"{path}: larger than {MAX_FILE_BYTES} bytes: not a configuration "
                          "file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{path}: not UTF-8: byte 0x{data[exc.start]:02X} at line {line}"
                          ) from None


def load_file(path: str | Path, schema: type[T]) -> T:
    """Read ``path`` and build ``schema`` from it, or raise :class:`ConfigError`."""
    path = Path(path)
    document = parse_text(read_text(path), source=str(path))
    return build(schema, document, source=str(path))


# -- schema ------------------------------------------------------------------------------------
def build(schema: type[T], document: Any, source: str = "<config>", prefix: str = "") -> T:
    """Build a dataclass instance from a parsed YAML mapping."""
    if not isinstance(document, dict):
        raise ConfigError(f"{source}: {prefix or '<top>'}: expected a mapping, got "
                          f"{describe(document)}")
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema) if f.init}
    unknown = sorted((key for key in document if key not in fields), key=str)
    if unknown:
        raise ConfigError(f"{source}: {_join(prefix, _key_text(unknown[0]))}: unknown key")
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
        return build(typing.cast(type, hint), value, source, key)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        choices = [member.value for member in hint]
        if isinstance(value, list | dict) or value not in choices:
            raise ConfigError(f"{source}: {key}: expected one of {choices}, got "
                              f"{describe(value)}")
        return hint(value)
    if origin is tuple:
        (item_hint, _ellipsis) = typing.get_args(hint)
        if not isinstance(value, list):
            raise ConfigError(f"{source}: {key}: expected a list, got {describe(value)}")
        if len(value) > MAX_ITEMS:
            raise ConfigError(f"{source}: {key}: more than {MAX_ITEMS} entries")
        return tuple(_convert(item_hint, item, metadata, source, f"{key}[{i}]")
                     for i, item in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {key}: expected a mapping, got {describe(value)}")
        _key_hint, item_hint = typing.get_args(hint)
        converted = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ConfigError(f"{source}: {key}: key {describe(k)} is not a string")
            converted[k] = _convert(item_hint, v, metadata, source, f"{key}.{_key_text(k)}")
        return converted
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        (inner,) = [option for option in options if option is not type(None)]
        return _convert(inner, value, metadata, source, key)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {key}: expected true or false, got {describe(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{source}: {key}: expected an integer, got {describe(value)}")
        return _in_range(value, metadata, source, key)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{source}: {key}: expected a number, got {describe(value)}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise ConfigError(f"{source}: {key}: expected a finite number, got "
                              f"{describe(value)}")
        return _in_range(number, metadata, source, key)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {key}: expected a string, got {describe(value)}")
        return value
    raise TypeError(f"schema type {hint!r} of {key} is not supported")


def _in_range(value: float, metadata: Any, source: str, key: str) -> Any:
    low, high = metadata.get("min"), metadata.get("max")
    if low is not None and value < low:
        raise ConfigError(f"{source}: {key}: {value} is below the minimum {low}")
    if high is not None and value > high:
        raise ConfigError(f"{source}: {key}: {value} is above the maximum {high}")
    return value


def error_line(error: ConfigError) -> str:
    """The one line printed for ``error``: control characters escaped, length bounded."""
    return "config error: " + clip(str(error), MAX_MESSAGE)


def exit_on_config_error(error: ConfigError) -> typing.NoReturn:
    """Print the one-line message and exit with EX_CONFIG (78)."""
    print(error_line(error), file=sys.stderr)
    raise SystemExit(EX_CONFIG)
