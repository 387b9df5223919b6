"""Before/after check of a restructure: every output the user-facing commands produce, digested.

    python benchmarks/check_equivalence.py --save before.json     # on the old code
    python benchmarks/check_equivalence.py --compare before.json  # on the new code

Runs, each with short durations so that the whole check takes a few minutes:

* ``rollnoise simulate`` on every example scenario (the CLI drive loop): every array of the
  .npz (wheelset channels, trackside and measured streams) and the ground truth and
  detections in its metadata;
* ``rollnoise auralise`` (the microphone fed by two rails) on the coach: the WAV's samples;
* ``rollnoise passby --route td`` (sound power fed by time-domain spectra): the JSON levels;
* ``rollnoise up --pacing max`` on two examples, when ROS is installed: every message of the
  bag by topic, decoded, without its wall-clock stamps (the stream's time origin is the run's
  start) and with the checkout's path taken out of the scenario file's name;
* ``rollnoise sweep`` of a two-run sweep: the manifest's columns apart from timings, paths
  and digests of bag bytes.

Prints one line per output, ``same`` or ``DIFFERENT``, and exits 1 on any difference. The
arrays are compared bit for bit (SHA-256 of their bytes)."""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ["wheelset", "coach", "wheel-flat", "dipped-joint", "corrugation", "out-of-round"]
UP_EXAMPLES = ["coach", "wheel-flat"]
#: manifest columns that legitimately differ between two runs of the same sweep (a bag's bytes:
#: rclpy's CDR leaves the padding after strings uninitialised)
VOLATILE = (
    "wall",
    "seconds",
    "time",
    "path",
    "digest",
    "bytes",
    "sha256",
    "host",
    "pid",
    "started",
    "finished",
)


def _digest(a) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(a.dtype.str.encode() + repr(a.shape).encode() + a.tobytes()).hexdigest()[:20]


def _run(cmd, env=None):
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, cmd))}: exit {r.returncode}\n{r.stderr[-2000:]}")
    return r


def simulate(tmp: Path, name: str) -> dict:
    out = tmp / f"{name}.npz"
    _run(["rollnoise", "simulate", "--scenario", f"examples/{name}.yaml", "--seconds", "1.5", "--out", out])
    with np.load(out) as z:
        return {k: _digest(z[k]) for k in sorted(z.files)}


def auralise(tmp: Path) -> dict:
    import soundfile

    wav = tmp / "coach.wav"
    _run(["rollnoise", "auralise", "--case", "stiff-300", "--train", "bogie", "--seconds", "1.0",
          "--x", "30", "--window", "10", "--wav", wav, "--wav-rate", "native"])  # fmt: skip
    data, rate = soundfile.read(wav, dtype="float64")
    return {"rate": rate, "samples": _digest(data)}


def passby_td(tmp: Path) -> dict:
    out = tmp / "passby.json"
    _run(["rollnoise", "passby", "--case", "soft-300", "--route", "td", "--td-seconds", "2", "--json", out])
    return json.loads(out.read_text())


def _plain(v, skip=()):
    """A deserialised message (rosbags dataclasses) as plain JSON-able data, arrays digested,
    fields named in ``skip`` left out."""
    if dataclasses.is_dataclass(v):
        return {f.name: _plain(getattr(v, f.name), skip) for f in dataclasses.fields(v) if f.name not in skip}
    if isinstance(v, np.ndarray):
        return _digest(v)
    if isinstance(v, (list, tuple)):
        return [_plain(x, skip) for x in v]
    return repr(v) if isinstance(v, float) else v


def up(tmp: Path, name: str, env) -> dict:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = tmp / f"up-{name}"
    _run(["rollnoise", "up", "--scenario", f"examples/{name}.yaml", "--duration", "1", "--pacing", "max",
          "--out", bag, "--no-record-spectra", "--json", tmp / f"up-{name}.json"], env=env)  # fmt: skip
    store = get_typestore(Stores.ROS2_JAZZY)
    topics: dict[str, list] = {}
    with AnyReader([bag], default_typestore=store) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in ("/rosout", "/diagnostics", "/parameter_events", "/clock"):
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if "summary" in conn.topic:
                continue
            fields = _plain(msg, ("stamp",))  # wall-clock stamps: the run's start time
            if "scenario_file" in fields:  # the checkout's path
                fields["scenario_file"] = fields["scenario_file"].replace(str(ROOT), "<root>")
            topics.setdefault(conn.topic, []).append(fields)
    return {t: hashlib.sha256(json.dumps(v, sort_keys=True, default=str).encode()).hexdigest()[:20]
            for t, v in sorted(topics.items())}  # fmt: skip


