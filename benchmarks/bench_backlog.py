"""Benchmark: a consumer that stops taking data (issue 7, item 6). Prints figures.

Part ``stop`` (default): ``rollnoise up`` streams stiff-300 at real time with spectra and
recording; after --before seconds of streaming the recorder gets SIGSTOP for --stop seconds,
then SIGCONT, and the stream goes on for --after seconds. Sampled every second: the RSS of
every process of the run (up, simulator, spectra, record, and the simulator's prepare process
if any). Reported:

* RSS per process: before the stop, max while stopped, max after SIGCONT, at the end;
* what arrived: chunks per topic in the bag, how many of the published ones are missing,
  index gaps in the bag;
* what was reported: the recorder's own count of lost messages (from the publisher's
  sequence numbers), the spectra node's gaps and lost chunks, and `up`'s summary.

Part ``blocked``: a stopped process takes nothing, but neither do its DDS threads; the queue
that can grow is that of a consumer whose DDS threads keep receiving while its callbacks do
not run (a stuck executor). The simulator streams at ``--factor`` x real time to a subscriber
process with the consumers' subscription QoS (``topics.qos("chunk_consumer")``, what record
and spectra use) whose callback blocks for --stop seconds after its 10th chunk; its RSS is
sampled, and what it received and lost afterwards is counted.

Every process gets LOCALHOST discovery, a private ROS_DOMAIN_ID (ROLLNOISE_TEST_DOMAIN_ID if
set), a temporary ROS_LOG_DIR and ROLLNOISE_CACHE.
Usage: .venv/bin/python benchmarks/bench_backlog.py [--part stop|blocked|all] [--stop 60]
       [--before 10] [--after 20] [--factor 10]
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
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_record import safe_env  # noqa: E402

N = 1024
FS = 25600.0
NODES = ("simulator", "spectra", "record", "preparer", "detector", "foxglove")


def children_of(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, ValueError, IndexError):
                pass
    return out


def tree(pid: int) -> dict[str, int]:
    """{role: pid} of the run: up and every descendant, named by its module."""
    roles = {"up": pid}
    todo = [pid]
    while todo:
        for c in children_of(todo.pop()):
            todo.append(c)
            try:
                cmd = Path(f"/proc/{c}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            for name in NODES:
                if f"rollnoise_ros.nodes.{name}" in cmd:
                    roles[name] = c
    return roles


def start_up(args: list[str], env: dict):
    """``rollnoise up ARGS --verbose`` in a session of its own: (process, its output lines as
    they come, an Event set when the simulator starts streaming)."""
    up = subprocess.Popen(
        [str(Path(sys.executable).parent / "rollnoise"), "up", *args, "--verbose"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    lines: list[str] = []
    streaming = threading.Event()

    def pump():
        for line in up.stdout:
            lines.append(line.rstrip("\n"))
            if "[simulator]" in line and "streaming" in line:
                streaming.set()

    threading.Thread(target=pump, daemon=True).start()
    return up, lines, streaming


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def role_blocked(block_s: float) -> int:
    """The subscriber of part ``blocked``: prints its RSS every second, then its counts."""
    from rollnoise_ros import rosenv

    rosenv.prepare("bench_blocked")
    import rclpy

    from rollnoise_interfaces.msg import VibrationChunk
    from rollnoise_ros import topics as T

    rclpy.init()
    node = rclpy.create_node("bench_blocked")
    got = []

    def cb(msg, info):
        got.append((int(msg.first_sample_index), info.get("publication_sequence_number") or 0))
        if len(got) == 10:
            print("BLOCKED", flush=True)
            time.sleep(block_s)
            print("UNBLOCKED", flush=True)

    for c in T.channels(1):
        node.create_subscription(VibrationChunk, T.absolute(c.topic), cb, T.qos("chunk_consumer"))

    def monitor():
        while True:
            print(f"RSS {rss_mb(os.getpid()):.1f}", flush=True)
            time.sleep(1.0)

    threading.Thread(target=monitor, daemon=True).start()
    idle_since = None
    n_seen = 0
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)
        if len(got) != n_seen:
            n_seen, idle_since = len(got), None
        elif len(got) > 10:
            idle_since = idle_since or time.monotonic()
            if time.monotonic() - idle_since > 3.0:
                break
    print(f"RECEIVED {len(got)}", flush=True)
    return 0


def part_blocked(args, env) -> None:
    work = Path(tempfile.mkdtemp(prefix="rollnoise-bench-blocked-"))
    env = dict(env, ROLLNOISE_CACHE=str(work / "cache"))
    sub = subprocess.Popen(
        [sys.executable, __file__, "--role", "blocked", "--stop", str(args.stop)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    total_s = args.before + args.stop + args.after
    sim = subprocess.Popen(
        [
            sys.executable,
            "-P",
            "-m",
            "rollnoise_ros.nodes.simulator",
            "--ros-args",
            "-p",
            "pacing:=factor",
            "-p",
            f"rate_factor:={float(args.factor)}",
            "-p",
            f"duration_s:={total_s * args.factor}",
            "-p",
            "wait_for_subscribers:=1",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    rss, phase, received = [], "before", None
    try:
        for line in sub.stdout:
            if line.startswith("BLOCKED"):
                phase = "blocked"
            elif line.startswith("UNBLOCKED"):
                phase = "after"
            elif line.startswith("RSS "):
                rss.append((phase, float(line.split()[1])))
            elif line.startswith("RECEIVED"):
                received = int(line.split()[1])
        sub.wait(60)
    finally:
        for p in (sim, sub):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)
        shutil.rmtree(work, ignore_errors=True)
    before = [m for ph, m in rss if ph == "before"]
    blocked = [m for ph, m in rss if ph == "blocked"]
    published = int(total_s * args.factor * FS / N)
    b0 = before[-1] if before else float("nan")
    top = max(blocked, default=float("nan"))
    print(
        f"  blocked consumer ({args.factor:g}x real time, callbacks blocked {args.stop:g} s): RSS before "
        f"{b0:.1f} MB, max while blocked {top:.1f} MB (+{top - b0:.1f}); received {received} of "
        f"{3 * published} chunks"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", default="stop", choices=("stop", "blocked", "all"))
    ap.add_argument("--stop", type=float, default=60.0, help="seconds the consumer is stopped/blocked")
    ap.add_argument("--before", type=float, default=10.0, help="streaming seconds before the stop")
    ap.add_argument("--after", type=float, default=20.0, help="streaming seconds after SIGCONT")
    ap.add_argument("--factor", type=float, default=10.0, help="part blocked: stream speed")
    ap.add_argument("--keep", action="store_true", help="keep the bag and summaries")
    ap.add_argument("--role", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == "blocked":
        return role_blocked(args.stop)
    env = safe_env()
    if args.part in ("blocked", "all"):
        load = os.getloadavg()
        print(f"bench_backlog (blocked): load average before {load[0]:.2f} {load[1]:.2f}", flush=True)
        part_blocked(args, env)
        if args.part == "blocked":
            return 0
    work = Path(tempfile.mkdtemp(prefix="rollnoise-bench-backlog-"))
    env["ROLLNOISE_CACHE"] = str(work / "cache")
    out, summary = work / "bag", work / "summary.json"
    duration = args.before + args.stop + args.after
    load = os.getloadavg()
    print(
        f"bench_backlog: recorder stopped for {args.stop:g} s after {args.before:g} s, {duration:g} s "
        f"at real time; load average before {load[0]:.2f} {load[1]:.2f} ({os.cpu_count()} CPUs)",
        flush=True,
    )
    up, lines, streaming = start_up(
        ["--duration", str(duration), "--out", str(out), "--json", str(summary)], env
    )
    samples: list[tuple[float, str, dict[str, float]]] = []  # (t, phase, {role: MB})
    phase = "before"
    try:
        if not streaming.wait(120):
            raise RuntimeError("the stream did not start:\n" + "\n".join(lines[-30:]))
        t0 = time.monotonic()
        roles = tree(up.pid)
        stopped = False
        while up.poll() is None:
            t = time.monotonic() - t0
            roles.update(tree(up.pid))
            if not stopped and t >= args.before and "record" in roles:
                os.kill(roles["record"], signal.SIGSTOP)
                stopped, phase = True, "stopped"
            if phase == "stopped" and t >= args.before + args.stop:
                os.kill(roles["record"], signal.SIGCONT)
                phase = "after"
            samples.append((t, phase, {r: m for r, pid in roles.items() if (m := rss_mb(pid)) is not None}))
            time.sleep(1.0 - (time.monotonic() - t0) % 1.0)
        up.wait(60)
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait(10)
    text = "\n".join(lines)
    print(f"  up exit code {up.returncode}", flush=True)

    def stat(role, ph, f=max):
        vals = [s[role] for _, p, s in samples if p == ph and role in s]
        return f(vals) if vals else None

    def fmt(x):
        return "-" if x is None else f"{x:.1f}"

    print("  RSS [MB]        before   stopped(max)  after(max)   end")
    for role in ("up", "simulator", "spectra", "record", "preparer"):
        end = next((s[role] for _, _, s in reversed(samples) if role in s), None)
        before = stat(role, "before", lambda v: v[-1])
        stopped, after = fmt(stat(role, "stopped")), fmt(stat(role, "after"))
        print(f"  {role:12s} {fmt(before):>9s} {stopped:>13s} {after:>11s} {fmt(end):>7s}")
    from rollnoise_ros import topics as T

    s = json.loads(summary.read_text()) if summary.is_file() else {}
    published = s.get("chunks_per_topic")
    try:
        from rollnoise_ros.bag import open_bag

        r = open_bag(out)
        import numpy as np
        from rclpy.serialization import deserialize_message

        from rollnoise_interfaces.msg import VibrationChunk

        gaps = {}
        counts = {}
        for spec in T.channels(1):
            idx = np.array(
                [
                    deserialize_message(m.data, VibrationChunk).first_sample_index
                    for m in r.messages([T.absolute(spec.topic)])
                ],
                dtype=np.int64,
            )
            counts[T.absolute(spec.topic)] = idx.size
            gaps[T.absolute(spec.topic)] = int(np.count_nonzero(np.diff(idx) != N))
        print(
            f"  arrived: {published} chunks published per topic; in the bag "
            + ", ".join(f"{t.rsplit('/', 1)[1]} {n}" for t, n in counts.items())
            + f"; missing {max(published - n for n in counts.values()) if published else '?'} per topic; "
            f"index gaps {max(gaps.values())} per topic"
        )
    except Exception as exc:  # report what there is
        print(f"  bag not readable: {exc}")
    rec_lost = s.get("record_lost_messages", "n/a (not counted)")
    print(
        f"  reported: up lost chunks {s.get('lost_chunks')}, recorder lost messages {rec_lost}, "
        f"spectra gaps {s.get('spectra_gaps')}, spectra lost chunks {s.get('spectra_lost_chunks', 'n/a')}"
    )
    for line in text.splitlines():
        if "behind" in line or "lost" in line.lower() and "[record]" in line:
            print(f"  log: {line[:200]}")
            break
    if args.keep:
        print(f"  kept in {work}")
    else:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(env["ROS_LOG_DIR"], ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
