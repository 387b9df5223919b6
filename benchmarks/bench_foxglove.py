"""The live view's cost (prints figures): ``rollnoise up --scenario examples/coach.yaml`` at real
time (a coach with 4 trackside sensors, 28 chunk topics, with spectra and recording), once
without and once with ``--foxglove`` and one client subscribed to every channel (node running
tests/ros/js/fox_client.mjs, the @foxglove/ws-protocol client, for the whole stream).

Reported per run: late chunks (published more than 10 ms after due; target <= 0.1 %), and for
the run with the live view the CPU seconds per simulated second of the foxglove node and of
the client (from /proc/<pid>/stat), and the messages the client received.

Every process gets LOCALHOST discovery, a private ROS_DOMAIN_ID, a temporary ROS_LOG_DIR; the
server binds to 127.0.0.1.
Usage: .venv/bin/python benchmarks/bench_foxglove.py [--duration 600]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_backlog import start_up, tree  # noqa: E402
from bench_record import safe_env  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
JS = ROOT / "tests" / "ros" / "js"
TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float | None:
    """utime + stime of a process [s], None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICK


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def one_run(duration: float, live: bool, env: dict, work: Path) -> dict:
    out, summary, client_json = (
        work / f"bag-{live}",
        work / f"summary-{live}.json",
        work / f"client-{live}.json",
    )
    args = ["--scenario", str(ROOT / "examples" / "coach.yaml"), "--duration", str(duration)]
    args += ["--out", str(out), "--json", str(summary)]
    port = free_port()
    args += ["--foxglove", str(port)] if live else []
    up, lines, streaming = start_up(args, env)
    client, fox_pid, fox_cpu, client_cpu = None, None, 0.0, 0.0
    try:
        if live:
            deadline = time.monotonic() + 120
            while not any(f"serving ws://127.0.0.1:{port}" in line for line in lines):
                if time.monotonic() > deadline or up.poll() is not None:
                    raise RuntimeError("the live view did not start:\n" + "\n".join(lines[-30:]))
                time.sleep(0.1)
            client = subprocess.Popen(
                ["node", str(JS / "fox_client.mjs"), f"ws://127.0.0.1:{port}", "foxglove.sdk.v1", str(10**9),
                 str(int((duration + 60) * 1000)), str(client_json), "/none"],
                cwd=JS, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
            )  # fmt: skip
        if not streaming.wait(180):
            raise RuntimeError("the stream did not start:\n" + "\n".join(lines[-30:]))
        while up.poll() is None:
            if live:
                fox_pid = tree(up.pid).get("foxglove", fox_pid)
                fox_cpu = cpu_s(fox_pid) or fox_cpu if fox_pid else fox_cpu
                client_cpu = cpu_s(client.pid) or client_cpu
            time.sleep(0.5)
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGINT)
            up.wait(60)
        if client is not None:
            client.send_signal(signal.SIGTERM)
            client.wait(30)
    s = json.loads(summary.read_text())
    doc = {
        "late_chunks": s["late_chunks"],
        "late_fraction": s["late_fraction"],
        "topics": len(s["bag_topics"]),
    }
    if live:
        got = json.loads(client_json.read_text())["counts"]
        doc |= {"fox_cpu_s": fox_cpu, "client_cpu_s": client_cpu, "client_messages": sum(got.values())}
        doc |= {"client_topics": len(got)}
    return doc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=600.0, help="simulated (= wall) seconds per run")
    a = ap.parse_args()
    if shutil.which("node") is None or not (JS / "node_modules").is_dir():
        print("bench_foxglove: needs node and the client of tests/ros/js (make setup)", file=sys.stderr)
        return 2
    env = safe_env()
    env["ROLLNOISE_CACHE"] = tempfile.mkdtemp(prefix="rollnoise-bench-cache-")
    load = os.getloadavg()
    print(
        f"bench_foxglove: examples/coach.yaml at real time, {a.duration:g} s per run; load average before "
        f"{load[0]:.2f} {load[1]:.2f} ({os.cpu_count()} CPUs)",
        flush=True,
    )
    work = Path(tempfile.mkdtemp(prefix="rollnoise-bench-fox-"))
    try:
        runs = {live: one_run(a.duration, live, env, work) for live in (False, True)}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for live, r in runs.items():
        label = "with the live view and one client" if live else "without the live view          "
        print(
            f"  {label}: late chunks {r['late_chunks']} ({100 * r['late_fraction']:.3f} %, target <= 0.1 %)"
            + (
                f"; CPU per simulated second: foxglove node {r['fox_cpu_s'] / a.duration:.3f} s, "
                f"client {r['client_cpu_s'] / a.duration:.3f} s; the client got "
                f"{r['client_messages']} messages on {r['client_topics']} channels"
                if live
                else ""
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
