"""Typed configs as declared ROS parameters.

A node declares every leaf of its config dataclass as a ROS parameter (dotted names, e.g.
``structures.vas.stiffness``), with the leaf's doc, unit and range in the descriptor (a
FloatingPointRange or IntegerRange where the leaf is a bounded number), read-only unless the node
applies changes while it runs, and its default as the value; a params file (``--ros-args --params-file config/biobiped1.yaml``) or
parameter overrides set them. The values are then built into the frozen config with the same
validation as everywhere else, so a bad value stops start-up with the key, the value and the valid
range in the message.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from biobiped_model import params


def _leaves(cls: type, prefix: str = ""):
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        key = f"{prefix}{field.name}"
        if dataclasses.is_dataclass(hint):
            yield from _leaves(hint, key + ".")
        else:
            yield key, hint, field.metadata


def descriptor_of(hint: Any, meta: Mapping[str, Any], read_only: bool) -> ParameterDescriptor:
    """The ROS descriptor of a config leaf: its doc and unit, its range as a FloatingPointRange or
    IntegerRange (scalars; the range of a list is per element and stated in the constraints text),
    choices and lengths in the constraints text, and whether it may change while the node runs."""
    description = " ".join(x for x in (meta.get("doc", ""), f"[{meta['unit']}]" if meta.get("unit") else "") if x)
    descriptor = ParameterDescriptor(description=description, additional_constraints=params.describe_range(meta),
                                     dynamic_typing=True, read_only=read_only)
    low, high = meta.get("low"), meta.get("high")
    if low is not None or high is not None:
        if hint is float:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if low is None else float(low), to_value=math.inf if high is None else float(high),
                step=0.0)]
        elif hint is int:
            descriptor.integer_range = [IntegerRange(
                from_value=-(2**63) if low is None else int(low), to_value=2**63 - 1 if high is None else int(high),
                step=1)]
    return descriptor


def declare_config(node: Node, cls: type, defaults: Any | None = None, prefix: str = "",
                   dynamic: Iterable[str] = ()) -> Any:
    """Declares ``cls``'s leaves on ``node`` and builds the config from their values.

    Every parameter carries its doc, unit and range (:func:`descriptor_of`) and is read-only,
    except the keys in ``dynamic`` (the node applies those while it runs: :func:`on_change`);
    ``ros2 param set`` on a read-only one is refused with rclpy's reason ("Trying to set a
    read-only parameter"). The values are validated here with the config's own messages first.

    Args:
        node: The node that owns the parameters.
        cls: The config dataclass.
        defaults: An instance whose values are the declared defaults (default: ``cls()``).
        prefix: Parameter name prefix, e.g. ``"sim."`` for ``sim.mode``.
        dynamic: Keys of ``cls`` (without the prefix) that may change at run time.

    Raises:
        ConfigError: a value has the wrong type or is out of range.
    """
    defaults = cls() if defaults is None else defaults
    flat_defaults = params.flatten(defaults)
    dynamic = set(dynamic)
    leaves = list(_leaves(cls))
    unknown = dynamic - {key for key, _, _ in leaves}
    if unknown:
        raise ValueError(f"declare_config: no such keys to make dynamic: {sorted(unknown)}")
    values, fresh = {}, []
    for key, _, meta in leaves:
        name = prefix + key
        if node.has_parameter(name):      # declared before (a lifecycle node configured again)
            value = node.get_parameter(name).value
        else:
            # Declared without its range first: a value out of range gets the config's message
            # below (key, value, valid range), not rclpy's exception.
            plain = ParameterDescriptor(description=meta.get("doc", ""), dynamic_typing=True)
            value = node.declare_parameter(name, flat_defaults[key], plain).value
            fresh.append(key)
        values[key] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value
    where = f"node {node.get_name()!r} parameter " + prefix.rstrip(".")
    config = params.build(cls, params.unflatten(values), where.rstrip() + (":" if not prefix else ""))
    hints = {key: (hint, meta) for key, hint, meta in leaves}
    for key in fresh:
        node.set_descriptor(prefix + key, descriptor_of(*hints[key], read_only=key not in dynamic))
    return config


def on_change(node: Node, cls: type, prefix: str, apply: Mapping[str, Callable[[Any], None]]) -> None:
    """Lets ``ros2 param set`` change the dynamic keys ``apply`` names (declared with
    ``declare_config(..., dynamic=...)``): a new value is validated like the config file's (refused
    with the key, the value and the valid range otherwise) and handed to its function."""

    def callback(parameters) -> SetParametersResult:
        changes = []
        for parameter in parameters:
            key = parameter.name[len(prefix):] if parameter.name.startswith(prefix) else None
            if key not in apply:
                continue
            try:
                changes.append((key, params.check_leaf(cls, key, parameter.value, parameter.name)))
            except params.ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
        for key, value in changes:
            apply[key](value)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
