"""Node parameters as data: name, default, type, range, description (no ROS at import).

A node lists its parameters as :class:`Param` specs (``PARAMS`` of
:class:`rollnoise_ros.nodes.base.RollnoiseNode`, which declares them). Every parameter
gets a ``ParameterDescriptor`` (:meth:`Param.descriptor`: description, type, numeric
range, read-only flag), so ``ros2 param describe`` shows the accepted values. Bad
values raise :class:`ParamError` whose text names the parameter, the value and the
accepted range (:func:`check_value`); entry points print it as one line and exit with
code 2. Integers given for a float parameter (``-p rate:=2``) are accepted as floats.
:func:`format_params` is the ``--help`` text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from rollnoise_core import options

__all__ = ["Param", "ParamError", "check_value", "describe_range", "format_params"]

_TYPE_NAME = {bool: "bool", int: "integer", float: "double", str: "string", list: "string array"}


class ParamError(ValueError):
    """A parameter value outside its accepted range or of the wrong type."""


@dataclass(frozen=True)
class Param:
    """One node parameter.

    ``type`` is bool, int, float, str or list (a list of strings).
    ``lo``/``hi`` bound int/float values (inclusive). ``choices`` restricts
    strings. ``read_only`` parameters cannot be changed after start-up.
    """

    name: str
    default: Any
    description: str
    type: type = field(default=None)  # inferred from default if None
    lo: float | None = None
    hi: float | None = None
    choices: Sequence[str] | None = None
    read_only: bool = True
    unit: str = ""
    #: the rollnoise_core.options option this parameter is generated from (its check applies)
    option: str | None = None
    #: 0 stands for "not given" (the case's or the file's value) beside the option's range
    zero_keeps: bool = False

    @classmethod
    def of(cls, name: str, note: str = "", default=None, read_only: bool = True, zero_keeps: bool = False):
        """The parameter of the option ``name`` (rollnoise_core.options.OPTIONS): its type, range,
        unit and help, with ``note`` added to the help; ``default`` when the option has none
        (a ROS parameter needs a value), ``zero_keeps``: 0 means the case's value."""
        o = options.OPTIONS[name]
        value = o.default if default is None else default
        text = o.help[:1].upper() + o.help[1:] + (f"; {note}" if note else "")
        lo = 0.0 if zero_keeps else o.lo
        return cls(name, value, text, o.type, lo, o.hi, o.allowed(), read_only, o.unit, name, zero_keeps)

    def __post_init__(self):
        if self.type is None:
            object.__setattr__(self, "type", type(self.default))
        if self.type not in _TYPE_NAME:
            raise TypeError(f"unsupported parameter type {self.type!r} for {self.name}")

    def descriptor(self):
        """The rcl_interfaces ParameterDescriptor (needs rclpy's environment)."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

        ptype = {
            bool: ParameterType.PARAMETER_BOOL,
            int: ParameterType.PARAMETER_INTEGER,
            float: ParameterType.PARAMETER_DOUBLE,
            str: ParameterType.PARAMETER_STRING,
            list: ParameterType.PARAMETER_STRING_ARRAY,  # list == list[str] here
        }[self.type]
        text = self.description
        if self.unit:
            text += f" [{self.unit}]"
        rng = describe_range(self)
        if rng:
            text += f" (accepted: {rng})"
        d = ParameterDescriptor(
            name=self.name,
            type=ptype,
            description=text,
            read_only=self.read_only,
        )
        if self.type is float and (self.lo is not None or self.hi is not None):
            d.floating_point_range = [
                FloatingPointRange(
                    from_value=float(self.lo if self.lo is not None else -math.inf),
                    to_value=float(self.hi if self.hi is not None else math.inf),
                    step=0.0,
                )
            ]
        elif self.type is int and (self.lo is not None or self.hi is not None):
            d.integer_range = [
                IntegerRange(
                    from_value=int(self.lo if self.lo is not None else -(2**63)),
                    to_value=int(self.hi if self.hi is not None else 2**63 - 1),
                    step=0,
                )
            ]
        if self.choices:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        return d


def describe_range(p: Param) -> str:
    if p.choices:
        return "one of " + ", ".join(repr(c) for c in p.choices)
    if p.type in (int, float):
        if p.lo is not None and p.hi is not None:
            return f"{p.lo} .. {p.hi}"
        if p.lo is not None:
            return f">= {p.lo}"
        if p.hi is not None:
            return f"<= {p.hi}"
    return ""


def _fmt(v: Any) -> str:
    return repr(v) if isinstance(v, str) else str(v)


def check_value(p: Param, value: Any) -> Any:
    """Validate (and coerce int -> float) one value; raise ParamError with a one-line text: the
    option's own (rollnoise_core.options, the same on every surface) for a parameter generated
    from one."""
    t = p.type
    if t is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if p.option is not None and isinstance(value, t) and not (t in (int, float) and isinstance(value, bool)):
        if p.zero_keeps and value == 0:
            return value
        try:
            return options.OPTIONS[p.option].check(value)
        except ValueError as exc:
            raise ParamError(str(exc)) from None
    ok_type = isinstance(value, t) and not (t in (int, float) and isinstance(value, bool))
    if t is list:
        ok_type = isinstance(value, (list, tuple)) and all(isinstance(x, str) for x in value)
        if ok_type:
            value = list(value)
    if not ok_type:
        raise ParamError(
            f"parameter '{p.name}' = {_fmt(value)} has the wrong type; "
            f"expected {_TYPE_NAME[t]}" + (f" in {describe_range(p)}" if describe_range(p) else "")
        )
    bad = False
    if t in (int, float):
        if t is float and not math.isfinite(value) and (p.lo is not None or p.hi is not None):
            bad = True
        if p.lo is not None and value < p.lo:
            bad = True
        if p.hi is not None and value > p.hi:
            bad = True
    if p.choices and value not in p.choices:
        bad = True
    if bad:
        unit = f" [{p.unit}]" if p.unit else ""
        raise ParamError(
            f"parameter '{p.name}' = {_fmt(value)} is out of range; accepted: {describe_range(p)}{unit}"
        )
    return value


def format_params(prog: str, params: Sequence[Param]) -> str:
    """``--help`` of a node: usage and every parameter with default, range and unit."""
    lines = [f"usage: {prog} [--ros-args -p NAME:=VALUE ...]", "", "ROS parameters:"]
    for p in params:
        rng = describe_range(p)
        unit = f" [{p.unit}]" if p.unit else ""
        lines.append(f"  {p.name} (default {_fmt(p.default)}{', ' + rng if rng else ''}){unit}")
        lines.append(f"      {p.description}")
    return "\n".join(lines)
