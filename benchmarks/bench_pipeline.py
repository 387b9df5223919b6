"""Benchmark of the streaming pipeline (prints figures; no pass/fail).

1. Real-time pace: the simulator at 25.6 kHz, 1024-sample chunks, paced at real time,
   with the spectra node and the recorder running on the same machine, for 60 s
   (--quick: 15 s). Two layouts:
   a. three processes (what ``rollnoise up`` does);
   b. one process, the three nodes in a MultiThreadedExecutor (they share one GIL).
   Reported: late chunks (published more than the simulator's late_after_s = 10 ms
   after their due time), lateness p50/p99/max, and the end-to-end delay of every
   chunk at the recorder (receive time - time its last sample is due) p50/p99/max.
2. As fast as possible: simulator (pacing max, flow control) -> recorder, two
   processes, 600 simulated seconds (--quick: 120): real-time factor and losses
   (chunks published minus recorded, and index gaps in the bag). For reference the
   same with the spectra node as a third process (``rollnoise up --pacing max``).
3. Publish-to-callback latency at 1024-sample chunks, simulator at real time with
   spectra and recorder running: bench_record.py's subscriber process takes each
   chunk (deserialized) and compares its callback time with the DDS source
   timestamp (the publish time): p50/p99/max over 30 s (--quick: 10 s) of the 3 topics.

Every process gets LOCALHOST discovery, a private ROS_DOMAIN_ID, a temporary
ROS_LOG_DIR and a temporary ROLLNOISE_CACHE (one cold table build at the start).
Usage: .venv/bin/python benchmarks/bench_pipeline.py [--quick] [--part all|realtime|max|latency]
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_record import read_until, safe_env, start  # noqa: E402

FS = 25600.0
N = 1024
TOPICS = [
    "/rollnoise/wheelset_0/contact_force",
    "/rollnoise/wheelset_0/rail_acceleration",
    "/rollnoise/wheelset_0/wheel_acceleration",
]
BIN = Path(sys.executable).parent


def node(name: str, **params) -> list[str]:
    args = [sys.executable, "-P", "-m", f"rollnoise_ros.nodes.{name}", "--ros-args"]
    for k, v in params.items():
        if isinstance(v, list):
            v = "[" + ",".join(f"'{x}'" for x in v) + "]"
        args += ["-p", f"{k}:={v}"]
    return args


# --------------------------------------------------------------------------- roles
def role_threads(a) -> int:
    """Simulator, spectra and record in this one process (MultiThreadedExecutor)."""
    from rollnoise_ros import rosenv

    rosenv.prepare("bench-threads")
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from rollnoise_ros.nodes.base import drain
    from rollnoise_ros.nodes.record import Recorder
    from rollnoise_ros.nodes.simulator import SimulatorNode
    from rollnoise_ros.nodes.spectra import SpectraNode

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    rec = Recorder(
        parameter_overrides=[
            Parameter("output", value=a.out),
            Parameter("topics", Parameter.Type.STRING_ARRAY, TOPICS + ["/rollnoise/scenario"]),
            Parameter("discover_period", value=0.2),
        ]
    )
    spc = SpectraNode()
    sim = SimulatorNode(
        parameter_overrides=[
            Parameter("duration_s", value=float(a.duration)),
            Parameter("wait_for_subscribers", value=2),
            Parameter("summary_json", value=a.summary),
        ]
    )
    ex = MultiThreadedExecutor(num_threads=4)
    for n in (rec, spc, sim):
        ex.add_node(n)
    while not sim.done:
        ex.spin_once(timeout_sec=0.1)
    sim.finish()
    for n in (spc, rec):
        n.request_stop()
        drain(ex, n)
    ex.shutdown(timeout_sec=10)  # no callback runs any more
    for n in (spc, rec):
        n.finish()
    for n in (rec, spc, sim):
        n.destroy_node()
    rclpy.try_shutdown()
    return 0


# --------------------------------------------------------------------------- measurements
def bag_stats(bag: Path, late_after_s: float = 0.0) -> dict:
    """Counts, index gaps and (log time - due time of the chunk's last sample) from a bag."""
    import numpy as np
    from rclpy.serialization import deserialize_message

    from rollnoise_interfaces.msg import VibrationChunk
    from rollnoise_ros.bag import open_bag
    from rollnoise_ros.convert import stamp_to_ns

    r = open_bag(bag)
    idx = {t: [] for t in TOPICS}
    delay = []
    for m in r.messages(TOPICS):
        c = deserialize_message(m.data, VibrationChunk)
        idx[m.topic].append(c.first_sample_index)
        due = stamp_to_ns(c.header.stamp) + round(c.samples_per_channel / c.fs_hz * 1e9)
        delay.append(m.log_time_ns - due)
    gaps = sum(int(np.count_nonzero(np.diff(v) != N)) for v in idx.values())
    d = np.array(delay, float) / 1e6
    return {
        "counts": {t: len(v) for t, v in idx.items()},
        "gaps": gaps,
        "delay_ms": [float(np.percentile(d, 50)), float(np.percentile(d, 99)), float(d.max())],
    }


def realtime_processes(env, work: Path, seconds: float) -> dict:
    out, summ = work / "rt_proc", work / "rt_proc.json"
    r = subprocess.run(
        [
            BIN / "rollnoise",
            "up",
            "--duration",
            str(seconds),
            "--out",
            str(out),
            "--json",
            str(summ),
            "--png",
            str(work / "rt.png"),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=seconds + 300,
    )
    if r.returncode != 0:
        raise RuntimeError(r.stdout + r.stderr)
    s = json.loads(summ.read_text())
    return {"sim": s["simulator"], "bag": bag_stats(out), "lost": s["lost_chunks"]}


def realtime_threads(env, work: Path, seconds: float) -> dict:
    out, summ = work / "rt_thr", work / "rt_thr.json"
    r = subprocess.run(
        [
            sys.executable,
            __file__,
            "--role",
            "threads",
            "--duration",
            str(seconds),
            "--out",
            str(out),
            "--summary",
            str(summ),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=seconds + 300,
    )
    if r.returncode != 0:
        raise RuntimeError(r.stdout + r.stderr)
    sim = json.loads(summ.read_text())
    b = bag_stats(out)
    return {"sim": sim, "bag": b, "lost": sim["chunks_per_topic"] - min(b["counts"].values())}


def max_pace(env, work: Path, seconds: float, with_spectra: bool) -> dict:
    out, summ = work / f"max_{with_spectra}", work / f"max_{with_spectra}.json"
    if with_spectra:
        r = subprocess.run(
            [
                BIN / "rollnoise",
                "up",
                "--pacing",
                "max",
                "--duration",
                str(seconds),
                "--out",
                str(out),
                "--json",
                str(summ),
                "--png",
                str(work / "m.png"),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=seconds + 300,
        )
        if r.returncode not in (0, 1):
            raise RuntimeError(r.stdout + r.stderr)
        sim = json.loads(summ.read_text())["simulator"]
    else:
        rec = start(
            node("record", output=str(out), discover_period=0.2, topics=TOPICS + ["/rollnoise/scenario"]), env
        )
        read_until(rec, "[INFO]")
        r = subprocess.run(
            node(
                "simulator",
                pacing="max",
                duration_s=float(seconds),
                wait_for_subscribers=1,
                summary_json=str(summ),
            ),
            env=env,
            capture_output=True,
            text=True,
            timeout=seconds + 300,
        )
        if r.returncode != 0:
            raise RuntimeError(r.stdout + r.stderr)
        rec.send_signal(signal.SIGINT)
        rec.wait(60)
        sim = json.loads(summ.read_text())
    b = bag_stats(out)
    shutil.rmtree(out, ignore_errors=True)
    return {"sim": sim, "bag": b, "lost": sim["chunks_per_topic"] - min(b["counts"].values())}


def latency(env, work: Path, seconds: float) -> dict:
    import numpy as np

    n_msgs = int(seconds * FS / N) * len(TOPICS)
    rec = start(
        node(
            "record", output=str(work / "lat"), discover_period=0.2, topics=TOPICS + ["/rollnoise/scenario"]
        ),
        env,
    )
    spc = start(node("spectra"), env)
    sub = start(
        [
            sys.executable,
            str(Path(__file__).with_name("bench_record.py")),
            "--role",
            "sub",
            "--n",
            str(n_msgs // len(TOPICS)),
            "--timeout",
            str(seconds + 60),
        ],
        env,
    )
    read_until(sub, "READY")
    sim = start(node("simulator", duration_s=float(seconds), wait_for_subscribers=3), env)
    line = read_until(sub, "LAT ", timeout=seconds + 120)
    sim.wait(60)
    for p in (spc, rec):
        p.send_signal(signal.SIGINT)
        p.wait(60)
    sub.wait(30)
    lat = np.array(json.loads(line[4:]), float) / 1e6
    return {
        "received": lat.size,
        "expected": n_msgs,
        "p50": float(np.percentile(lat, 50)),
        "p99": float(np.percentile(lat, 99)),
        "max": float(lat.max()),
    }


# --------------------------------------------------------------------------- driver
def _fmt_sim(s: dict) -> str:
    return (
        f"late {s['late_chunks']}/{s['chunks_per_topic']} = {100 * s['late_fraction']:.2f} %, "
        f"lateness p50/p99/max {s['lateness_p50_ms']:.2f}/{s['lateness_p99_ms']:.2f}/"
        f"{s['lateness_max_ms']:.1f} ms"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--role", choices=["threads"])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--out", default="")
    ap.add_argument("--summary", default="")
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--part", choices=["all", "realtime", "max", "latency"], default="all")
    a = ap.parse_args()
    if a.role == "threads":
        return role_threads(a)

    env = safe_env()
    env["ROLLNOISE_CACHE"] = tempfile.mkdtemp(prefix="rollnoise-bench-cache-")
    os.environ.update(
        {
            k: env[k]
            for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR", "ROLLNOISE_CACHE")
        }
    )
    work = Path(tempfile.mkdtemp(prefix="rollnoise-bench-"))
    rt_s, max_s, lat_s = (15.0, 120.0, 10.0) if a.quick else (60.0, 600.0, 30.0)
    print(
        f"bench_pipeline: stiff-300, {FS / 1000:g} kHz, chunks of {N}; {os.cpu_count()} cores; "
        f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, LOCALHOST discovery",
        flush=True,
    )
    try:
        from rollnoise_core.scenario import from_parameters
        from rollnoise_core.timedomain import Simulator

        t = time.monotonic()
        Simulator(from_parameters("stiff-300"))  # the one cold table build, not timed below
        print(f"(cold rail table build: {time.monotonic() - t:.2f} s)", flush=True)
        if a.part in ("all", "realtime"):
            print(f"\n[1] real time for {rt_s:g} s with spectra and record (late = > 10 ms after due)")
            for name, fn in (("3 processes", realtime_processes), ("1 process, threads", realtime_threads)):
                r = fn(env, work, rt_s)
                d = r["bag"]["delay_ms"]
                print(
                    f"  {name:<19} {_fmt_sim(r['sim'])}; lost {r['lost']}, gaps {r['bag']['gaps']}; "
                    f"due->recorded p50/p99/max {d[0]:.2f}/{d[1]:.2f}/{d[2]:.1f} ms",
                    flush=True,
                )
        if a.part in ("all", "max"):
            print(f"\n[2] pacing max for {max_s:g} simulated s (flow control)")
            for label, spectra in (("simulator -> record", False), ("+ spectra (rollnoise up)", True)):
                r = max_pace(env, work, max_s, spectra)
                s = r["sim"]
                busy = s.get("stream_time_s", {})
                print(
                    f"  {label:<25} {s['real_time_factor']:.1f}x real time ({s['wall_s']:.2f} s wall), "
                    f"lost {r['lost']}, gaps {r['bag']['gaps']}, flow-control waits "
                    f"{s['flow_control_waits']} / timeouts {s['flow_control_timeouts']}; stream thread: "
                    + ", ".join(f"{k} {v:.2f} s" for k, v in busy.items()),
                    flush=True,
                )
        if a.part in ("all", "latency"):
            print(f"\n[3] publish -> callback latency, real time, {lat_s:g} s, spectra and record running")
            r = latency(env, work, lat_s)
            print(
                f"  received {r['received']}/{r['expected']}: p50 {r['p50']:.3f} ms, p99 {r['p99']:.3f} ms, "
                f"max {r['max']:.3f} ms",
                flush=True,
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
        for k in ("ROS_LOG_DIR", "ROLLNOISE_CACHE"):
            shutil.rmtree(env[k], ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