def sweep(tmp: Path, env) -> dict:
    import pyarrow.parquet as pq

    spec = tmp / "sweep.yaml"
    spec.write_text(
        f"base: {ROOT / 'examples' / 'coach.yaml'}\nsampling: grid\nseeds: [0]\nduration_s: 0.6\n"
        "fs_hz: 25600\nramp_s: 0.2\nbands_hz: [50, 5000]\nparameters:\n  speed_kmh: {values: [150, 250]}\n"
    )
    out = tmp / "sweep-out"
    _run(["rollnoise", "sweep", spec, "--out", out, "--workers", "1"], env=env)
    table = pq.read_table(out / "manifest.parquet").to_pylist()
    rows = [{k: v for k, v in row.items() if not any(s in k for s in VOLATILE)} for row in table]
    rows.sort(key=lambda r: str(r.get("run_id")))
    return {"rows": json.loads(json.dumps(rows, default=str)), "n": len(rows)}


def _same_rows(a: list, b: list) -> list[str]:
    """Columns whose values differ between two manifests' rows, on the columns both have (a
    restructure may add columns)."""
    if len(a) != len(b):
        return ["number of rows"]
    return sorted({k for ra, rb in zip(a, b, strict=True) for k in set(ra) & set(rb) if ra[k] != rb[k]})


def collect(with_ros: bool, only=None) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", "177")
    res = {}
    with tempfile.TemporaryDirectory(prefix="rollnoise-equiv-") as d:
        tmp = Path(d)
        env.setdefault("ROS_LOG_DIR", str(tmp / "roslog"))
        runs = {f"simulate/{name}": (simulate, tmp, name) for name in EXAMPLES}
        runs |= {"auralise": (auralise, tmp), "passby-td": (passby_td, tmp), "sweep": (sweep, tmp, env)}
        if with_ros:
            runs |= {f"up/{name}": (up, tmp, name, env) for name in UP_EXAMPLES}
        for key, (fn, *args) in runs.items():
            if only is not None and key not in only:
                continue
            try:
                res[key] = fn(*args)
            except SystemExit as exc:  # a failed command: reported, the others still run
                res[key] = {"error": str(exc).splitlines()[0]}
            print(f"collected {key}", file=sys.stderr)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", help="write the digests to this JSON file")
    g.add_argument("--compare", help="compare with digests saved by --save")
    ap.add_argument("--no-ros", action="store_true", help="leave out the ROS runs (rollnoise up)")
    ap.add_argument("--only", help="comma-separated outputs to collect (e.g. sweep,up/coach); --save merges")
    a = ap.parse_args(argv)
    res = collect(not a.no_ros, a.only.split(",") if a.only else None)
    if a.save:
        old = json.loads(Path(a.save).read_text()) if a.only and Path(a.save).exists() else {}
        res = old | res
        Path(a.save).write_text(json.dumps(res, indent=1, sort_keys=True) + "\n")
        print(f"saved {len(res)} outputs to {a.save}")
        return 0
    ref = json.loads(Path(a.compare).read_text())
    bad = 0
    for key in sorted(set(res) if a.only else set(ref) | set(res)):
        if key not in res or key not in ref:
            print(f"{key}: {'missing now' if key not in res else 'new'}")
            continue
        a_, b_ = ref[key], res[key]
        if key == "sweep" and "rows" in a_ and "rows" in b_:
            diff = _same_rows(a_["rows"], b_["rows"])
        else:
            diff = sorted(k for k in set(a_) | set(b_) if a_.get(k) != b_.get(k))
        bad += bool(diff)
        print(f"{key}: {'same' if not diff else 'DIFFERENT: ' + ', '.join(map(str, diff[:8]))}")
    print(f"{len(ref)} outputs compared, {bad} different")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
