"""The ``track:``, ``wheel:`` and ``wheel_roughness:`` sections of a scenario file
(scenario_file.py, docs/scenarios.md §2).

.. code-block:: yaml

    track:
      form: ballasted              # or slab (the fastenings on a rigid slab)
      rail: 54E1                   # a section (track.RAIL_SECTIONS), or a mapping:
      #   {section: 60E1, young_pa: 2.1e11, loss_factor: 0.02}   (a section and what differs)
      pad: {static_stiffness_npm: 1.2e8, dynamic_stiffness_npm: 2.0e8, test_frequency_hz: 20,
            loss_factor: 0.25}     # as a datasheet gives it; or {stiffness_npm: 1.0e8} (the band's)
      sleeper_mass_kg: 150         # per rail seat (half a sleeper)
      spacing_m: 0.6
      ballast: {stiffness_npm: 6.0e7, loss_factor: 1.0}   # static stiffness per rail seat
      damping: causal              # hysteretic | viscous | causal
      variability: {first_support: 40, n_supports: 40, cov_pad: 0.25, cov_ballast: 0.3,
                    cov_sleeper_mass: 0.05, correlation_length_m: 2.0, seed: 3}   # variability.py
    wheel: {radius_m: 0.42, unsprung_mass_kg: 550, modes: estimated-920}
    wheel_roughness: tread-braked-cast-iron   # a preset (roughness.WHEEL_ROUGHNESS), or
    #   {preset: disc-braked, offset_db: 3}, or {csv: levels.csv, offset_db: 0}

Every value is checked here, each with a one-line ValueError naming the key and what is
allowed (scenario_file adds the file); the track and the wheel then check their ranges as any
Track and Wheel do. YAML reads ``60E1`` as the number 600: that reading of a section's name
is taken as the name.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from . import roughness, track, validate, wheel
from .variability import SupportVariability

TRACK_KEYS = ("form", "rail", "pad", "sleeper_mass_kg", "spacing_m", "ballast", "damping", "variability")
VARIABILITY_KEYS = tuple(
    f.name for f in dataclasses.fields(SupportVariability) if f.init and f.name != "spacing_m"
)
RAIL_KEYS = (
    "section",
    *(f.name for f in dataclasses.fields(track.Rail) if f.name not in ("name", "f_ref_hz")),
)
PAD_KEYS = (
    "stiffness_npm",
    "static_stiffness_npm",
    "dynamic_stiffness_npm",
    "test_frequency_hz",
    "loss_factor",
)
BALLAST_KEYS = ("stiffness_npm", "loss_factor")
WHEEL_KEYS = ("radius_m", "unsprung_mass_kg", "modes")
MODE_KEYS = tuple(f.name for f in dataclasses.fields(wheel.WheelMode))
WHEEL_MODE_SETS = {"estimated-920": wheel.estimated_modes, "rigid": tuple}
ROUGHNESS_KEYS = ("preset", "csv", "offset_db")


def mapping(where: str, data, allowed) -> dict:
    """``data`` if it is a mapping whose keys are all in ``allowed``, else a one-line ValueError."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: must be a mapping of {', '.join(allowed)}")
    for k in data:
        if k not in allowed:
            raise ValueError(f"{where}: key {k!r} not allowed (allowed: {', '.join(allowed)})")
    return data


def track_from(where: str, data, base: track.Track) -> track.Track:
    """The ``track:`` mapping applied to ``base`` (the case's track); its ``variability`` is
    :func:`variability_from`'s."""
    d = mapping(where, data, TRACK_KEYS)
    changes = {}
    if "form" in d:
        changes["form"] = validate.choice(f"{where}.form", d["form"], track.FORMS)
    if "rail" in d:
        changes["rail"] = _rail(f"{where}.rail", d["rail"], base.rail)
    if "pad" in d:
        changes["pad"] = _pad(f"{where}.pad", d["pad"], base.pad)
    if "sleeper_mass_kg" in d:
        changes["sleeper"] = track.Sleeper(d["sleeper_mass_kg"])
    if "spacing_m" in d:
        changes["spacing_m"] = d["spacing_m"]
    if "ballast" in d:
        b = mapping(f"{where}.ballast", d["ballast"], BALLAST_KEYS)
        changes["ballast"] = dataclasses.replace(base.ballast, **b)
    if "damping" in d:
        from .damping import MODELS, Damping

        changes["damping"] = Damping(validate.choice(f"{where}.damping", d["damping"], MODELS))
    return base.replace(**changes)


