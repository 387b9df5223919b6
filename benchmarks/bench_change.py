"""Benchmark: real-time pacing while a runtime change needs a new rail table (issue 7, item 3).

The simulator node streams soft-200 at real time (25.6 kHz, 1024-sample chunks = 40 ms);
about 6 s into the stream ``speed_kmh`` is set to 230 through the parameter service, with a
cold rail-table cache (a fresh ``ROLLNOISE_CACHE`` per run), so the new table has to be built
while the old scenario keeps streaming. A subscriber in this process takes every chunk of the
three topics with its receive time. Printed per run and as min / median over the runs:

* late chunks during the change: chunks due between the request and 1 s after the new
  scenario was received, published (DDS source timestamp) more than ``late_after_s`` (10 ms)
  after their due time (the last sample's time, t0 + (k+1) N / fs), in % of the chunks of that
  window; the same with the receive time instead ("late on arrival", which adds the
  transport and this subscriber's own scheduling);
* max lateness in that window (publish and arrival), and the max gap between two arrivals
  (40 ms when on time);
* the simulator's own count of late chunks over the whole run (its lateness is measured at
  publish, without the transport), the prepare time it reports and where the prepare ran;
* index gaps (must be 0).

Every process gets LOCALHOST discovery, a private ROS_DOMAIN_ID (ROLLNOISE_TEST_DOMAIN_ID
if set), a temporary ROS_LOG_DIR and a cold ROLLNOISE_CACHE.
The stream is stopped (SIGINT) --after seconds after the new scenario arrived.
Usage: .venv/bin/python benchmarks/bench_change.py [--runs 3] [--change-at 6] [--after 2]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_record import safe_env  # noqa: E402

FS = 25600.0
N = 1024
PERIOD_NS = int(round(N / FS * 1e9))
LATE_NS = 10_000_000


def one_run(args, env) -> dict:
    import rclpy
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from rollnoise_interfaces.msg import Scenario, VibrationChunk
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import stamp_to_ns

    work = Path(tempfile.mkdtemp(prefix="rollnoise-bench-change-"))
    env = dict(env, ROLLNOISE_CACHE=str(work / "cache"))
    summary = work / "simulator.json"
    sim = subprocess.Popen(
        [
            sys.executable,
            "-P",
            "-m",
            "rollnoise_ros.nodes.simulator",
            "--ros-args",
            "-p",
            f"case:={args.case}",
            "-p",
            "duration_s:=0.0",
            "-p",
            "wait_for_subscribers:=1",
            "-p",
            f"summary_json:={summary}",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    node = rclpy.create_node("bench_change")
    arrivals = {
        T.absolute(c.topic): [] for c in T.channels(1)
    }  # (first_sample_index, publish ns, receive ns)
    scenarios = []

    def cb_for(topic):
        def cb(msg, info):
            recv = info.get("received_timestamp") or time.time_ns()
            arrivals[topic].append((int(msg.first_sample_index), info.get("source_timestamp") or recv, recv))

        return cb

    subs = [
        node.create_subscription(
            VibrationChunk, T.absolute(c.topic), cb_for(T.absolute(c.topic)), T.qos("chunk_consumer")
        )
        for c in T.channels(1)
    ]
    subs.append(
        node.create_subscription(
            Scenario,
            T.absolute(T.SCENARIO_TOPIC),
            lambda m: scenarios.append((m, time.time_ns())),
            T.qos("scenario"),
        )
    )
    client = node.create_client(SetParameters, "/rollnoise/simulator/set_parameters")
    rail = arrivals["/rollnoise/wheelset_0/rail_acceleration"]
    t_request = None
    future = None
    try:
        deadline = time.monotonic() + 300
        stop_at = None
        while sim.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.02)
            if stop_at is None and any(m.valid_from_sample_index > 0 for m, _ in scenarios):
                stop_at = time.monotonic() + args.after
            if stop_at is not None and time.monotonic() > stop_at:
                sim.send_signal(signal.SIGINT)
                sim.wait(30)
            if t_request is None and rail and rail[-1][0] >= args.change_at * FS:
                v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(args.speed))
                req = SetParameters.Request(parameters=[ParameterMsg(name="speed_kmh", value=v)])
                t_request = time.time_ns()
                future = client.call_async(req)
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.02)
    finally:
        if sim.poll() is None:
            sim.kill()
        sim.wait(30)
        out = sim.stdout.read()
        for s in subs:
            node.destroy_subscription(s)
        node.destroy_node()
    result = future.result() if future is not None and future.done() else None
    if result is None or not result.results[0].successful:
        raise RuntimeError(f"the change was not accepted: {result}\n{out[-2000:]}")
    s = json.loads(summary.read_text())
    shutil.rmtree(work, ignore_errors=True)
    t0 = stamp_to_ns(scenarios[0][0].header.stamp)
    new = [x for x in scenarios if x[0].valid_from_sample_index > 0]
    if not new:
        raise RuntimeError("the new scenario never arrived:\n" + out[-2000:])
    t_applied = new[0][1]
    gaps = 0
    late = late_arrival = n_window = 0
    max_late = max_late_arrival = max_gap = 0
    for _topic, arr in arrivals.items():
        idx = [i for i, _, _ in arr]
        gaps += sum(1 for a, b in zip(idx, idx[1:], strict=False) if b - a != N)
        prev = None
        for i, sent, recv in arr:
            due = t0 + (i // N + 1) * PERIOD_NS
            if t_request <= due <= t_applied + 10**9:
                n_window += 1
                max_late = max(max_late, sent - due)
                max_late_arrival = max(max_late_arrival, recv - due)
                late += sent - due > LATE_NS
                late_arrival += recv - due > LATE_NS
                if prev is not None:
                    max_gap = max(max_gap, recv - prev)
            prev = recv
    change = s["scenario_changes"][0] if s["scenario_changes"] else {}
    return {
        "late_pct": 100.0 * late / max(n_window, 1),
        "late_arrival_pct": 100.0 * late_arrival / max(n_window, 1),
        "window_chunks": n_window,
        "max_lateness_ms": max_late / 1e6,
        "max_arrival_lateness_ms": max_late_arrival / 1e6,
        "max_gap_ms": max_gap / 1e6,
        "prepare_s": change.get("prepare_s"),
        "prepared_in": change.get("prepared_in", "this process (thread)"),
        "apply_ms": 1e3 * change["apply_s"] if change.get("apply_s") is not None else float("nan"),
        "request_to_apply_s": (t_applied - t_request) / 1e9,
        "sim_late_chunks": s["late_chunks"],
        "sim_chunks": s["chunks_per_topic"],
        "sim_lateness_max_ms": s["lateness_max_ms"],
        "index_gaps": gaps,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--case", default="soft-200")
    ap.add_argument("--speed", type=float, default=230.0, help="new speed_kmh")
    ap.add_argument("--change-at", type=float, default=6.0, help="stream time of the change [s]")
    ap.add_argument("--after", type=float, default=2.0, help="stream time after the change [s]")
    args = ap.parse_args()
    env = safe_env()
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR")})
    for v in ("RMW_IMPLEMENTATION", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS"):
        os.environ.pop(v, None)
    from rollnoise_ros import rosenv

    rosenv.prepare("bench_change")
    import rclpy

    rclpy.init()
    load = os.getloadavg()
    print(
        f"bench_change: {args.case}, speed -> {args.speed:g} km/h at {args.change_at:g} s, cold cache, "
        f"{args.runs} runs; load average before {load[0]:.2f} {load[1]:.2f} ({os.cpu_count()} CPUs)",
        flush=True,
    )
    runs = []
    try:
        for k in range(args.runs):
            r = one_run(args, env)
            runs.append(r)
            print(
                f"  run {k + 1}: late {r['late_pct']:.1f} % of {r['window_chunks']} chunks in the change "
                f"window (on arrival {r['late_arrival_pct']:.1f} %), max lateness "
                f"{r['max_lateness_ms']:.1f} ms (on arrival {r['max_arrival_lateness_ms']:.1f}), "
                f"max arrival gap {r['max_gap_ms']:.1f} ms; "
                f"prepare {r['prepare_s']:.2f} s ({r['prepared_in']}), apply {r['apply_ms']:.0f} ms, "
                "request -> applied "
                f"{r['request_to_apply_s']:.2f} s; simulator: {r['sim_late_chunks']} of {r['sim_chunks']} "
                f"late (max {r['sim_lateness_max_ms']:.1f} ms); index gaps {r['index_gaps']}",
                flush=True,
            )
    finally:
        rclpy.try_shutdown()
        shutil.rmtree(env["ROS_LOG_DIR"], ignore_errors=True)

    def mm(key, fmt):
        vals = [r[key] for r in runs]
        return f"{min(vals):{fmt}} / {statistics.median(vals):{fmt}} / {max(vals):{fmt}}"

    print("min / median / max over the runs:")
    print(f"  late chunks during the change [%]   {mm('late_pct', '.1f')}")
    print(f"  ... late on arrival [%]             {mm('late_arrival_pct', '.1f')}")
    print(f"  max lateness [ms]                   {mm('max_lateness_ms', '.1f')}")
    print(f"  max lateness on arrival [ms]        {mm('max_arrival_lateness_ms', '.1f')}")
    print(f"  max arrival gap [ms]                {mm('max_gap_ms', '.1f')}")
    print(f"  prepare [s]                         {mm('prepare_s', '.2f')}")
    print(f"  simulator late chunks (whole run)   {mm('sim_late_chunks', 'd')}")
    print(f"  index gaps                          {mm('index_gaps', 'd')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
