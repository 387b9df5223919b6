"""Soak: ``rollnoise up`` for a long run at real time with spectra and recording (prints figures).

    .venv/bin/python benchmarks/soak.py                  # 3600 s: run it on a quiet machine
    .venv/bin/python benchmarks/soak.py --duration 120   # a short check of the script
    .venv/bin/python benchmarks/soak.py --max-bag-duration-s 600   # split the bag every 10 min

The RSS of every process of the run (up, simulator, spectra, record, and the simulator's
prepare process if there is one) is sampled every --every seconds. Reported, with the
issue's targets:

* sample gaps: index gaps of every chunk topic in the bag, and the spectra node's gaps (0);
* late chunks: the simulator's count, published more than 10 ms after due (<= 0.1 %);
* RSS growth after the first minute, per process: the largest RSS after 60 s minus the RSS
  at 60 s, and the slope of a straight-line fit over that time (<= 5 MB);
* the bag complete for rosbags (every message of metadata.yaml read with AnyReader) and for
  mcap (every message read with chunk CRCs checked), and lost chunks (published minus
  recorded: 0).

Every process gets LOCALHOST discovery, a private ROS_DOMAIN_ID (ROLLNOISE_TEST_DOMAIN_ID if
set), a temporary ROS_LOG_DIR and ROLLNOISE_CACHE. The bag is removed at the end unless --keep.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_backlog import rss_mb, start_up, tree  # noqa: E402
from bench_record import safe_env  # noqa: E402

N = 1024
ROLES = ("up", "simulator", "spectra", "record", "preparer")


def read_bag(bag: Path) -> dict:
    """Counts and index gaps with rosbags (AnyReader) and mcap (CRCs checked)."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from rollnoise_ros import topics as T
    from rollnoise_ros.bag import open_bag

    meta = open_bag(bag)
    out = {"metadata_messages": meta.message_count, "files": len(meta.mcap_files)}
    chunk_topics = {T.absolute(c.topic) for c in T.channels(1)}
    idx = {t: [] for t in chunk_topics}
    n = 0
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, _t, raw in r.messages():
            n += 1
            if conn.topic in chunk_topics:
                idx[conn.topic].append(int(r.deserialize(raw, conn.msgtype).first_sample_index))
    out["rosbags_messages"] = n
    out["index_gaps"] = {
        t: int(np.count_nonzero(np.diff(np.array(v, dtype=np.int64)) != N)) for t, v in idx.items()
    }
    out["chunks_per_topic"] = {t: len(v) for t, v in idx.items()}
    n = 0
    for f in meta.mcap_files:
        with open(f, "rb") as fh:
            for _ in make_reader(fh, validate_crcs=True).iter_messages():
                n += 1
    out["mcap_messages"] = n
    return out


