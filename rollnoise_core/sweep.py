"""Sweep files: many runs of one scenario with some of its fields varied (docs/sweeps.md).

A sweep file is a YAML mapping:

.. code-block:: yaml

    name: speeds                 # default: the file's stem
    base: wheelset.yaml          # a scenario file (relative to this file) or an inline mapping
    sampling: grid               # grid | random | lhs (Latin hypercube, scipy.stats.qmc)
    runs: 20                     # random / lhs: number of points (a grid has the product)
    sample_seed: 0               # random / lhs: seed of the draws
    seeds: [0, 1]                # roughness seeds: every point runs with each ...
    # seeds: {start: 100, per_run: true}   # ... or run i gets the seed start + i
    duration_s: 2.0              # simulated seconds per run, start-up ramp included [s]
    fs_hz: 25600.0               # sample rate [Hz]
    ramp_s: 0.5                  # start-up ramp [s]; levels are taken after it
    f_max_hz: 5000.0             # top of the valid band [Hz]
    chunk_size: 1024             # samples per span (a bag message per channel)
    bands_hz: [50, 5000]         # nominal 1/3-octave bands of the level features [Hz]
    level_channels: ["wheelset_*/rail_acceleration", "trackside/*"]   # fnmatch patterns
    parameters:                  # key paths into the base scenario's mapping
      speed_kmh: {values: [200, 300]}                      # choices
      pad_stiffness_npm: {range: [1.0e8, 1.0e9], scale: log, steps: 3}  # grid: steps points
      roughness_offset_db: {normal: {mean: -10, std: 2}}   # random / lhs only
      sensors[0].x_m: {range: [30.0, 30.545]}

A key path is a scenario-file key (scenario_file.TOP_KEYS), then ``[i]`` list items and
``.name`` mapping keys, e.g. ``train[1].preload_n``. Every value a parameter can take at its
ends (each of ``values``, both ends of a ``range``) is put into the base scenario and checked
before any run starts: a bad sweep file gets one line naming the file, the key, the value
and the accepted range. A sampled point that the scenario refuses (a normal draw beyond a
field's range, a combination of values) becomes a run that failed with that line.
"""

from __future__ import annotations

import copy
import fnmatch
import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import options, scenario_file, validate, yamlio
from .scenario import Scenario

SAMPLINGS = ("grid", "random", "lhs")
TOP_KEYS = (
    "name",
    "base",
    "sampling",
    "runs",
    "sample_seed",
    "seeds",
    "duration_s",
    "fs_hz",
    "ramp_s",
    "f_max_hz",
    "chunk_size",
    "bands_hz",
    "level_channels",
    "parameters",
)
PARAM_KINDS = ("values", "range", "normal")
PARAM_KEYS = ("values", "range", "scale", "steps", "normal")
SCALES = ("linear", "log")
DEFAULT_LEVEL_CHANNELS = (
    "wheelset_*/contact_force",
    "wheelset_*/rail_acceleration",
    "wheelset_*/wheel_acceleration",
    "trackside/*",
    "measured/*",
)
MAX_RUNS = 10_000_000
#: Raised when what a run computes or writes changes: part of every run key, so that a
#: re-run does not take a run written by another version for done.
FORMAT_VERSION = 1
_PATH_RE = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*")
_TOKEN_RE = re.compile(r"\.?([A-Za-z_]\w*)|\[(\d+)\]")


class SweepFileError(ValueError):
    """A sweep file that cannot be used (one line: file, key, value, what is allowed)."""


@dataclass(frozen=True)
class RunOptions:
    """What every run of a sweep shares (module docstring; SI units)."""

    duration_s: float = 2.0
    fs_hz: float = 25600.0
    ramp_s: float = 0.5
    f_max_hz: float = 5000.0
    chunk_size: int = 1024
    bands_hz: tuple[float, float] = (50.0, 5000.0)
    level_channels: tuple[str, ...] = DEFAULT_LEVEL_CHANNELS

    @property
    def n_samples(self) -> int:
        return int(round(self.duration_s * self.fs_hz))

    @property
    def ramp_samples(self) -> int:
        return int(round(self.ramp_s * self.fs_hz))

    def wants_levels(self, channel: str) -> bool:
        return any(fnmatch.fnmatchcase(channel, p) for p in self.level_channels)


