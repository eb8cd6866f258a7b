"""Typed, validated configuration from ROS params files.

Every package of the stack keeps one frozen dataclass tree as its configuration. The leaves are
declared with :func:`param`, which records the unit, the valid range and a docstring; this module
turns a ROS params file (``node_name: {ros__parameters: {...}}``, ``/**`` for all nodes) plus
dotted ``KEY=VALUE`` overrides into such a tree, and rejects anything it does not know, naming the
file, the dotted key, the value and what would be valid.

No rclpy here: nodes flatten the same tree into declared ROS parameters (:func:`flatten`), tests
build it directly.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import pathlib
import typing
from collections.abc import Iterable, Mapping
from typing import Any

import yaml

from biobiped_model.errors import ModelError


class ConfigError(ModelError, ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


def param(
    default: Any = dataclasses.MISSING,
    *,
    unit: str = "",
    doc: str = "",
    low: float | None = None,
    high: float | None = None,
    choices: Iterable[Any] | None = None,
    length: int | None = None,
) -> Any:
    """Declares a configuration leaf.

    Args:
        default: Value when the file does not give one; without it the key is required.
        unit: SI unit of the value, e.g. "N/m" (degrees only in keys ending ``_deg``).
        doc: One line saying what it is.
        low: Smallest valid value (inclusive), per element for sequences.
        high: Largest valid value (inclusive), per element for sequences.
        choices: The valid values, for strings and enumerations.
        length: Required number of elements, for sequences.
    """
    meta = {"unit": unit, "doc": doc, "low": low, "high": high,
            "choices": tuple(choices) if choices is not None else None, "length": length}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=meta)
    if dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda: default, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def describe_range(meta: Mapping[str, Any]) -> str:
    parts = []
    if meta.get("choices") is not None:
        parts.append("one of " + ", ".join(repr(c) for c in meta["choices"]))
    if meta.get("low") is not None or meta.get("high") is not None:
        low = meta.get("low")
        high = meta.get("high")
        parts.append(f"in [{'-inf' if low is None else low}, {'inf' if high is None else high}]")
    if meta.get("length") is not None:
        parts.append(f"{meta['length']} elements")
    if meta.get("unit"):
        parts.append(meta["unit"])
    return " ".join(parts) if parts else "any value of its type"


def _check_number(value: Any, want: type, where: str, meta: Mapping[str, Any]) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a {want.__name__}, got {value!r} "
                          f"({type(value).__name__}); valid: {describe_range(meta)}")
    if want is int and not float(value).is_integer():
        raise ConfigError(f"{where}: expected an integer, got {value!r}; valid: {describe_range(meta)}")
    value = want(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: {value!r} is not finite; valid: {describe_range(meta)}")
    low, high = meta.get("low"), meta.get("high")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ConfigError(f"{where}: {value!r} is out of range; valid: {describe_range(meta)}")
    return value


def _convert(value: Any, hint: Any, where: str, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping of {hint.__name__} keys, got {value!r}")
        return build(hint, value, where)
    if origin is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}; valid: {describe_range(meta)}")
        if meta.get("length") is not None and len(value) != meta["length"]:
            raise ConfigError(f"{where}: expected {meta['length']} elements, got {len(value)}; "
                              f"valid: {describe_range(meta)}")
        (elem,) = {a for a in typing.get_args(hint) if a is not Ellipsis}
        return tuple(_convert(v, elem, f"{where}[{i}]", meta) for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if hint in (int, float):
        return _check_number(value, hint, where, meta)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}; valid: {describe_range(meta)}")
        if meta.get("choices") is not None and value not in meta["choices"]:
            raise ConfigError(f"{where}: {value!r} is not valid; valid: {describe_range(meta)}")
        return value
    raise TypeError(f"{where}: unsupported type hint {hint!r}")


def build(cls: type, values: Mapping[str, Any], where: str = "") -> Any:
    """Builds the dataclass ``cls`` from a nested mapping, validating every leaf.

    Args:
        cls: A dataclass whose fields are declared with :func:`param` or are dataclasses.
        values: Nested mapping of given values; missing keys take their defaults.
        where: Prefix naming the place (file and dotted key) in error messages.
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ConfigError(f"{where.rstrip(':') or 'config'}: unknown key {unknown[0]!r}; "
                          f"valid keys here: {', '.join(sorted(fields))}")
    kwargs = {}
    for name, field in fields.items():
        key = _join(where, name)
        if name in values:
            value = values[name]
            default = _default_of(field)
            if dataclasses.is_dataclass(hints[name]) and default is not None and isinstance(value, Mapping):
                # Partial groups fill in from the field's default instance.
                value = merge(unflatten(flatten(default)), value)
            kwargs[name] = _convert(value, hints[name], key, field.metadata)
        elif dataclasses.is_dataclass(hints[name]) and field.default is dataclasses.MISSING \
                and field.default_factory is dataclasses.MISSING:
            kwargs[name] = build(hints[name], {}, key)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{key}: required key is missing; valid: {describe_range(field.metadata)}")
    try:
        return cls(**kwargs)
    except ConfigError as err:
        raise ConfigError(f"{where.rstrip(':') or 'config'}: {err}") from None