def growth(samples: list[tuple[float, float]], after_s: float = 60.0) -> tuple[float | None, float | None]:
    """(max RSS after ``after_s`` minus the RSS at ``after_s``, fitted slope x that time) [MB]."""
    pts = [(t, m) for t, m in samples if t >= after_s]
    if len(pts) < 2:
        return None, None
    t, m = np.array(pts).T
    slope = np.polyfit(t, m, 1)[0]
    return float(m.max() - m[0]), float(slope * (t[-1] - t[0]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated (= wall) seconds")
    ap.add_argument("--every", type=float, default=10.0, help="RSS sampling period [s]")
    ap.add_argument("--case", default="stiff-300")
    ap.add_argument("--keep", action="store_true", help="keep the bag and the summary")
    ap.add_argument(
        "--max-bag-duration-s",
        type=float,
        default=0.0,
        help="split the bag (rollnoise up's option; 0: one file)",
    )
    args = ap.parse_args()
    env = safe_env()
    work = Path(tempfile.mkdtemp(prefix="rollnoise-soak-"))
    env["ROLLNOISE_CACHE"] = str(work / "cache")
    out, summary = work / "bag", work / "summary.json"
    load = os.getloadavg()
    print(
        f"soak: rollnoise up --case {args.case} --duration {args.duration:g} at real time, spectra and "
        f"recording, bag split every {args.max_bag_duration_s:g} s (0: one file); RSS every "
        f"{args.every:g} s; load average before {load[0]:.2f} {load[1]:.2f} "
        f"({os.cpu_count()} CPUs)",
        flush=True,
    )
    up, lines, streaming = start_up(
        ["--case", args.case, "--duration", str(args.duration), "--out", str(out), "--json", str(summary)]
        + ["--max-bag-duration-s", str(args.max_bag_duration_s)],
        env,
    )
    rss: dict[str, list[tuple[float, float]]] = {r: [] for r in ROLES}
    try:
        if not streaming.wait(180):
            raise RuntimeError("the stream did not start:\n" + "\n".join(lines[-30:]))
        t0 = time.monotonic()
        next_minute = 60.0
        while up.poll() is None:
            t = time.monotonic() - t0
            for role, pid in tree(up.pid).items():
                m = rss_mb(pid)
                if m is not None:
                    rss[role].append((t, m))
            if t >= next_minute:
                now = ", ".join(f"{r} {v[-1][1]:.1f}" for r, v in rss.items() if v)
                print(f"  t = {t:6.0f} s  RSS [MB] {now}", flush=True)
                next_minute += 60.0
            try:
                up.wait(timeout=max(0.01, args.every - (time.monotonic() - t0) % args.every))
            except subprocess.TimeoutExpired:
                pass
    finally:
        if up.poll() is None:  # interrupted: stop the run like Ctrl-C
            up.send_signal(signal.SIGINT)
            up.wait(120)
    print(f"  up exit code {up.returncode}")
    s = json.loads(summary.read_text()) if summary.is_file() else {}
    if not s:
        print("  no summary:\n" + "\n".join(lines[-20:]))
        return 1
    bag = read_bag(out)
    gaps = max(bag["index_gaps"].values())
    late = s.get("late_fraction")
    rows = [("sample gaps (bag index / spectra)", f"{gaps} / {s.get('spectra_gaps')}", "0")]
    if late is not None:
        rows.append(
            (
                "late chunks",
                f"{s.get('late_chunks')} of {s.get('chunks_per_topic')} ({100 * late:.3f} %)",
                "<= 0.1 %",
            )
        )
    for role in ROLES:
        if rss[role]:
            g, fit = growth(rss[role])
            text = "n/a (run < 1 min)" if g is None else f"+{g:.1f} MB (fit {fit:+.1f} MB)"
            rows.append(
                (f"RSS growth after 1 min, {role}", f"{text}, at start {rss[role][0][1]:.0f} MB", "<= 5 MB")
            )
    complete = bag["rosbags_messages"] == bag["mcap_messages"] == bag["metadata_messages"]
    counts = f"rosbags {bag['rosbags_messages']}, mcap {bag['mcap_messages']} of {bag['metadata_messages']}"
    rows.append(
        ("bag read completely", f"{'yes' if complete else 'NO'} ({counts}; {bag['files']} file(s))", "yes")
    )
    rows.append(
        (
            "lost chunks (published - recorded)",
            f"{s.get('lost_chunks')} (record lost {s.get('record_lost_messages')}, spectra "
            f"{s.get('spectra_lost_chunks')})",
            "0",
        )
    )
    w = max(len(r[1]) for r in rows)
    print(f"  {'figure':40s} {'measured':{w}s}  target")
    for name, value, target in rows:
        print(f"  {name:40s} {value:{w}s}  {target}")
    if args.keep:
        print(f"  kept in {work}")
    else:
        shutil.rmtree(work, ignore_errors=True)
    shutil.rmtree(env["ROS_LOG_DIR"], ignore_errors=True)
    return 0 if up.returncode == 0 and complete and gaps == 0 else 1


if __name__ == "__main__":
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    raise SystemExit(main())