@dataclass(frozen=True)
class Parameter:
    """One swept key: ``kind`` values | range | normal and its numbers."""

    key: str
    kind: str
    values: tuple = ()
    low: float = 0.0
    high: float = 0.0
    scale: str = "linear"
    steps: int | None = None
    mean: float = 0.0
    std: float = 0.0

    def grid(self) -> list:
        if self.kind == "values":
            return list(self.values)
        space = np.geomspace if self.scale == "log" else np.linspace
        return [float(x) for x in space(self.low, self.high, self.steps)]

    def from_unit(self, u: float):
        """The value at the quantile ``u`` in [0, 1) (inverse CDF; Latin hypercube)."""
        if self.kind == "values":
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        if self.kind == "range":
            if self.scale == "log":
                return float(np.exp(np.log(self.low) + u * (np.log(self.high) - np.log(self.low))))
            return float(self.low + u * (self.high - self.low))
        from scipy.stats import norm

        return float(norm.ppf(u, loc=self.mean, scale=self.std))

    def draw(self, rng: np.random.Generator):
        """One seeded random value."""
        if self.kind == "values":
            return self.values[int(rng.integers(len(self.values)))]
        if self.kind == "range":
            return self.from_unit(float(rng.random()))
        return float(rng.normal(self.mean, self.std))


@dataclass(frozen=True)
class RunSpec:
    """One run: its index in the design, the swept values, the roughness seed, and the
    scenario (None with ``error``, the one line that refused it)."""

    index: int
    seed: int
    values: tuple  # ((key, value), ...) in the order of the parameters
    scenario: Scenario | None
    scenario_data: dict = field(compare=False)
    error: str | None = None

    @property
    def run_id(self) -> str:
        return f"run-{self.index:06d}"


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: name, source, sampling, parameters, options and every run."""

    name: str
    source: str
    sampling: str
    parameters: tuple[Parameter, ...]
    options: RunOptions
    runs: tuple[RunSpec, ...]
    document: dict = field(compare=False)  # the sweep file as read, base resolved


def run_key(spec: RunSpec, options: RunOptions) -> str:
    """SHA-256 (hex) of everything a run's output depends on: a run whose key matches is the
    same run (resumption)."""
    doc = {
        "format": FORMAT_VERSION,
        "scenario": spec.scenario.to_dict() if spec.scenario is not None else spec.scenario_data,
        "seed": spec.seed,
        "options": _options_dict(options),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def prepare_key(spec: RunSpec, options: RunOptions) -> str:
    """Key of what a run's simulator builds into the table cache (rail models and sensor
    tables): runs with equal keys share their tables. Leaves out what no table depends on
    (name, roughness, measurement chains, seed), so it may only group too little, never too
    much; the cache's own keys decide what is reused."""
    d = spec.scenario.to_dict()
    for k in ("name", "roughness_offset_db", "rail_roughness", "wheel_roughness", "measurements"):
        d.pop(k, None)
    doc = {"scenario": d, "fs_hz": options.fs_hz, "ramp_s": options.ramp_s, "f_max_hz": options.f_max_hz}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _options_dict(o: RunOptions) -> dict:
    return {
        "duration_s": o.duration_s,
        "fs_hz": o.fs_hz,
        "ramp_s": o.ramp_s,
        "f_max_hz": o.f_max_hz,
        "chunk_size": o.chunk_size,
        "bands_hz": list(o.bands_hz),
        "level_channels": list(o.level_channels),
    }


# ------------------------------------------------------------------------------- parsing


def load(path) -> Sweep:
    """Parse and check a sweep file and build every run (module docstring). Read with the
    YAML 1.2 loader of scenario files (yamlio.load_yaml: ``1e9`` is a number)."""
    p = Path(path)
    data = yamlio.load_yaml(p, "sweep file", SweepFileError)
    return parse(data, str(p), base_dir=p.parent, default_name=p.stem)


