"""Scenario files: a YAML description of a train, its track and its sensors (docs/scenarios.md).

A file is a mapping; every key is optional and a missing one keeps the value of ``case``:

.. code-block:: yaml

    case: stiff-300              # a preset (rollnoise_core.CASE_NAMES) the rest modifies
    name: coach-200              # default: the file's stem
    speed_kmh: 200
    pad_stiffness_npm: 1.0e9
    roughness_offset_db: -10     # [dB] on the rail roughness (ISO 3095 limit by default)
    preload_n: 65000             # static wheel load [N]
    train: coach                 # a preset (train.PRESETS), or a list of wheelsets:
    #  - {offset_m: 0}
    #  - {offset_m: 2.5, preload_n: 70000}
    sensors:                     # fixed trackside sensors (sensors.TracksideSensor)
      - {name: mid, x_m: 30.3}
      - {name: wild, x_m: 40.6, shear_gauges_m: [40.45, 40.75]}
    measurements:                # channels through a sensor chain (sensors.Measurement)
      - {name: acc_mid, channel: trackside/mid/rail_acceleration, fs_hz: 10000,
         noise_density: 1.0e-3, full_scale: 500, bits: 16, seed: 1}
    defects:                     # deterministic defects (defects.py, docs/defects.md)
      - {type: wheel_flat, wheelset: 0, length_m: 0.04, angle_rad: 1.0}   # new flat, 40 mm
      - {type: wheel_flat, wheelset: 1, length_m: 0.1, depth_m: 0.5e-3, rounded: true}
      - {type: rail_joint, x_m: 35.0, depth_m: 2.0e-3, length_m: 1.0, step_m: 0, gap_m: 0.005}
      - {type: corrugation, x_start_m: 40, x_end_m: 60, wavelength_m: 0.05,
         amplitude_m: 2.0e-5, harmonics: [1.0, 0.3], taper_m: 0.5}
      - {type: out_of_round, wheelset: 0, order: 3, amplitude_m: 3.0e-5, phase_rad: 0}
    support_faults:              # faulted supports N at N d (supportfaults.py, docs/defects.md §6)
      - {type: voided_sleeper, support: 60, gap_m: 1.0e-3}
      - {type: missing_fastening, support: 75}
      - {type: stiffness_step, x_m: 90.0, factor: 3.0, length_m: 20}   # a stiff section

A bad key or value gets one line naming the file, the key and what is allowed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from . import options, scenario_track, validate, yamlio
from . import train as train_mod
from .defects import DEFECT_CLASSES
from .scenario import Scenario, from_parameters
from .sensors import Measurement, TracksideSensor
from .supportfaults import FAULT_CLASSES

#: the top-level keys: the options spec's scenario options (checked by it), and the file's own
TOP_KEYS = (
    *options.SCENARIO_KEYS,
    *("name", "train", "sensors", "measurements", "defects", "support_faults", "coupling_reach_m", "wheels"),
    *("track", "wheel", "wheel_roughness"),
)
WHEELSET_KEYS = ("offset_m", "preload_n", "wheel")
SENSOR_KEYS = ("name", "x_m", "shear_gauges_m")
MEASUREMENT_KEYS = ("name", "channel", "fs_hz", "noise_density", "full_scale", "bits", "seed")


class ScenarioFileError(ValueError):
    """A scenario file that cannot be used (one line: file, key, what is allowed)."""


def _keys(where: str, data, allowed) -> dict:
    try:
        return scenario_track.mapping(where, data, allowed)
    except ValueError as e:
        raise ScenarioFileError(str(e)) from None


def _list(where: str, data) -> list:
    if not isinstance(data, list):
        raise ScenarioFileError(f"{where}: must be a list")
    return data


def load(path) -> Scenario:
    """The Scenario a file describes (module docstring)."""
    p = Path(path)
    return parse(read_mapping(p), str(p), default_name=p.stem, directory=p.parent)


def read_mapping(path) -> dict:
    """The raw mapping of a scenario file (not yet checked; {} for an empty file), with the
    one-line errors of :func:`load` for a file that cannot be read or is not YAML (read with
    the package's YAML 1.2 loader, yamlio.load_yaml: ``1e9`` is a number)."""
    return yamlio.load_yaml(path, "scenario file", ScenarioFileError)


def parse(data, source: str = "scenario", default_name: str = "custom", directory=".") -> Scenario:
    """The Scenario of an already loaded mapping (``source`` names it in errors; files it
    names, such as a wheel roughness CSV, are relative to ``directory``)."""
    top = _keys(source, data, TOP_KEYS)
    try:
        for key in options.SCENARIO_KEYS:  # the same one-line errors as every other surface
            options.check(key, top.get(key, options.OPTIONS[key].default))
        case = top.get("case", "stiff-300")
        s = from_parameters(
            case, top.get("speed_kmh"), top.get("pad_stiffness_npm"), top.get("roughness_offset_db")
        )
        changes = {"name": top.get("name", default_name)}
        if not isinstance(changes["name"], str):
            raise ScenarioFileError(f"{source}: name = {changes['name']!r}: must be a string")
        s = _track_and_wheel(top, source, s, Path(directory))
        if "preload_n" in top:
            changes["preload_n"] = top["preload_n"]
        for key in ("coupling_reach_m", "wheels"):  # engine settings (Scenario docstring)
            if key in top:
                changes[key] = top[key]
        if "train" in top:
            changes["train"] = _train(f"{source}: train", top["train"], top.get("preload_n"), s)
            if isinstance(top["train"], str):  # a preset's own load (freight) is the reference's too
                changes.setdefault("preload_n", changes["train"].wheelsets[0].preload_n)
        changes["sensors"] = tuple(
            TracksideSensor(**_sensor(f"{source}: sensors[{i}]", x))
            for i, x in enumerate(_list(f"{source}: sensors", top.get("sensors", [])))
        )
        changes["measurements"] = tuple(
            Measurement(**_keys(f"{source}: measurements[{i}]", x, MEASUREMENT_KEYS))
            for i, x in enumerate(_list(f"{source}: measurements", top.get("measurements", [])))
        )
        s = s.replace(**changes)
        for key, classes in (("defects", DEFECT_CLASSES), ("support_faults", FAULT_CLASSES)):
            if key in top:
                items = _list(f"{source}: {key}", top[key])
                s = s.replace(
                    **{key: tuple(_typed(f"{source}: {key}[{i}]", x, classes) for i, x in enumerate(items))}
                )
        return s
    except ScenarioFileError:
        raise
    except (ValueError, TypeError) as e:
        raise ScenarioFileError(f"{source}: {e}") from None


def _track_and_wheel(top: dict, source: str, s: Scenario, directory: Path) -> Scenario:
    """The scenario with the file's track, wheel and wheel roughness (scenario_track.py)."""
    changes = {}
    if "track" in top:
        if "pad_stiffness_npm" in top and isinstance(top["track"], dict) and "pad" in top["track"]:
            raise ScenarioFileError(f"{source}: pad_stiffness_npm and track.pad: give one of them")
        changes["track"] = scenario_track.track_from("track", top["track"], s.track)
        if "variability" in top["track"]:
            changes["support_variability"] = scenario_track.variability_from(
                "track.variability", top["track"]["variability"], changes["track"]
            )
    if "wheel" in top:
        changes["wheel"] = scenario_track.wheel_from("wheel", top["wheel"], s.wheel)
    if "wheel_roughness" in top:
        changes["wheel_roughness"] = scenario_track.wheel_roughness_from(
            "wheel_roughness", top["wheel_roughness"], directory
        )
    return s.replace(**changes) if changes else s


def _typed(where: str, x, classes: dict):
    """A defect or support fault: ``type`` (a key of ``classes``) and its fields."""
    if not isinstance(x, dict) or "type" not in x:
        raise ScenarioFileError(f"{where}: must be a mapping with a type ({', '.join(classes)})")
    cls = classes.get(x["type"])
    if cls is None:
        raise ScenarioFileError(f"{where}: type = {x['type']!r}: must be one of {', '.join(classes)}")
    d = dict(_keys(where, x, ("type",) + tuple(f.name for f in dataclasses.fields(cls))))
    del d["type"]
    if "harmonics" in d:
        d["harmonics"] = tuple(_list(f"{where}.harmonics", d["harmonics"]))
    try:
        return cls(**d)
    except ValueError as e:
        raise ScenarioFileError(f"{where}: {e}") from None


def _sensor(where: str, x) -> dict:
    d = dict(_keys(where, x, SENSOR_KEYS))
    for k in ("name", "x_m"):
        if k not in d:
            raise ScenarioFileError(f"{where}: key {k!r} missing")
    if d.get("shear_gauges_m") is not None:
        d["shear_gauges_m"] = tuple(_list(f"{where}.shear_gauges_m", d["shear_gauges_m"]))
    return d


def _train(where: str, value, preload_n: float | None, s: Scenario):
    if isinstance(value, str):
        validate.choice("train", value, train_mod.PRESETS)
        return s.with_train(value, preload_n).train
    preload_n = s.preload_n if preload_n is None else preload_n
    wheelsets = []
    for i, w in enumerate(_list(where, value)):
        d = _keys(f"{where}[{i}]", w, WHEELSET_KEYS)
        w = s.wheel
        if "wheel" in d:
            w = scenario_track.wheel_from(f"train[{i}].wheel", d["wheel"], s.wheel)
        wheelsets.append(train_mod.Wheelset(d.get("offset_m", 0.0), w, d.get("preload_n", preload_n)))
    return train_mod.Train(tuple(wheelsets), name="custom")
