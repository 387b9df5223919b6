"""Shared helpers of the ROS tests: network-safe environment, processes, synthetic data.

``setup_env()`` (called by conftest.py when pytest starts, before rclpy is
imported) sets, for the pytest process and so for every child process:

* ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (no discovery traffic off this machine),
* a private ROS_DOMAIN_ID for this test run (derived from the pid, 1..101
  without commonly used ids; override with ROLLNOISE_TEST_DOMAIN_ID),
* TMPDIR and ROS_LOG_DIR in a temporary directory of this process (removed at exit),
* no RMW_IMPLEMENTATION / ROS_LOCALHOST_ONLY / ROS_STATIC_PEERS / Fast DDS profile,
* ROLLNOISE_CACHE (rail tables) in a temporary directory shared by the session
  (tests/conftest.py sets it; a fallback here),
* this venv's bin/ first on PATH (the `ros2 run` wrappers use `/usr/bin/env python3`)
  and AMENT_PREFIX_PATH with this venv.
"""

from __future__ import annotations

import atexit
import os
import pickle
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
NS = "/rollnoise"  # the nodes' default namespace (rollnoise_ros.topics.DEFAULT_NAMESPACE)
SCENARIO = f"{NS}/scenario"
SPECTRA = f"{NS}/spectra"


def topic(channel: str) -> str:
    """Full topic of a published channel in the default namespace."""
    return f"{NS}/{channel}"


#: the chunk topics of a single-wheelset scenario
CHUNK_TOPICS = [
    topic(f"wheelset_0/{q}")
    for q in ("contact_force", "rail_acceleration", "wheel_acceleration", "axlebox_acceleration")
]
_COMMON_DOMAIN_IDS = {0, 1, 2, 7, 10, 42, 51, 69, 77, 88, 99, 100, 101}
DOMAIN_IDS = [d for d in range(1, 102) if d not in _COMMON_DOMAIN_IDS]