def parse(data, source: str = "sweep", base_dir=".", default_name: str = "sweep") -> Sweep:
    """The Sweep of an already loaded mapping; ``base_dir`` resolves a base given as a file."""
    if not isinstance(data, dict):
        raise SweepFileError(f"{source}: must be a mapping of {', '.join(TOP_KEYS)}")
    for k in data:
        if k not in TOP_KEYS:
            raise SweepFileError(f"{source}: key {k!r} not allowed (allowed: {', '.join(TOP_KEYS)})")
    try:
        return _parse(data, source, Path(base_dir), default_name)
    except SweepFileError:
        raise
    except (ValueError, TypeError) as e:
        raise SweepFileError(f"{source}: {e}") from None


def _parse(data: dict, source: str, base_dir: Path, default_name: str) -> Sweep:
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise SweepFileError(f"{source}: name = {name!r}: must be a non-empty string")
    base, base_name = _base(data.get("base", {}), source, base_dir)
    sampling = validate.choice("sampling", data.get("sampling", "grid"), SAMPLINGS)
    options = _options(data, source)
    params = _parameters(data.get("parameters", {}), sampling, source)
    _check_ends(base, params, source, base_dir)
    points = _points(data, sampling, params, source)
    seeds, per_run = _seeds(data.get("seeds", [0]), source)
    n = len(points) * (1 if per_run else len(seeds))
    validate.integer("number of runs", n, 1, MAX_RUNS)
    runs = []
    for i, (point, seed) in enumerate(
        ((pt, seeds[0] + k) for k, pt in enumerate(points))
        if per_run
        else ((pt, s) for pt in points for s in seeds)
    ):
        values = tuple((p.key, _plain(v)) for p, v in zip(params, point, strict=True))
        scenario_data = copy.deepcopy(base)
        for key, v in values:
            _set(scenario_data, key, v, source)
        scenario_data.setdefault("name", f"{base_name}-{i:06d}")
        where = f"{source}: run-{i:06d} (" + ", ".join(f"{k} = {v!r}" for k, v in values) + ")"
        try:
            s, err = scenario_file.parse(scenario_data, where, directory=base_dir), None
        except scenario_file.ScenarioFileError as e:
            s, err = None, str(e)
        runs.append(RunSpec(i, int(seed), values, s, scenario_data, err))
    doc = dict(data, base=base)
    return Sweep(name, source, sampling, params, options, tuple(runs), doc)


def _base(value, source: str, base_dir: Path) -> tuple[dict, str]:
    if isinstance(value, str):
        p = Path(value) if Path(value).is_absolute() else base_dir / value
        try:
            data = scenario_file.read_mapping(p)
        except scenario_file.ScenarioFileError as e:
            raise SweepFileError(f"{source}: base = {value!r}: {e}") from None
        if not isinstance(data, dict):
            raise SweepFileError(f"{source}: base = {value!r}: the scenario file must hold a mapping")
        return data, p.stem
    if not isinstance(value, dict):
        raise SweepFileError(f"{source}: base = {value!r}: must be a scenario file name or a mapping")
    return copy.deepcopy(value), "run"


def _options(data: dict, source: str) -> RunOptions:
    fs = options.check("fs_hz", data.get("fs_hz", 25600.0))
    f_max = options.check("f_max_hz", data.get("f_max_hz", 5000.0))
    if f_max > 0.4 * fs:
        raise SweepFileError(f"{source}: f_max_hz = {f_max:g}: must be <= 0.4 fs_hz = {0.4 * fs:g} Hz")
    ramp = options.check("ramp_s", data.get("ramp_s", 0.5))
    duration = options.check("duration_s", data.get("duration_s", 2.0))
    if duration <= ramp:
        raise SweepFileError(
            f"{source}: duration_s = {duration:g}: must be > ramp_s = {ramp:g} s (levels are taken after "
            "the start-up ramp)"
        )
    chunk = options.check("chunk_size", data.get("chunk_size", 1024))
    bands = data.get("bands_hz", [50.0, 5000.0])
    if not (isinstance(bands, list) and len(bands) == 2):
        raise SweepFileError(f"{source}: bands_hz = {bands!r}: must be [lowest, highest] nominal band [Hz]")
    lo = validate.in_range("bands_hz[0]", bands[0], 10.0, 20000.0, "Hz")
    hi = validate.in_range("bands_hz[1]", bands[1], lo, 40000.0, "Hz")
    channels = data.get("level_channels", list(DEFAULT_LEVEL_CHANNELS))
    if not (isinstance(channels, list) and all(isinstance(c, str) and c for c in channels)):
        raise SweepFileError(
            f"{source}: level_channels = {channels!r}: must be a list of channel name patterns, e.g. "
            "wheelset_*/rail_acceleration"
        )
    return RunOptions(duration, fs, ramp, f_max, chunk, (lo, hi), tuple(channels))


