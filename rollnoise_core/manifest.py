"""The features of a sweep's runs and its Parquet manifest (docs/sweeps.md, "Manifest").

* :class:`BandLevels`: 1/3-octave band levels (spectra.py references) of a run's channels
  after the start-up ramp, from running Welch PSDs, chunk by chunk (bounded memory);
* :func:`run_digest`: SHA-256 content hash of a run's output (its directory without the run
  record; for a bag the same as :func:`bag_digest`);
* :func:`ground_truth` and :func:`detections`: the hook that fills the event columns (empty
  lists until a scenario has defects and a detector is wired in);
* :func:`write_manifest`: one row per run, written atomically with pyarrow.

Level columns are named ``level_db/<channel>/<nominal band Hz>``, e.g.
``level_db/wheelset_0/rail_acceleration/1000``, in dB re the reference of the channel's
quantity (force 1 N, displacement 1e-12 m, velocity 1e-9 m/s, acceleration 1e-6 m/s^2,
roughness 1e-6 m); a band the run cannot resolve (too narrow for its PSD resolution, above
0.4 of the channel's rate or above ``f_max_hz``) is null.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from . import fileio, spectra
from .chunk import Chunk
from .sweep import RunOptions, RunSpec, Sweep

#: Fields of one event (a ground-truth defect passage or a detection), all nullable:
#: kind (e.g. "wheel_flat"), channel it refers to, sample_index on that channel's scale,
#: time_s and position_m (track position) of the event, wheelset index, value (a size or
#: amplitude in the kind's SI unit), score (a detector's confidence), details_json.
EVENT_FIELDS = (
    ("kind", "string"),
    ("channel", "string"),
    ("sample_index", "int64"),
    ("time_s", "float64"),
    ("position_m", "float64"),
    ("wheelset", "int32"),
    ("value", "float64"),
    ("score", "float64"),
    ("details_json", "string"),
)
RECORD_FILE = "rollnoise-run.json"  # a run's outputs, inside its run directory (not hashed)
#: The run writers' kinds (runwriter.py) whose columns every manifest has: ``<kind>`` (the
#: output's path relative to the sweep directory), ``<kind>_sha256`` and ``<kind>_bytes``.
OUTPUT_KINDS = ("bag", "npz")
STATUSES = ("ok", "failed", "pending")
_QUANTITY_OF_UNIT = {"N": "force", "m": "displacement", "m/s": "velocity", "m/s^2": "acceleration"}
_MIN_BINS = 3  # PSD bins a band must span to get a level


class BandLevels:
    """1/3-octave levels of every channel ``options.wants_levels`` selects, from the samples
    after the start-up ramp (index >= ramp_s * rate on each channel's own scale).

    The PSD is a block-averaged Welch estimate (spectra.RunningWelch, Hann, 50 % overlap)
    with ``nperseg`` the power of two that resolves the lowest band with 4 bins per band
    width (1/3-octave band width = 0.2303 x centre), limited to 3/4 of the samples the run
    has after its ramp; bands spanning fewer than 3 bins are left out."""

    def __init__(self, options: RunOptions):
        self.o = options
        self.centres = spectra.third_octave_centres(*options.bands_hz)
        self.labels = [f"{x:g}" for x in spectra.nominal(self.centres)]
        self._ch: dict[str, tuple] = {}  # channel -> (RunningWelch, quantity, first index used)

    def _open(self, channel: str, unit: str, fs: float):
        quantity = "roughness" if channel.endswith("/roughness") else _QUANTITY_OF_UNIT.get(unit)
        if quantity is None:
            return None
        start = int(np.ceil(self.o.ramp_s * fs))
        n_avail = int(self.o.duration_s * fs) - start
        width = self.centres[0] * (spectra.HALF_BAND - 1 / spectra.HALF_BAND)
        want = 1 << int(np.ceil(np.log2(4 * fs / width)))
        have = 1 << int(np.floor(np.log2(max(1, 0.75 * n_avail))))
        nperseg = min(want, have)
        if nperseg < 16:
            return None
        return (spectra.RunningWelch(fs, nperseg), quantity, start)

    def push(self, channels, chunk: Chunk):
        """Add a chunk whose rows are the named ``channels`` (full names, e.g.
        ``wheelset_0/rail_acceleration``, ``trackside/mid/rail_acceleration``)."""
        for row, (name, unit) in enumerate(zip(channels, chunk.units, strict=True)):
            if name not in self._ch:
                self._ch[name] = self._open(name, unit, chunk.fs_hz) if self.o.wants_levels(name) else None
            entry = self._ch[name]
            if entry is None:
                continue
            welch, _, start = entry
            skip = max(0, start - chunk.first_sample_index)
            if skip < chunk.n_samples:
                welch.push(chunk.first_sample_index + skip, chunk.data[row, skip:])

    def levels(self) -> dict[str, float]:
        """``{level_db/<channel>/<band>: dB}`` of every resolved band of every channel."""
        out = {}
        top = self.o.f_max_hz
        for name, entry in self._ch.items():
            if entry is None or entry[0].psd() is None:
                continue
            welch, quantity, _ = entry
            df = welch.fs_hz / welch.nperseg
            lo, hi = spectra.band_edges(self.centres)
            ok = (hi - lo >= _MIN_BINS * df) & (self.centres <= min(top, 0.4 * welch.fs_hz))
            if not ok.any():
                continue
            lv = spectra.band_levels(welch.freqs, welch.psd(), self.centres[ok], quantity)
            for label, value in zip(np.array(self.labels)[ok], lv, strict=True):
                out[f"level_db/{name}/{label}"] = float(value) if np.isfinite(value) else None
        return out


def ground_truth(events) -> list[dict]:
    """Ground-truth events of a run (``Span.events``, defects.GroundTruthEvent) as
    dicts of :data:`EVENT_FIELDS`: ``kind`` the event type, ``position_m`` the wheelset's track
    position, ``value``/``score`` NaN, ``details_json`` the defect's index and parameters."""
    return [
        {
            "kind": e.type,
            "channel": "",
            "sample_index": int(e.sample_index),
            "time_s": float(e.stamp_s),
            "position_m": float(e.x_m),
            "wheelset": int(e.wheelset),
            "value": math.nan,
            "score": math.nan,
            "details_json": json.dumps({"defect": e.defect, **e.parameters}, sort_keys=True),
        }
        for e in events
    ]


def detections(found) -> list[dict]:
    """The reference detector's detections of a run (monitoring.Detection) as dicts of
    :data:`EVENT_FIELDS`: ``value`` the severity (equivalent flat length or corrugation
    amplitude [m]), ``score`` the confidence, ``details_json`` the type-specific values."""
    out = []
    for d in found:
        rest = {
            k: v for k, v in d.to_dict().items() if k not in ("type", "sample_index", "stamp_s", "wheelset")
        }
        out.append(
            {
                "kind": d.type,
                "channel": str(d.channel),
                "sample_index": int(d.sample_index),
                "time_s": float(d.stamp_s),
                "position_m": math.nan,
                "wheelset": int(d.wheelset),
                "value": float(d.severity),
                "score": float(d.confidence),
                "details_json": json.dumps(
                    {
                        k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                        for k, v in rest.items()
                    },
                    sort_keys=True,
                ),
            }
        )
    return out


def bag_digest(bag_dir) -> tuple[str, int]:
    """``("sha256:<hex>", bytes)`` over the bag's metadata.yaml and its .mcap files (names
    and contents, in name order); other files (the run record) are not part of it."""
    d = Path(bag_dir)
    return _digest(sorted(p for p in d.iterdir() if p.name == "metadata.yaml" or p.suffix == ".mcap"))


def run_digest(run_dir) -> tuple[str, int]:
    """``("sha256:<hex>", bytes)`` over every file of a run directory but the run record (and
    hidden files), names and contents in name order: what a run writer wrote. For a bag
    directory it is :func:`bag_digest`."""
    d = Path(run_dir)
    return _digest(
        sorted(p for p in d.iterdir() if p.name != RECORD_FILE and not p.name.startswith(".") and p.is_file())
    )


def _digest(files) -> tuple[str, int]:
    h, total = hashlib.sha256(), 0
    for p in files:
        h.update(p.name.encode() + b"\0")
        with open(p, "rb") as fh:
            while block := fh.read(1 << 20):
                h.update(block)
                total += len(block)
    return "sha256:" + h.hexdigest(), total


def read_record(path) -> dict | None:
    """A run record (JSON) or None if it is missing or unreadable."""
    try:
        with open(path) as fh:
            rec = json.load(fh)
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def write_record(path, record: dict) -> Path:
    return fileio.write_json(path, record)


# ----------------------------------------------------------------------------- manifest


def base_row(spec: RunSpec, sweep: Sweep) -> dict:
    """The columns of a run known before it runs: identity, swept values, resolved scenario."""
    s, o = spec.scenario, sweep.options
    row = {"run_id": spec.run_id, "run_index": spec.index, "seed": spec.seed}
    row |= {f"param/{k}": v for k, v in spec.values}
    row |= {
        "case": str(spec.scenario_data.get("case", "stiff-300")),
        "speed_kmh": s.speed_kmh if s else None,
        "pad_stiffness_npm": s.track.pad.stiffness_npm if s else None,
        "roughness_offset_db": s.roughness_offset_db if s else None,
        "preload_n": s.preload_n if s else None,
        "train": (s.train.name if s.train is not None else "wheelset") if s else None,
        "n_wheelsets": len(s.wheelsets) if s else None,
        "fs_hz": o.fs_hz,
        "duration_s": o.duration_s,
        "scenario_json": json.dumps(s.to_dict(), sort_keys=True) if s else None,
    }
    return row


def _schema_fields(rows):
    import pyarrow as pa

    event = pa.struct([(n, getattr(pa, t)()) for n, t in EVENT_FIELDS])
    head = [
        ("run_id", pa.string()),
        ("run_index", pa.int64()),
        ("status", pa.string()),
        ("error", pa.string()),
        ("seed", pa.int64()),
    ]
    scenario = [
        ("case", pa.string()),
        ("speed_kmh", pa.float64()),
        ("pad_stiffness_npm", pa.float64()),
        ("roughness_offset_db", pa.float64()),
        ("preload_n", pa.float64()),
        ("train", pa.string()),
        ("n_wheelsets", pa.int32()),
        ("fs_hz", pa.float64()),
        ("duration_s", pa.float64()),
        ("scenario_json", pa.string()),
    ]
    kinds = list(OUTPUT_KINDS) + sorted({r["output"] for r in rows if r.get("output")} - set(OUTPUT_KINDS))
    outputs = [("output", pa.string())]
    for kind in kinds:
        outputs += [(kind, pa.string()), (f"{kind}_sha256", pa.string()), (f"{kind}_bytes", pa.int64())]
    outputs += [
        ("wall_time_s", pa.float64()),
        ("samples", pa.int64()),
        ("lost_contact_samples", pa.int64()),
        ("run_key", pa.string()),
    ]
    events = [("detections", pa.list_(event)), ("ground_truth", pa.list_(event))]
    return head, scenario, outputs, events


def _param_array(values):
    import pyarrow as pa

    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):  # mixed types: as text
        return pa.array([None if v is None else json.dumps(v) for v in values], pa.string())