def _default_of(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


def _join(prefix: str, name: str) -> str:
    if not prefix:
        return name
    return f"{prefix}.{name}" if not prefix.endswith(":") else f"{prefix} {name}"


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted-key view of a config tree, e.g. ``{"structures.vas.stiffness": 15500.0}``."""
    out: dict[str, Any] = {}
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        key = f"{prefix}{field.name}"
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, key + "."))
        else:
            out[key] = list(value) if isinstance(value, tuple) else value
    return out


def field_meta(cls: type, dotted_key: str) -> Mapping[str, Any]:
    """The :func:`param` metadata (unit, range, doc) of a dotted key of ``cls``."""
    *parents, leaf = dotted_key.split(".")
    for name in parents:
        cls = typing.get_type_hints(cls)[name]
    return {f.name: f for f in dataclasses.fields(cls)}[leaf].metadata


def leaf(cls: type, dotted_key: str) -> tuple[Any, Mapping[str, Any]]:
    """The type hint and :func:`param` metadata of a dotted key of ``cls``.

    Raises:
        ConfigError: no such key.
    """
    *parents, name = dotted_key.split(".")
    for parent in parents:
        hints = typing.get_type_hints(cls)
        if parent not in hints or not dataclasses.is_dataclass(hints[parent]):
            raise ConfigError(f"unknown key {dotted_key!r}")
        cls = hints[parent]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if name not in fields:
        raise ConfigError(f"unknown key {dotted_key!r}")
    return typing.get_type_hints(cls)[name], fields[name].metadata


def check_leaf(cls: type, dotted_key: str, value: Any, where: str = "") -> Any:
    """``value`` for the leaf ``dotted_key`` of ``cls``, validated and converted as :func:`build`
    would (a changed parameter of a running node is checked by this).

    Raises:
        ConfigError: naming the key, the value and what would be valid.
    """
    hint, meta = leaf(cls, dotted_key)
    return _convert(list(value) if isinstance(value, tuple) else value, hint, where or dotted_key, meta)


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`flatten`: dotted keys to a nested mapping."""
    nested: dict[str, Any] = {}
    for key, value in flat.items():
        node = nested
        *parents, leaf = key.split(".")
        for name in parents:
            child = node.setdefault(name, {})
            if not isinstance(child, dict):
                raise ConfigError(f"key {key!r}: {name!r} is a value, not a group")
            node = child
        node[leaf] = value
    return nested


def parse_override(text: str) -> tuple[str, Any]:
    """Parses ``--set``-style ``KEY=VALUE``; VALUE is read as YAML (``1.5``, ``true``, ``[1, 2]``)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"override {text!r}: expected KEY=VALUE, e.g. structures.vas.stiffness=12.0e3")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as err:
        raise ConfigError(f"override {text!r}: value is not valid YAML: {err}") from err
    if isinstance(value, str):
        # YAML 1.1 reads 12.0e3 (no exponent sign) as a string; a number was meant.
        with contextlib.suppress(ValueError):
            value = float(value)
    return key.strip(), value


def merge(base: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merges nested ``overrides`` into a copy of ``base``."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(dict(out[key]), value)
        else:
            out[key] = value
    return out


def override(obj: Any, overrides: Iterable[str], where: str = "override:") -> Any:
    """A copy of the config ``obj`` with ``KEY=VALUE`` overrides applied and validated."""
    flat = dict(parse_override(text) for text in overrides)
    return build(type(obj), merge(unflatten(flatten(obj)), unflatten(flat)), where)


def read_yaml(path: str | pathlib.Path, error: type[Exception] = ConfigError, what: str = "file") -> Any:
    """The YAML document in ``path``; a missing or unreadable file or bad YAML raises ``error``
    naming the file (``what`` names what was expected there: "no such config file")."""
    path = pathlib.Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as err:
        raise error(f"{path}: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise error(f"{path}: not valid YAML: {err}") from None


def read_section(path: str | pathlib.Path, section: str, keys: Iterable[str],
                 error: type[Exception] = ConfigError) -> dict[str, Any]:
    """The mapping under the top-level key ``section`` of a YAML file, whose keys must be among
    ``keys``; anything else raises ``error`` naming the file, the section and the key."""
    keys = tuple(keys)
    doc = read_yaml(path, error)
    spec = doc.get(section) if isinstance(doc, Mapping) else None
    if not isinstance(spec, Mapping):
        raise error(f"{path}: expected a mapping '{section}:' with {', '.join(keys)}")
    unknown = sorted(set(spec) - set(keys))
    if unknown:
        raise error(f"{path}: {section}: unknown key {unknown[0]!r}; valid: {', '.join(keys)}")
    return dict(spec)


def read_params_file(path: str | pathlib.Path, node: str = "/**") -> dict[str, Any]:
    """The ``ros__parameters`` of ``node`` in a ROS params file (``{}`` when it has none).

    Raises:
        ConfigError: the file is missing, is not YAML, or is not in params-file form.
    """
    path = pathlib.Path(path)
    doc = read_yaml(path, ConfigError, "config file")
    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{path}: expected a ROS params file (node_name: ros__parameters: ...)")
    section = doc.get(node, {})
    if not isinstance(section, Mapping) or (section and "ros__parameters" not in section):
        raise ConfigError(f"{path}: section {node!r} must hold a 'ros__parameters' mapping")
    params = section.get("ros__parameters", {}) if section else {}
    if not isinstance(params, Mapping):
        raise ConfigError(f"{path}: {node}.ros__parameters must be a mapping")
    return dict(params)


def load(cls: type, path: str | pathlib.Path | None, overrides: Iterable[str] = (),
         node: str = "/**", values: Mapping[str, Any] | None = None) -> Any:
    """Loads ``cls`` from a params file section, with dotted ``KEY=VALUE`` overrides on top.

    Args:
        cls: The config dataclass.
        path: ROS params file, or None for defaults only.
        overrides: ``KEY=VALUE`` strings applied after the file (``--set``).
        node: The section of the file to read (``/**`` for parameters shared by all nodes).
        values: Further nested values merged before the overrides.
    """
    where = f"{path}:" if path is not None else "config:"
    nested = read_params_file(path, node) if path is not None else {}
    if values:
        nested = merge(nested, values)
    flat_overrides = {}
    for text in overrides:
        key, value = parse_override(text)
        flat_overrides[key] = value
    nested = merge(nested, unflatten(flat_overrides))
    return build(cls, nested, where)
