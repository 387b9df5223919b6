"""The simulator's options, each declared once: name, type, unit, range, default and help.

Every surface is generated from :data:`OPTIONS` and checks a value with :meth:`Option.check`,
so a bad value gets the same one-line error wherever it is given (``speed_kmh = 600: must be
in (0, 540] km/h``):

* the ROS simulator node's parameters, with their descriptors (rollnoise_ros.params.Param.of);
* the command-line flags (:func:`add_arguments`: ``--speed-kmh`` ...);
* the scenario file's top-level keys (rollnoise_core.scenario_file) and the Scenario built from
  them (rollnoise_core.scenario.from_parameters);
* the sweep file's run options and swept keys (rollnoise_core.sweep).

A value of None means "not given": the case's or the file's value is kept. Units are SI, except
the speed in km/h, as train speeds are stated.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from . import validate
from .track import Pad


@dataclass(frozen=True)
class Option:
    """One option. ``type`` is float, int, str or bool; ``lo``/``hi`` bound numbers
    (``lo_open``: ``lo`` excluded); ``choices`` restricts strings (a tuple, or a callable giving
    one, for lists that live in a higher layer such as the case names)."""

    name: str
    type: type
    default: Any
    help: str
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: Sequence[str] | Callable[[], Sequence[str]] | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def allowed(self) -> tuple[str, ...] | None:
        c = self.choices() if callable(self.choices) else self.choices
        return tuple(c) if c is not None else None

    def describe(self) -> str:
        """The accepted values in words (help texts and descriptors)."""
        if self.allowed():
            return "one of " + ", ".join(self.allowed())
        if self.type in (int, float) and self.lo is not None and self.hi is not None:
            return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]" + (
                f" {self.unit}" if self.unit else ""
            )
        return ""

    def check(self, value, label: str | None = None):
        """``value`` as the option's type, or ValueError with one line naming ``label`` (default
        the option's name), the value and the accepted range."""
        name = label or self.name
        if self.type is float:
            if self.lo is None:
                return validate.finite(name, value, self.unit)
            return validate.in_range(name, value, self.lo, self.hi, self.unit, lo_open=self.lo_open)
        if self.type is int:
            return validate.integer(name, value, int(self.lo), None if self.hi is None else int(self.hi))
        if self.type is bool:
            if not isinstance(value, bool):
                raise ValueError(f"{name} = {value!r}: must be true or false")
            return value
        if not isinstance(value, str):
            raise ValueError(f"{name} = {value!r}: must be a string")
        if self.allowed() is not None:
            return validate.choice(name, value, self.allowed())
        return value


def _cases():
    from .scenario import CASE_NAMES

    return CASE_NAMES


def _trains():
    from .train import PRESETS

    return tuple(PRESETS)


#: Every simulator option (module docstring), by name.
OPTIONS: dict[str, Option] = {
    o.name: o
    for o in (
        Option(
            "case",
            str,
            "stiff-300",
            "paper case <soft|stiff>-<km/h> the scenario is based on",
            choices=_cases,
        ),
        Option("speed_kmh", float, None, "train speed", "km/h", 0.0, 540.0, lo_open=True),
        Option(
            "pad_stiffness_npm",
            float,
            None,
            "rail pad stiffness",
            "N/m",
            *Pad.stiffness_range_npm,
        ),
        Option(
            "roughness_offset_db",
            float,
            None,
            "rail roughness relative to the ISO 3095 limit",
            "dB",
            -60.0,
            40.0,
        ),
        Option("preload_n", float, None, "static wheel load", "N", 1e3, 5e5),
        Option("train", str, "wheelset", "the wheelsets on the rail: a train preset", choices=_trains),
        Option("seed", int, 0, "seed of the random roughness realisation", "", 0, 2**63 - 1),
        Option("fs_hz", float, 25600.0, "sampling rate", "Hz", 4000.0, 409600.0),
        Option(
            "f_max_hz", float, 5000.0, "top of the band the outputs must be valid in", "Hz", 100.0, 100000.0
        ),
        Option(
            "ramp_s",
            float,
            0.5,
            "start-up ramp of roughness and preloads (wheels: seen: at most 0.2 s)",
            "s",
            0.0,
            60.0,
        ),
        Option("threads", int, 1, "threads the trackside sensors run on", "", 1, 64),
        Option("chunk_size", int, 1024, "samples per chunk", "samples", 16, 65536),
        Option("duration_s", float, 10.0, "simulated time to stream; 0 = until stopped", "s", 0.0, 1e7),
    )
}


#: the options a scenario file gives at its top level (rollnoise_core.scenario_file), and which a
#: sweep may vary (its parameters reach them through the scenario)
SCENARIO_KEYS = ("case", "speed_kmh", "pad_stiffness_npm", "roughness_offset_db", "preload_n")


def check(name: str, value, label: str | None = None):
    """:meth:`Option.check` of the option ``name``; None (not given) passes as None for the
    options whose default is None (keep the case's value), and is refused for the others."""
    o = OPTIONS[name]
    return None if value is None and o.default is None else o.check(value, label)


def add_arguments(
    parser: argparse.ArgumentParser, names: Sequence[str], aliases: dict | None = None, **defaults
) -> None:
    """Add the options ``names`` as flags (``--speed-kmh``; ``dest`` the option's name) with
    their help, unit and range; ``aliases`` gives older spellings of a flag (``{"fs_hz":
    ["--fs"]}``), ``defaults`` overrides an option's default for this command. The values are
    checked by :func:`check` when the command uses them (one line, exit 2)."""
    for name in names:
        o = OPTIONS[name]
        default = defaults.get(name, o.default)
        rng = o.describe()
        unit = f" [{o.unit}]" if o.unit and not rng.endswith(o.unit) else ""
        text = (
            f"{o.help}{unit}"
            + (f"; {rng}" if rng else "")
            + (f" (default {default})" if default is not None else "")
        )
        kind = None if o.type is bool else o.type
        flags = [o.flag, *(aliases or {}).get(name, ())]
        parser.add_argument(*flags, dest=name, type=kind, default=default, help=text)