def write_manifest(path, rows: list[dict], sweep: Sweep) -> Path:
    """Write the manifest of ``rows`` (dicts of column -> value; base_row plus the outputs)
    atomically (temporary file, then rename). Column order: identity, ``param/<key>``, the
    resolved scenario, outputs, the level columns (by channel, then band), detections,
    ground truth. The schema metadata ``rollnoise.sweep`` holds the sweep (JSON)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    head, scenario, outputs, events = _schema_fields(rows)

    def typed(fields):
        return [(name, pa.array([r.get(name) for r in rows], typ)) for name, typ in fields]

    params = [
        (f"param/{p.key}", _param_array([r.get(f"param/{p.key}") for r in rows])) for p in sweep.parameters
    ]
    level_names = list(dict.fromkeys(k for r in rows for k in r.get("levels", {})))
    level_names.sort(key=lambda k: (k.rsplit("/", 1)[0], float(k.rsplit("/", 1)[1])))
    levels = [(k, pa.array([r.get("levels", {}).get(k) for r in rows], pa.float64())) for k in level_names]
    lists = [(name, pa.array([r.get(name) or [] for r in rows], typ)) for name, typ in events]
    columns = typed(head) + params + typed(scenario) + typed(outputs) + levels + lists
    meta = {"rollnoise.sweep": json.dumps(sweep.document, default=str, sort_keys=True)}
    table = pa.Table.from_arrays(
        [c for _, c in columns], names=[n for n, _ in columns]
    ).replace_schema_metadata(meta)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