def _worker() -> int:
    """Number of this pytest-xdist worker (gw0 -> 0, gw1 -> 1, ...), 0 without xdist."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "")
    return int(name[2:]) if name.startswith("gw") else 0


def _domain_id() -> int:
    """A private ROS domain: ROLLNOISE_TEST_DOMAIN_ID (plus the xdist worker number), else one
    drawn from the run (xdist's run id, or this process) and offset by the worker number, so
    that the parallel workers of one run never share a domain."""
    forced = os.environ.get("ROLLNOISE_TEST_DOMAIN_ID")
    if forced:
        return int(forced) + _worker()
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    base = int(run[:8], 16) if run else os.getpid()
    return DOMAIN_IDS[(base + _worker()) % len(DOMAIN_IDS)]


def setup_env() -> dict:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if os.environ.get("_ROLLNOISE_TEST_ENV") and os.environ.get("_ROLLNOISE_TEST_WORKER", "") == worker:
        return dict(os.environ)  # already done (by this process or a parent of the same worker)
    env = os.environ
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(_domain_id())
    # one temporary tree per worker, removed at its exit: the ROS logs and, through TMPDIR,
    # what the started processes leave there (a SIGKILLed `rollnoise up` cannot remove its own)
    root = tempfile.mkdtemp(prefix="rollnoise-rostest-")
    atexit.register(shutil.rmtree, root, True)
    env["TMPDIR"] = root
    env["ROS_LOG_DIR"] = os.path.join(root, "roslog")
    os.mkdir(env["ROS_LOG_DIR"])
    for var in (
        "RMW_IMPLEMENTATION",
        "ROS_LOCALHOST_ONLY",
        "ROS_STATIC_PEERS",
        "FASTRTPS_DEFAULT_PROFILES_FILE",
        "FASTDDS_DEFAULT_PROFILES_FILE",
    ):
        env.pop(var, None)
    bindir = str(Path(sys.executable).parent)
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    prefix = sys.prefix
    ament = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if prefix not in ament:
        env["AMENT_PREFIX_PATH"] = os.pathsep.join([prefix] + ament)
    if not env.get("ROLLNOISE_CACHE"):  # tests/conftest.py normally sets a session one
        cache = tempfile.mkdtemp(prefix="rollnoise-test-cache-")
        atexit.register(shutil.rmtree, cache, True)
        env["ROLLNOISE_CACHE"] = cache
    env["PYTHONUNBUFFERED"] = "1"
    env["_ROLLNOISE_TEST_ENV"] = str(os.getpid())
    env["_ROLLNOISE_TEST_WORKER"] = worker
    return dict(env)


# ----------------------------------------------------------------- synthetic data
FS = 25600.0
T0_NS = 1_700_000_000_000_000_000  # stamp of sample 0


def chunk_values(seed: int, stream: int, chunk_idx: int, n_channels: int, n: int) -> np.ndarray:
    """Deterministic test signal of one chunk, shape (n_channels, n), float64."""
    rng = np.random.default_rng([seed, stream, chunk_idx])
    k = chunk_idx * n + np.arange(n)
    t = k / FS
    out = np.empty((n_channels, n))
    for c in range(n_channels):
        out[c] = np.sin(2 * np.pi * (50.3 + 17 * c) * t + stream) + 0.1 * rng.standard_normal(n)
    return out


def expected_signal(seed, stream, n_chunks, n_channels, n, first_chunk=0) -> np.ndarray:
    return np.concatenate(
        [chunk_values(seed, stream, i, n_channels, n) for i in range(first_chunk, first_chunk + n_chunks)],
        axis=1,
    )


def same_samples(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal within 1e-3 of the peak: a run repeats bit for bit on one CPU type, but the
    sample bag was recorded on one machine and is read on many, and the engine's reductions
    are vectorised with the host's SIMD width. On a CPU with AVX-512 the bag's 4 s differ from
    a fresh run by up to 2.2e-4 of the peak (rail acceleration; 1.4e-5 contact force), more
    than last bits; where it grows is not yet found. An engine change moves them by more."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= 1e-3 * np.max(np.abs(b))))


def same_json(a, b, rel: float = 1e-12) -> bool:
    """Nested JSON values equal, floats within ``rel`` (last-bit differences between CPUs)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_json(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_json(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, (int, float)) and isinstance(b, (int, float)) and abs(a - b) <= rel * abs(b)
    return a == b


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a = np.ascontiguousarray(a, np.float64)
    b = np.ascontiguousarray(b, np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


# ----------------------------------------------------------------- processes
class Proc:
    """A child process with its merged stdout/stderr collected line by line."""

    def __init__(self, args, name="proc", cwd=None, env=None):
        self.name = name
        self.args = [str(a) for a in args]
        self.lines: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        self.p = subprocess.Popen(
            self.args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            cwd=cwd,
            env=env or dict(os.environ),
            start_new_session=True,
        )
        self._t = threading.Thread(target=self._pump, daemon=True)
        self._t.start()

    def _pump(self):
        for line in self.p.stdout:
            self.lines.append(line.rstrip("\n"))
            self._q.put(line)

    def wait_for(self, pattern: str, timeout: float = 30.0) -> re.Match:
        """Wait until a line matches ``pattern`` (regex); returns the match."""
        rx = re.compile(pattern)
        for line in list(self.lines):
            m = rx.search(line)
            if m:
                return m
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(
                    f"{self.name}: no line matching {pattern!r} in {timeout} s:\n" + self.output()
                )
            try:
                line = self._q.get(timeout=min(remaining, 0.2))
            except queue.Empty:
                if self.p.poll() is not None and self._q.empty():
                    self._t.join(1)
                    for line2 in self.lines:
                        m = rx.search(line2)
                        if m:
                            return m
                    raise AssertionError(
                        f"{self.name} exited ({self.p.returncode}) before printing {pattern!r}:\n"
                        + self.output()
                    ) from None
                continue
            m = rx.search(line)
            if m:
                return m

    def signal(self, sig=signal.SIGINT):
        if self.p.poll() is None:
            self.p.send_signal(sig)

    def wait(self, timeout: float = 30.0) -> int:
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"{self.name} did not exit within {timeout} s:\n" + self.output()) from None
        self._t.join(2)
        return rc

    def kill(self):
        if self.p.poll() is None:
            try:
                os.killpg(self.p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.p.wait(10)

    def output(self) -> str:
        return "\n".join(self.lines)


def py(*args) -> list[str]:
    return [sys.executable, *map(str, args)]


def publisher_args(
    topics,
    n,
    rate=200.0,
    seed=1,
    channels=1,
    samples=1024,
    first_chunk=0,
    scenario=True,
    wait_subs=1,
    linger=0.5,
    extra=(),
):
    return py(
        HERE / "proc_pub.py",
        "--topics",
        ",".join(topics),
        "--n",
        n,
        "--rate",
        rate,
        "--seed",
        seed,
        "--channels",
        channels,
        "--samples",
        samples,
        "--first-chunk",
        first_chunk,
        "--wait-subs",
        wait_subs,
        "--linger",
        linger,
        *(["--scenario"] if scenario else []),
        *extra,
    )


# ----------------------------------------------------------------- executables
def bindir() -> Path:
    return Path(sys.executable).parent


def ros2run_resolve(package: str, executable: str) -> Path:
    """Find ``executable`` of ``package`` by the rule ``ros2 run`` uses.

    ament_index_python.get_package_prefix(package) (first AMENT_PREFIX_PATH entry
    with the package marker), then a recursive walk of <prefix>/lib/<package>/
    (skipping dot-directories) for executable files whose basename matches.
    Exactly one match is required.
    """
    from ament_index_python.packages import get_package_prefix

    base = Path(get_package_prefix(package)) / "lib" / package
    found = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = [d for d in dirnames if not d.startswith(".")]
        for f in filenames:
            full = Path(dirpath) / f
            if os.access(full, os.X_OK) and f == executable:
                found.append(full)
    if len(found) != 1:
        raise LookupError(f"{len(found)} executables {executable!r} in {base}: {found}")
    return found[0]


# ----------------------------------------------------------------- bag checks
def read_with_rosbags(bag: Path):
    """{topic: [(log_time, publish_time?, msg)]} via rosbags AnyReader (types from the bag)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = {}
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conns = {c.topic: c for c in r.connections}
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
        hashes = {c.topic: c.digest for c in r.connections}
        types = {c.topic: c.msgtype for c in r.connections}
        counts = {c.topic: c.msgcount for c in r.connections}
        rihs = {}
        for topic, c in conns.items():
            try:
                rihs[topic] = r.typestore.hash_rihs01(c.msgtype)
            except Exception:
                rihs[topic] = None
    return out, {"hashes": hashes, "types": types, "counts": counts, "rihs01": rihs}


def read_with_mcap_ros2(mcap_file: Path):
    """{topic: [(log_time, publish_time, decoded)]} via mcap + mcap_ros2 (schema from the file)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {}
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((message.log_time, message.publish_time, decoded))
    return out, header, summary


def read_with_rclpy(mcap_file: Path):
    """{topic: [msg]} via the raw mcap reader + rclpy.serialization.deserialize_message."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from rollnoise_ros.nodes.base import import_message_class

    out = {}
    with open(mcap_file, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            cls = import_message_class(schema.name)
            out.setdefault(channel.topic, []).append(deserialize_message(message.data, cls))
    return out


def assert_chunks(msgs, seed, stream, n_chunks, channels, samples, get=lambda m: m, first_chunk=0):
    """Check a list of decoded VibrationChunks: contiguous indices, stamps, bit-exact data."""
    assert len(msgs) == n_chunks, f"{len(msgs)} chunks, expected {n_chunks}"
    idx = np.array([int(get(m).first_sample_index) for m in msgs])
    assert np.array_equal(idx, (first_chunk + np.arange(n_chunks)) * samples), idx[:10]
    from rollnoise_ros.convert import sample_time_ns

    for k, m in enumerate(msgs):
        m = get(m)
        assert int(m.samples_per_channel) == samples
        assert list(m.channel_names) == [f"ch{c}" for c in range(channels)]
        assert float(m.fs_hz) == FS
        stamp = int(m.header.stamp.sec) * 10**9 + int(m.header.stamp.nanosec)
        assert stamp == sample_time_ns(T0_NS, (first_chunk + k) * samples, FS)
    data = np.concatenate(
        [np.asarray(get(m).data, dtype=np.float64).reshape(channels, samples) for m in msgs], axis=1
    )
    assert same_bits(data, expected_signal(seed, stream, n_chunks, channels, samples, first_chunk))


# ----------------------------------------------------------------- rollnoise nodes
def exe(name: str) -> Path:
    """An installed node executable, found by the `ros2 run` rule."""
    return ros2run_resolve("rollnoise_ros", name)


def ros_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(f"'{x}'" for x in v) + "]"
    return str(v)


def node_cmd(name: str, namespace: str | None = None, **params) -> list:
    """``lib/rollnoise_ros/<name> --ros-args [-r __ns:=namespace] -p k:=v ...``"""
    args = [exe(name)]
    if params or namespace:
        args.append("--ros-args")
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        for k, v in params.items():
            args += ["-p", f"{k}:={ros_value(v)}"]
    return args


def _in_a_new_process(name: str, *args, **kwargs):
    """``name(*args, **kwargs)`` of this module, run in a new Python process, as a node is.

    The reference runs are computed in a fresh process because a long-lived one (this test
    process, after many other scenarios) was measured to differ from fresh processes in the
    last bits (about 1e-14 relative), while fresh processes that load the compiled kernels
    from numba's cache agree bit for bit (rollnoise_core.warmup, docs/engine.md §2.1)."""
    with tempfile.TemporaryDirectory(prefix="rollnoise-direct-") as d:
        inp, out = Path(d) / "in.pkl", Path(d) / "out.pkl"
        inp.write_bytes(pickle.dumps((name, args, kwargs)))
        code = (
            "import pickle, sys; sys.path.insert(0, sys.argv[3]); import ros_helpers as H; "
            "f, a, k = pickle.loads(open(sys.argv[1], 'rb').read()); "
            "open(sys.argv[2], 'wb').write(pickle.dumps(getattr(H, f)(*a, **k)))"
        )
        here = str(Path(__file__).resolve().parent)
        subprocess.run(
            [sys.executable, "-P", "-c", code, str(inp), str(out), here], check=True, env=dict(os.environ)
        )
        return pickle.loads(out.read_bytes())


def direct_run(*args, **kwargs):
    """What the simulator node must publish (:func:`_direct_run_here`), in a new process."""
    return _in_a_new_process("_direct_run_here", *args, **kwargs)


def direct_streams(*args, **kwargs):
    """Every published channel of a scenario (:func:`_direct_streams_here`), in a new process."""
    return _in_a_new_process("_direct_streams_here", *args, **kwargs)


def _direct_run_here(
    n_chunks: int,
    case="stiff-300",
    seed=0,
    fs=FS,
    chunk=1024,
    change_at=None,
    change=None,
    train="wheelset",
    **overrides,
):
    """What the simulator node must publish: rollnoise_core run directly, REP-103 signs applied,
    keyed by channel name (``wheelset_<k>/<quantity>``).

    ``change_at`` (chunk index) and ``change`` (from_parameters kwargs) apply a runtime
    change before that chunk, as the node does. Returns ({channel: samples}, valid_from).
    """
    from rollnoise_core.scenario import from_parameters
    from rollnoise_core.timedomain import Simulator
    from rollnoise_core.train import preset
    from rollnoise_ros import topics as T

    def make(**kw):
        s = from_parameters(case, **kw)
        if train == "wheelset":
            return s
        return s.replace(train=preset(train, wheel=s.wheel, preload_n=s.preload_n))

    scenario = make(**overrides)
    sim = Simulator(scenario, fs_hz=fs, seed=seed)
    channels = T.channels(len(scenario.wheelsets))
    rows = {c.name: [] for c in channels}
    valid_from = None
    for k in range(n_chunks):
        if change_at is not None and k == change_at:
            valid_from = sim.set_scenario(make(**{**overrides, **change}))
        c = sim.advance(chunk).chunk
        for spec in channels:
            rows[spec.name].append(spec.quantity.sign * c[spec.core_channel])
    return {k: np.concatenate(v) for k, v in rows.items()}, valid_from


def _direct_streams_here(scenario, n_chunks: int, seed=0, fs=FS, chunk=1024):
    """What the simulator node publishes for ``scenario`` (trains, trackside sensors,
    measurements): a direct run, stepped as the node steps it, REP-103 signs applied.

    Returns ({channel: samples}, {stream channel: first sample index}, positions) with
    ``positions[k]`` the track positions of the wheelsets at chunk k's first sample.
    """
    from rollnoise_core.timedomain import Simulator
    from rollnoise_ros import topics as T

    sim = Simulator(scenario, fs_hz=fs, seed=seed)
    channels = T.scenario_channels(scenario)
    rows = {c.name: [] for c in channels}
    first = {}
    positions = []
    for _ in range(n_chunks):
        span = sim.advance(chunk)
        c, streams = span.chunk, span.streams
        positions.append(span.positions_m)
        for spec in channels:
            src = streams.get(spec.stream) if spec.stream else c
            if src is not None:
                first.setdefault(spec.name, src.first_sample_index)
                rows[spec.name].append(spec.quantity.sign * src[spec.core_channel])
    return {k: np.concatenate(v) for k, v in rows.items() if v}, first, np.array(positions)


def direct_monitor(*args, **kwargs):
    """Ground truth and reference detections of a scenario (:func:`_direct_monitor_here`), in a
    new process."""
    return _in_a_new_process("_direct_monitor_here", *args, **kwargs)


def _direct_monitor_here(scenario, n_chunks: int, seed=0, fs=FS, chunk=1024):
    """The ground-truth events a simulator node publishes for ``scenario`` (those of the
    published samples) and the detections of ``monitoring.Monitor`` on its channels, as
    ``to_dict`` lists: what ``rollnoise simulate`` writes."""
    from rollnoise_core.monitoring import Monitor
    from rollnoise_core.timedomain import Simulator

    sim = Simulator(scenario, fs_hz=fs, seed=seed)
    monitor = Monitor.for_simulator(sim)
    events, found = [], []
    for _ in range(n_chunks):
        span = sim.advance(chunk)
        events += span.events
        found += monitor.push(span.chunk, span.streams)
    end = n_chunks * chunk
    return [e.to_dict() for e in events if e.sample_index < end], [d.to_dict() for d in found]


def direct_microphone(*args, **kwargs):
    """The microphone's pressure channels (:func:`_direct_microphone_here`), in a new process."""
    return _in_a_new_process("_direct_microphone_here", *args, **kwargs)


def _direct_microphone_here(case, n_chunks: int, x_m, window_m, rails=2, seed=0, fs=FS, chunk=1024):
    """What the simulator node publishes with ``microphone:=true``: {channel: samples} [Pa],
    the first sample index, and the simulator's start position."""
    from rollnoise_core import scenario as sc
    from rollnoise_core.microphone import MicrophonePosition, start_position
    from rollnoise_core.runs import MicrophoneStream
    from rollnoise_core.seenwheels import default_x_start
    from rollnoise_core.sensorreach import for_scenario
    from rollnoise_core.timedomain import DEFAULT_RAMP_S, Simulator

    s = sc.case(case)
    pos = MicrophonePosition(x_m)
    x0 = min(
        default_x_start(s, DEFAULT_RAMP_S, for_scenario(s)), start_position(s, pos, window_m, DEFAULT_RAMP_S)
    )
    sim = Simulator(s, fs_hz=fs, seed=seed, x_start_m=x0)
    mic = MicrophoneStream(sim, pos, rails, window_m=window_m)
    parts = [p for _ in range(n_chunks) for p in mic.push(sim.advance(chunk).chunk)]
    return {n: np.concatenate([p[n] for p in parts]) for n in mic.names}, parts[0].first_sample_index, x0


class RosNode:
    """rclpy in the test process: ``with RosNode('name') as rn: rn.node ...; rn.spin_until(f)``."""

    def __init__(self, name: str):
        self.name = name

    def __enter__(self):
        import rclpy

        rclpy.init()
        self.node = rclpy.create_node(self.name)
        return self

    def spin_until(self, cond, timeout=30.0, what="condition"):
        import rclpy

        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def spin_for(self, seconds: float):
        import rclpy

        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def call(self, client, request, timeout=30.0):
        import rclpy

        assert client.wait_for_service(timeout_sec=timeout), "service not available"
        fut = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not fut.done():
            if time.monotonic() > deadline:
                raise AssertionError("service call timed out")
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return fut.result()

    def __exit__(self, *exc):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown()


class ChunkCollector:
    """Collects VibrationChunks per topic (numpy copies, indices, stamps) and Scenarios."""

    def __init__(self, node, topics, scenario=True, qos_kind="chunk_consumer"):
        from rollnoise_interfaces.msg import Scenario, VibrationChunk
        from rollnoise_ros import topics as T
        from rollnoise_ros.convert import msg_to_arrays

        self.chunks = {t: [] for t in topics}
        self.scenarios = []

        def cb_for(t):
            def cb(msg):
                c = msg_to_arrays(msg)
                self.chunks[t].append(c._replace(data=c.data.copy()))

            return cb

        self.subs = [node.create_subscription(VibrationChunk, t, cb_for(t), T.qos(qos_kind)) for t in topics]
        if scenario:
            self.subs.append(
                node.create_subscription(Scenario, SCENARIO, self.scenarios.append, T.qos("scenario"))
            )

    def count(self, topic=None) -> int:
        if topic:
            return len(self.chunks[topic])
        return min(len(v) for v in self.chunks.values())

    def indices(self, topic) -> np.ndarray:
        return np.array([c.first_sample_index for c in self.chunks[topic]], dtype=np.int64)

    def signal(self, topic) -> np.ndarray:
        return np.concatenate([c.data[0] for c in self.chunks[topic]])


def assert_contiguous(indices, chunk=1024, first=0):
    idx = np.asarray(indices, dtype=np.int64)
    assert idx.size and idx[0] == first, idx[:5]
    assert np.array_equal(np.diff(idx), np.full(idx.size - 1, chunk)), np.nonzero(np.diff(idx) != chunk)


def bag_chunks(bag: Path):
    """{topic: [VibrationChunk/Scenario]} of a bag, read with the project's reader + rclpy."""
    from rclpy.serialization import deserialize_message

    from rollnoise_ros.bag import open_bag
    from rollnoise_ros.nodes.base import import_message_class

    r = open_bag(bag)
    out = {}
    for m in r.messages():
        cls = import_message_class(r.topics[m.topic].type)
        out.setdefault(m.topic, []).append(deserialize_message(m.data, cls))
    return out