def _parameters(data, sampling: str, source: str) -> tuple[Parameter, ...]:
    if not isinstance(data, dict):
        raise SweepFileError(f"{source}: parameters: must be a mapping of key paths to values/range/normal")
    out = []
    for key, spec in data.items():
        where = f"{source}: parameters.{key}"
        if not isinstance(key, str) or not _PATH_RE.fullmatch(key):
            raise SweepFileError(f"{where}: not a key path (e.g. speed_kmh, sensors[0].x_m)")
        top = _tokens(key)[0]
        if top not in scenario_file.TOP_KEYS or top == "name":
            allowed = ", ".join(k for k in scenario_file.TOP_KEYS if k != "name")
            raise SweepFileError(f"{where}: {top!r} is not a scenario key (allowed: {allowed})")
        if not isinstance(spec, dict):
            raise SweepFileError(f"{where}: must be a mapping with one of {', '.join(PARAM_KINDS)}")
        for k in spec:
            if k not in PARAM_KEYS:
                raise SweepFileError(f"{where}: key {k!r} not allowed (allowed: {', '.join(PARAM_KEYS)})")
        kinds = [k for k in PARAM_KINDS if k in spec]
        if len(kinds) != 1:
            raise SweepFileError(f"{where}: must have exactly one of {', '.join(PARAM_KINDS)}")
        out.append(_parameter(key, kinds[0], spec, sampling, where))
    return tuple(out)


def _parameter(key: str, kind: str, spec: dict, sampling: str, where: str) -> Parameter:
    extra = [k for k in ("scale", "steps") if k in spec and kind != "range"]
    if extra:
        raise SweepFileError(f"{where}: {extra[0]!r} is only allowed with range")
    if kind == "values":
        vals = spec["values"]
        if not isinstance(vals, list) or not vals:
            raise SweepFileError(f"{where}.values = {vals!r}: must be a non-empty list")
        return Parameter(key, kind, values=tuple(_plain(v) for v in vals))
    if kind == "range":
        r = spec["range"]
        if not (isinstance(r, list) and len(r) == 2):
            raise SweepFileError(f"{where}.range = {r!r}: must be [low, high]")
        lo = validate.finite(f"parameters.{key}.range[0]", r[0])
        hi = validate.finite(f"parameters.{key}.range[1]", r[1])
        if hi <= lo:
            raise SweepFileError(f"{where}.range = {r!r}: high must be > low")
        scale = validate.choice(f"parameters.{key}.scale", spec.get("scale", "linear"), SCALES)
        if scale == "log" and lo <= 0:
            raise SweepFileError(f"{where}.range = {r!r}: a log scale needs low > 0")
        steps = None
        if sampling == "grid":
            if "steps" not in spec:
                raise SweepFileError(f"{where}: a range in a grid needs steps (the number of points, >= 2)")
            steps = validate.integer(f"parameters.{key}.steps", spec["steps"], 2, MAX_RUNS)
        elif "steps" in spec:
            raise SweepFileError(f"{where}: steps is only allowed with sampling grid")
        return Parameter(key, kind, low=lo, high=hi, scale=scale, steps=steps)
    if sampling == "grid":
        raise SweepFileError(f"{where}: normal is only allowed with sampling random or lhs")
    nd = spec["normal"]
    if not (isinstance(nd, dict) and set(nd) == {"mean", "std"}):
        raise SweepFileError(f"{where}.normal = {nd!r}: must be {{mean: ..., std: ...}}")
    mean = validate.finite(f"parameters.{key}.normal.mean", nd["mean"])
    std = validate.positive(f"parameters.{key}.normal.std", nd["std"])
    return Parameter(key, kind, mean=mean, std=std)


