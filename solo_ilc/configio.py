"""Loading YAML into frozen dataclasses, refusing anything that does not fit.

Every error names the file and the dotted key path (``controller.c[2]``), so a user who
mistypes a gain learns where, not just that something is wrong. The schema is the
dataclass itself: field types say what is accepted, ``spec(...)`` metadata says the range
and, where the YAML key is a Python keyword (``lambda``), its spelling in the file.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value was refused; ``str()`` names the file and the key."""

    def __init__(self, file: str | Path, key: str, message: str) -> None:
        self.file = str(file)
        self.key = key
        self.message = message
        where = f"{self.file}: {key}" if key else self.file
        super().__init__(f"{where}: {message}")


def spec(
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    key: str | None = None,
    doc: str = "",
) -> dict[str, Any]:
    """Field metadata: numeric bounds (applied to every element of a tuple) and the YAML key."""
    return {"gt": gt, "ge": ge, "lt": lt, "le": le, "key": key, "doc": doc}


def yaml_key(f: dataclasses.Field[Any]) -> str:
    return str(f.metadata.get("key") or f.name)


class StrictLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader refusing a key given twice in one mapping: PyYAML keeps the last
    silently, so a second ``mass:`` (or a second ``vehicle:`` section) would override the
    first without a word. YAML itself requires the keys of a mapping to be unique."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        first: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # ``<<: *base`` keys may be overridden, that is what they are for
            key = self.construct_object(key_node, deep=deep)
            try:
                line = first.get(key)
            except TypeError:
                continue  # an unhashable key: the base class refuses it
            if line is not None:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping",
                    node.start_mark,
                    f"duplicate key {key!r} (first given on line {line + 1})",
                    key_node.start_mark,
                )
            first[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def parse_yaml(text: str, source: str | Path) -> Any:
    """YAML text to plain data; ConfigError naming ``source`` and the line if it is not."""
    try:
        return yaml.load(text, Loader=StrictLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(source, where, f"not valid YAML: {problem}") from exc
    except RecursionError as exc:
        raise ConfigError(source, "", "not valid YAML: nested too deeply") from exc


def load_yaml_file(path: str | Path) -> Any:
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(p, "", f"cannot read: {exc.strerror or exc}") from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(p, "", f"not UTF-8 text (byte {exc.start})") from exc
    return parse_yaml(text, p)


def load(cls: type[T], path: str | Path, section: str | None = None) -> T:
    """Load ``path`` (or one top-level ``section`` of it) into dataclass ``cls``."""
    data = load_yaml_file(path)
    if section is not None:
        if not isinstance(data, dict) or section not in data:
            raise ConfigError(path, section, "section missing")
        data = data[section]
    return from_mapping(cls, data, file=path, path=section or "")


def from_mapping(cls: type[T], data: Any, *, file: str | Path, path: str = "") -> T:
    """Build dataclass ``cls`` from plain YAML data, validating every field."""
    return typing.cast(T, _convert(cls, data, str(file), path, {}))


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _convert(tp: Any, value: Any, file: str, path: str, meta: dict[str, Any]) -> Any:
    if tp is Any:  # plain YAML data another schema checks (a formation's scenario overrides)
        return value
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _convert_dataclass(tp, value, file, path)
    if origin is typing.Union or origin is types.UnionType:
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        others = [a for a in args if a is not type(None)]
        errors: list[ConfigError] = []
        for arg in others:
            try:
                return _convert(arg, value, file, path, meta)
            except ConfigError as exc:
                errors.append(exc)
        raise errors[0]
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            raise ConfigError(file, path, f"must be one of {list(choices)}, got {value!r}")
        return value
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise ConfigError(file, path, f"must be a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(
                _convert(args[0], v, file, f"{path}[{i}]", meta) for i, v in enumerate(value)
            )
        if len(value) != len(args):
            raise ConfigError(file, path, f"must have {len(args)} elements, got {len(value)}")
        return tuple(
            _convert(a, v, file, f"{path}[{i}]", meta)
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if origin is dict:
        key_t, val_t = get_args(tp)
        if not isinstance(value, dict):
            raise ConfigError(file, path, f"must be a mapping, got {type(value).__name__}")
        return {
            _convert(key_t, k, file, _join(path, str(k)), {}): _convert(
                val_t, v, file, _join(path, str(k)), meta
            )
            for k, v in value.items()
        }
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(file, path, f"must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(file, path, f"must be an integer, got {value!r}")
        _check_range(float(value), file, path, meta)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(file, path, f"must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise ConfigError(file, path, f"must be finite, got {value!r}")
        _check_range(x, file, path, meta)
        return x
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(file, path, f"must be a string, got {value!r}")
        return value
    raise TypeError(f"unsupported config type {tp!r} at {path}")  # a schema bug, not user input


def _check_range(x: float, file: str, path: str, meta: dict[str, Any]) -> None:
    for name, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        b = meta.get(name)
        if b is None:
            continue
        ok = {"gt": x > b, "ge": x >= b, "lt": x < b, "le": x <= b}[name]
        if not ok:
            raise ConfigError(file, path, f"must be {sym} {b:g}, got {x:g}")


def _convert_dataclass(cls: type[Any], value: Any, file: str, path: str) -> Any:
    if value is None:
        value = {}
    if not isinstance(value, dict):
        raise ConfigError(file, path, f"must be a mapping, got {type(value).__name__}")
    hints = get_type_hints(cls)
    fields = {yaml_key(f): f for f in dataclasses.fields(cls) if f.init}
    for key in value:
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise ConfigError(file, _join(path, str(key)), f"unknown key (known: {known})")
    kwargs: dict[str, Any] = {}
    for key, f in fields.items():
        sub = _join(path, key)
        if key in value:
            kwargs[f.name] = _convert(hints[f.name], value[key], file, sub, dict(f.metadata))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(file, sub, "required key missing")
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:
        # __post_init__ cross-field checks raise ValueError("key: message").
        msg = str(exc)
        key, sep, rest = msg.partition(": ")
        if sep and re.fullmatch(r"[A-Za-z_][\w.\[\]]*", key):
            raise ConfigError(file, _join(path, key), rest) from exc
        raise ConfigError(file, path, msg) from exc


def to_mapping(obj: Any) -> Any:
    """The inverse of ``from_mapping``: plain data with the YAML key spellings."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {yaml_key(f): to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_mapping(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_mapping(v) for k, v in obj.items()}
    return obj
