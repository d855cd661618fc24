"""Node parameters as typed data: name, default, description, range, read-only.

Every node of the stack lists its parameters as :class:`Param` specs. The same list gives
the ``ParameterDescriptor`` each parameter is declared with (so ``ros2 param describe``
explains it and the parameter service rejects out-of-range values), the ``--help`` text of
the node's executable, and a first validation (type, finiteness, range) that a node's
``on_set_parameters`` callback runs before its own checks. No rclpy here: the rclpy side is
:mod:`articulated_common.ros_node`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Param", "ParamError", "check_value", "defaults", "usage_text"]

#: Types a parameter can have, by the names ``ros2 param describe`` prints.
TYPES = (
    "bool",
    "integer",
    "double",
    "string",
    "bool_array",
    "integer_array",
    "double_array",
    "string_array",
)


class ParamError(ValueError):
    """A parameter value that its spec does not allow."""


def _type_of(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple) and value:
        return _type_of(value[0]) + "_array"
    raise ParamError(f"cannot infer a parameter type from {value!r}; give type= explicitly")


@dataclass(frozen=True)
class Param:
    """One node parameter.

    ``range``: inclusive ``(low, high)`` for an integer or double (``None``: unbounded);
    ``choices``: the allowed values of a string; ``type``: needed only where the default does
    not tell (an empty list). A ``read_only`` parameter is set at start (``--ros-args -p`` or
    ``--params-file``) and never after.
    """

    name: str
    default: Any
    description: str
    type: str = ""
    range: tuple[float, float] | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not self.type:
            object.__setattr__(self, "type", _type_of(self.default))
        if self.type not in TYPES:
            raise ParamError(f"{self.name}: unknown type {self.type!r}")
        if self.range is not None and self.type.removesuffix("_array") not in ("integer", "double"):
            raise ParamError(f"{self.name}: a range needs an integer or double parameter")
        check_value(self, self.default)

    @property
    def constraints(self) -> str:
        """The constraint text ``ros2 param describe`` shows (``additional_constraints``)."""
        parts = []
        if self.type == "double":
            parts.append("finite")
        if self.range is not None:
            parts.append(f"in [{self.range[0]}, {self.range[1]}]")
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        return "; ".join(parts)


def check_value(param: Param, value: Any) -> Any:
    """``value`` converted to the parameter's type, or :class:`ParamError` saying why not.

    Doubles must be finite (a NaN or inf set-point, frequency or timeout is never meant) and
    an integer is accepted for a double (YAML writes ``1`` for ``1.0``).
    """
    t = param.type
    base = t.removesuffix("_array")
    items = value if t.endswith("_array") else [value]
    if t.endswith("_array") and not isinstance(value, list | tuple):
        raise ParamError(f"{param.name} must be a list ({t}), got {value!r}")
    out = []
    for v in items:
        if base == "bool":
            ok = isinstance(v, bool)
        elif base == "integer":
            ok = isinstance(v, int) and not isinstance(v, bool)
        elif base == "double":
            ok = isinstance(v, int | float) and not isinstance(v, bool)
            if ok:
                v = float(v)
                if not math.isfinite(v):
                    raise ParamError(f"{param.name} must be finite, got {v!r}")
        else:
            ok = isinstance(v, str)
        if not ok:
            raise ParamError(f"{param.name} must be of type {t}, got {v!r}")
        if param.range is not None and not (param.range[0] <= v <= param.range[1]):
            raise ParamError(
                f"{param.name} must be in [{param.range[0]}, {param.range[1]}], got {v!r}"
            )
        if param.choices and v not in param.choices:
            raise ParamError(f"{param.name} must be one of {', '.join(param.choices)}, got {v!r}")
        out.append(v)
    return out if t.endswith("_array") else out[0]


def defaults(params: Iterable[Param]) -> dict[str, Any]:
    """``{name: default}`` of a spec list."""
    return {p.name: p.default for p in params}


def usage_text(
    executable: str,
    summary: str,
    params: Sequence[Param],
    topics: Sequence[tuple[str, str, str]] = (),
    services: Sequence[tuple[str, str, str]] = (),
) -> str:
    """The ``--help`` text: what the node does, its parameters, topics and services.

    ``topics`` and ``services``: ``(name, type, what)``, e.g.
    ``("/joint_states (pub)", "sensor_msgs/msg/JointState", "servo feedback")``.
    """
    lines = [
        f"usage: ros2 run <package> {executable} [--help] [--ros-args ...]",
        "",
        summary.strip(),
        "",
        "Parameters (set with --ros-args -p name:=value or --params-file FILE):",
    ]
    width = max((len(p.name) for p in params), default=0)
    for p in params:
        note = [p.type, f"default {p.default!r}"]
        if p.constraints:
            note.append(p.constraints)
        if p.read_only:
            note.append("read-only")
        lines.append(f"  {p.name:<{width}}  {p.description} [{'; '.join(note)}]")
    for title, rows in (("Topics", topics), ("Services", services)):
        if rows:
            lines += ["", f"{title}:"]
            w = max(len(r[0]) for r in rows)
            lines += [f"  {name:<{w}}  {kind}: {what}" for name, kind, what in rows]
    lines += [
        "",
        "Standard ROS 2 arguments follow --ros-args (remapping, -p, --params-file, --log-level,",
        "QoS overrides as qos_overrides./topic.publisher.reliability etc. where listed).",
    ]
    return "\n".join(lines) + "\n"