def _check_ends(base: dict, params, source: str, base_dir: Path):
    """Every value a parameter takes at its ends, alone in the base scenario, must be accepted."""
    try:
        scenario_file.parse(copy.deepcopy(base), f"{source}: base", directory=base_dir)
        for p in params:
            ends = list(p.values) if p.kind == "values" else [p.low, p.high] if p.kind == "range" else []
            for v in ends:
                d = copy.deepcopy(base)
                _set(d, p.key, _plain(v), source)
                scenario_file.parse(d, f"{source}: parameters.{p.key} = {_plain(v)!r}", directory=base_dir)
    except scenario_file.ScenarioFileError as e:
        raise SweepFileError(str(e)) from None


def _points(data: dict, sampling: str, params, source: str) -> list[tuple]:
    if sampling == "grid":
        if "runs" in data or "sample_seed" in data:
            k = "runs" if "runs" in data else "sample_seed"
            raise SweepFileError(f"{source}: {k}: only with sampling random or lhs (a grid runs every point)")
        axes = [p.grid() for p in params]
        n = int(np.prod([len(a) for a in axes])) if axes else 1
        validate.integer("number of grid points", n, 1, MAX_RUNS)
        return list(itertools.product(*axes))
    if "runs" not in data:
        raise SweepFileError(f"{source}: runs: required with sampling {sampling} (the number of points)")
    n = validate.integer("runs", data["runs"], 1, MAX_RUNS)
    seed = validate.integer("sample_seed", data.get("sample_seed", 0), 0, 2**63 - 1)
    if sampling == "random":  # run by run: the first n points stay when runs grows
        rng = np.random.default_rng(seed)
        return [tuple(p.draw(rng) for p in params) for _ in range(n)]
    if not params:
        return [()] * n
    from scipy.stats import qmc

    u = qmc.LatinHypercube(d=len(params), seed=seed).random(n)
    return [tuple(p.from_unit(float(x)) for p, x in zip(params, row, strict=True)) for row in u]


def _seeds(value, source: str) -> tuple[list[int], bool]:
    if isinstance(value, list):
        if not value:
            raise SweepFileError(f"{source}: seeds = []: must hold at least one seed")
        seeds = [validate.integer(f"seeds[{i}]", s, 0, 2**63 - 1) for i, s in enumerate(value)]
        if len(set(seeds)) != len(seeds):
            raise SweepFileError(f"{source}: seeds = {value!r}: a seed is given twice")
        return seeds, False
    if isinstance(value, dict) and set(value) <= {"start", "per_run"} and value.get("per_run") is True:
        return [validate.integer("seeds.start", value.get("start", 0), 0, 2**62)], True
    raise SweepFileError(
        f"{source}: seeds = {value!r}: must be a list of seeds or {{start: <seed>, per_run: true}}"
    )


def _tokens(key: str) -> list:
    return [name if name else int(idx) for name, idx in _TOKEN_RE.findall(key)]


def _set(data: dict, key: str, value, source: str):
    """Set the value at a key path in a scenario mapping (lists must hold the item)."""
    tokens = _tokens(key)
    node = data
    for i, t in enumerate(tokens[:-1]):
        nxt = tokens[i + 1]
        if isinstance(t, int):
            if not isinstance(node, list) or t >= len(node):
                where = key[: key.find(f"[{t}]") + len(f"[{t}]")]
                raise SweepFileError(f"{source}: parameters.{key}: the base scenario has no {where}")
            node = node[t]
        else:
            if not isinstance(node, dict):
                raise SweepFileError(f"{source}: parameters.{key}: {t!r} is not inside a mapping")
            if t not in node:
                if isinstance(nxt, int):
                    raise SweepFileError(f"{source}: parameters.{key}: the base scenario has no {t}")
                node[t] = {}
            node = node[t]
    last = tokens[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise SweepFileError(f"{source}: parameters.{key}: the base scenario has no item [{last}]")
    elif not isinstance(node, dict):
        raise SweepFileError(f"{source}: parameters.{key}: {last!r} is not inside a mapping")
    node[last] = value


def _plain(v):
    """A YAML/JSON-plain value (numpy scalars become Python numbers)."""
    if isinstance(v, np.generic):
        return v.item()
    return v