def variability_from(where: str, data, tr: track.Track) -> SupportVariability:
    """The ``track.variability`` mapping on the track ``tr`` (variability.py)."""
    d = mapping(where, data, VARIABILITY_KEYS)
    if "first_support" not in d:
        raise ValueError(f"{where}: key 'first_support' missing (the first varied support's index)")
    return SupportVariability(**d, spacing_m=tr.spacing_m)


#: a section name that YAML read as a number (60E1 = 600.0) -> the name
_SECTION_NUMBERS = {float(k): k for k in track.RAIL_SECTIONS}


def _rail(where: str, value, base: track.Rail) -> track.Rail:
    if isinstance(value, (int, float)) and not isinstance(value, bool) and float(value) in _SECTION_NUMBERS:
        value = _SECTION_NUMBERS[float(value)]
    if isinstance(value, str):
        return track.rail_section(value)
    if not isinstance(value, dict):
        names = ", ".join([*track.RAIL_SECTIONS, *track.RAIL_ALIASES])
        raise ValueError(
            f"{where} = {value!r}: must be a section ({names}) or a mapping of {', '.join(RAIL_KEYS)}"
        )
    d = dict(mapping(where, value, RAIL_KEYS))
    rail = _rail(f"{where}.section", d.pop("section"), base) if "section" in d else base
    return dataclasses.replace(rail, name=rail.name if not d else f"{rail.name} (modified)", **d)


def _pad(where: str, value, base: track.Pad) -> track.Pad:
    d = mapping(where, value, PAD_KEYS)
    one = "stiffness_npm" in d
    sheet = ("static_stiffness_npm" in d, "dynamic_stiffness_npm" in d)
    if one == any(sheet) or (any(sheet) and not all(sheet)):
        raise ValueError(
            f"{where}: give stiffness_npm (the stiffness in the pad's band), or static_stiffness_npm "
            "and dynamic_stiffness_npm (a datasheet's)"
        )
    loss = d.get("loss_factor", base.loss_factor)
    if one:
        if "test_frequency_hz" in d:
            raise ValueError(f"{where}: test_frequency_hz goes with static_ and dynamic_stiffness_npm")
        return track.Pad(d["stiffness_npm"], loss, base.f_ref_hz)
    return track.Pad(
        d["dynamic_stiffness_npm"],
        loss,
        base.f_ref_hz,
        static_stiffness_npm=d["static_stiffness_npm"],
        test_frequency_hz=d.get("test_frequency_hz", track.Pad.test_frequency_hz),
    )


def wheel_from(where: str, data, base: wheel.Wheel) -> wheel.Wheel:
    """A ``wheel:`` mapping (top level, or in a train's wheelset) applied to ``base``."""
    d = mapping(where, data, WHEEL_KEYS)
    changes = {}
    if "radius_m" in d:
        changes["radius_m"] = d["radius_m"]
    if "unsprung_mass_kg" in d:
        changes["mass_kg"] = d["unsprung_mass_kg"]
    if "modes" in d:
        changes["modes"] = _modes(f"{where}.modes", d["modes"])
    return base.replace(**changes)


def _modes(where: str, value) -> tuple:
    if isinstance(value, str):
        return WHEEL_MODE_SETS[validate.choice(where, value, tuple(WHEEL_MODE_SETS))]()
    if not isinstance(value, list):
        raise ValueError(f"{where}: must be one of {', '.join(WHEEL_MODE_SETS)} or a list of modes")
    return tuple(wheel.WheelMode(**mapping(f"{where}[{i}]", m, MODE_KEYS)) for i, m in enumerate(value))


def wheel_roughness_from(where: str, value, directory: Path) -> roughness.RoughnessSpectrum | None:
    """A ``wheel_roughness:`` value: a preset name, or a mapping with a preset or a CSV file of
    1/3-octave levels (``csv`` relative to the scenario file's directory) and an offset [dB]."""
    d = {"preset": value} if isinstance(value, str) else mapping(where, value, ROUGHNESS_KEYS)
    if ("preset" in d) == ("csv" in d):
        raise ValueError(f"{where}: give a preset ({', '.join(roughness.WHEEL_ROUGHNESS)}) or a csv file")
    offset = validate.in_range(f"{where}.offset_db", d.get("offset_db", 0.0), -60.0, 40.0, "dB")
    if "csv" in d:
        spec = roughness.read_levels_csv(directory / str(d["csv"]), f"{where}.csv")
    else:
        spec = roughness.wheel_roughness(
            validate.choice(f"{where}", d["preset"], tuple(roughness.WHEEL_ROUGHNESS))
        )
    return spec if spec is None or offset == 0 else spec.offset(offset)
