"""``rollnoise up``: simulator, spectra and record together, then a summary and a PNG.

    rollnoise up                                   # stiff-300, 10 s at real time into bags/
    rollnoise up --case soft-200 --duration 30 --out bags/soft200
    rollnoise up --pacing max --duration 60        # as fast as the recorder takes it
    rollnoise up --scenario examples/coach.yaml    # a coach passing trackside sensors
    rollnoise up --scenario examples/wheel-flat.yaml --duration 2   # a defect, and the detector
    rollnoise up --microphone 60 --duration 2      # also the pressure at a pass-by microphone

The scenario is ``--case`` with ``--train``, or a scenario file (``--scenario``). The nodes
run as processes of their own (``python -m rollnoise_ros.nodes.<node>``;
on this project's 2-core machine that holds real-time pace better than one
process, whose nodes share one GIL, see docs/ROS.md). The launcher itself
does not use ROS. Order:

1. the recorder (every channel topic of the scenario: wheelsets, trackside sensors and
   measurements; the latched scenario, ``/tf``, ``/tf_static`` and the spectra;
   ``--no-record-spectra`` leaves the spectra out; with defects the ``ground_truth``, with the
   detector its ``detections``), the spectra node (``--spectra-channels``, default wheelset
   0's) and, with ``--detector`` (default: when the scenario has defects or support faults),
   the detector node (the wheel loads of the scenario's WILD site, every wheelset's axle box,
   the rail displacements of 3 or more other trackside sensors) start;
2. the simulator starts and waits until all of them subscribed to their chunk topics,
   then streams ``--duration`` simulated seconds (0 = until Ctrl-C);
3. at the end (or at Ctrl-C: the first one stops the stream, further ones are
   ignored until the bag is closed) the simulator waits until its reliable
   subscribers acknowledged every chunk, then spectra, detector and record are
   stopped with SIGINT; they take what already arrived and write the final
   spectra, the detections and close the bag;
4. the summary (:mod:`rollnoise_ros.report`: messages, samples, real-time
   factor, late and lost chunks per topic, spectra per channel, ground truth and
   detections, discovery range, bag path) is printed (``--json``: also as JSON,
   ``-`` = stdout, the text then goes to stderr) and the final measured
   1/3-octave spectra are plotted against the FD prediction, with the wheel's
   rigid mass unless ``--no-fd-rigid-mass`` (``--png``, default ``<out>.png``).

Network: like every rollnoise entry point it keeps discovery on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless you set the variable.
"""

from __future__ import annotations

import argparse
import collections
import importlib
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

from rollnoise_core import fileio, options, scenario_file, validate
from rollnoise_core.scenario import from_parameters
from rollnoise_ros import report, rosenv
from rollnoise_ros import topics as T
from rollnoise_ros.pacing import PACINGS

PROG = "rollnoise up"
STOP_TIMEOUT_S = 30.0
CRASH_SIGNALS = (signal.SIGSEGV, signal.SIGBUS, signal.SIGFPE, signal.SIGILL, signal.SIGABRT)  # dumped
STACK_WAIT_S = 2.0  # for a node that did not stop: how long its stack dump (SIGUSR1) may take
LINES_KEPT = 2000  # output lines kept per node (for the error report; all are echoed with --verbose)


def add_parser(sub) -> None:
    sp = sub.add_parser(
        "up", help="run simulator + spectra + record (ROS 2), print a summary, plot the spectra"
    )
    options.add_arguments(
        sp,
        ["case", "speed_kmh", "pad_stiffness_npm", "roughness_offset_db", "train"],
        aliases={"pad_stiffness_npm": ["--pad-stiffness"]},
        case=None,
        train=None,
    )
    sp.add_argument(
        "--scenario",
        metavar="FILE",
        default=None,
        help="YAML scenario file (train, trackside sensors, measurements) instead of --case and --train",
    )
    options.add_arguments(
        sp, ["seed", "duration_s", "fs_hz", "chunk_size", "threads"], aliases={"duration_s": ["--duration"]}
    )
    sp.add_argument(
        "--out", default=None, help="bag directory to create (default bags/rollnoise_<UTC date_time>)"
    )
    sp.add_argument(
        "--foxglove",
        nargs="?",
        type=int,
        const=8765,
        default=None,
        metavar="PORT",
        help="also serve every topic live over the Foxglove WebSocket protocol (default port 8765)",
    )
    sp.add_argument(
        "--foxglove-host",
        default="127.0.0.1",
        help="address the live view binds to (default 127.0.0.1: this machine only)",
    )
    sp.add_argument(
        "--max-bag-duration-s",
        type=float,
        default=0.0,
        dest="max_bag_duration_s",
        help="split the bag into MCAP files of at most this duration [s], as rosbag2 (default 0: one file)",
    )
    sp.add_argument(
        "--max-bag-size-mb",
        type=float,
        default=0.0,
        dest="max_bag_size_mb",
        help="split the bag into MCAP files of about this size [MB] (default 0: no limit)",
    )
    sp.add_argument(
        "--pacing",
        default="realtime",
        choices=PACINGS,
        help="realtime (default), factor (--rate-factor x real time) or max",
    )
    sp.add_argument(
        "--rate-factor",
        type=float,
        default=1.0,
        dest="rate_factor",
        help="speed-up for --pacing factor (default 1)",
    )
    sp.add_argument("--nperseg", type=int, default=4096, help="Welch segment length (default 4096)")
    sp.add_argument(
        "--averaging",
        default="block",
        choices=("block", "exponential"),
        help="spectra averaging (default block)",
    )
    sp.add_argument(
        "--fd-model",
        default="paper",
        choices=("paper", "extended"),
        dest="fd_model",
        help="FD prediction the spectra are compared with (default paper)",
    )
    sp.add_argument(
        "--fd-rigid-mass",
        action=argparse.BooleanOptionalAction,
        default=True,
        dest="fd_rigid_mass",
        help="include the wheel's rigid mass in the FD prediction, as the time-domain wheel has it "
        "(default; --no-fd-rigid-mass: the paper's wheel, up to 40 dB off at 50 Hz)",
    )
    sp.add_argument(
        "--spectra-channels",
        default=",".join(T.WHEELSET0),
        dest="spectra_channels",
        help="comma-separated channels for the spectra node, or 'all' (default wheelset 0's)",
    )
    sp.add_argument(
        "--record-spectra",
        action=argparse.BooleanOptionalAction,
        default=True,
        dest="record_spectra",
        help="record the spectra topic too (default; --no-record-spectra: chunks and scenario only)",
    )
    sp.add_argument(
        "--detector",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run the detector node (wheel flats at the scenario's WILD site, corrugation from every "
        "axle box, voided sleepers under 3 or more rail displacement sensors) and record its "
        "detections (default: when the scenario has defects or support faults)",
    )
    sp.add_argument(
        "--microphone",
        type=float,
        default=None,
        metavar="X_M",
        help="also stream and record a virtual microphone at this track position [m] (7.5 m from "
        "the track centre, 1.2 m above the rail head; the far rail is a second simulator)",
    )
    sp.add_argument("--png", default=None, help="spectra figure (default <out>.png)")
    sp.add_argument(
        "--json", metavar="FILE", default=None, help="also write the summary as JSON to FILE ('-': stdout)"
    )
    sp.add_argument("--verbose", action="store_true", help="show every log line of the nodes")
    sp.set_defaults(func=cmd_up)


# ---------------------------------------------------------------------------------- checks
def check_args(a) -> None:
    """Validate everything before any process starts (ValueError with one line)."""
    for name in ("chunk_size", "fs_hz", "seed", "duration_s", "speed_kmh", "pad_stiffness_npm", "threads"):
        options.check(name, getattr(a, name))
    for name in ("case", "train", "roughness_offset_db"):
        if getattr(a, name) is not None:  # None: not given (the case's, or the scenario file's)
            options.check(name, getattr(a, name))
    if a.scenario is not None:
        for opt, value in (("--case", a.case), ("--train", a.train)):
            if value is not None:
                raise ValueError(f"{opt} = {value!r}: cannot be combined with --scenario (the file says it)")
    a.case = "stiff-300" if a.case is None and a.scenario is None else a.case
    a.train = "wheelset" if a.train is None and a.scenario is None else a.train
    validate.in_range("--rate-factor", a.rate_factor, 0.01, 1000.0)
    validate.in_range("--max-bag-duration-s", a.max_bag_duration_s, 0.0, 1e7, "s")
    if a.foxglove is not None:
        validate.integer("--foxglove", a.foxglove, 0, 65535)
    validate.in_range("--max-bag-size-mb", a.max_bag_size_mb, 0.0, 1e7, "MB")
    validate.integer("--nperseg", a.nperseg, 16, 1 << 22)
    a.scenario_obj = run_scenario(a)
    out = Path(a.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(
            f"--out = {str(out)!r}: exists and is not an empty directory; choose a new bag directory"
        )
    fileio.check_output("--out", out, directory=True)
    fileio.check_output("--png", a.png if a.png else default_png(out))
    if a.json and a.json != "-":
        fileio.check_output("--json", a.json)
    if a.microphone is not None:
        validate.in_range("--microphone", a.microphone, -1e6, 1e6, "m")
    a.channels = T.scenario_channels(a.scenario_obj) + (
        T.MICROPHONE_CHANNELS if a.microphone is not None else ()
    )
    a.spectra_channels = spectra_channels(a.spectra_channels, a.scenario_obj, a.channels)
    if a.detector is None:
        a.detector = bool(a.scenario_obj.defects or a.scenario_obj.support_faults)
    from rollnoise_core.monitoring import displacement_channels, monitored_channels  # scipy: once checked

    a.wild_channels, a.axlebox_channels = monitored_channels(a.scenario_obj)
    a.displacement_channels = displacement_channels(a.scenario_obj)


def run_scenario(a):
    """The Scenario the simulator will run (ValueError with one line): the scenario file's, or
    the case's with --train; the runtime options on top, as the simulator node applies them."""
    if a.scenario is None:
        a.roughness_offset_db = -10.0 if a.roughness_offset_db is None else a.roughness_offset_db
        s = from_parameters(a.case, a.speed_kmh, a.pad_stiffness_npm, a.roughness_offset_db)
        if a.train == "wheelset":
            return s
        return s.with_train(a.train)
    base = scenario_file.load(a.scenario)
    return from_parameters("", a.speed_kmh, a.pad_stiffness_npm, a.roughness_offset_db, base=base)


def spectra_channels(text: str, scenario, channels=None) -> list[str]:
    """The ``--spectra-channels`` of a scenario's ``channels`` (default: its channels;
    ValueError naming the accepted ones)."""
    known = [c.name for c in (T.scenario_channels(scenario) if channels is None else channels)]
    names = known if text.strip() == "all" else [x.strip() for x in text.split(",") if x.strip()]
    for name in names or [""]:
        if name not in known:
            raise ValueError(
                f"--spectra-channels: {name!r} is not a channel of scenario {scenario.name!r}; "
                f"accepted: 'all' or some of {', '.join(known)}"
            )
    return names


def default_png(out) -> Path:
    """``<out>.png`` beside the bag directory."""
    out = Path(out).resolve()
    return out.with_name(out.name + ".png")


def check_ros() -> None:
    """The nodes' imports work (after rosenv.prepare: a bad RMW would kill `import rclpy`)."""
    for mod in ("rclpy", "rollnoise_interfaces.msg"):
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            raise ValueError(rosenv.ros_missing(exc)) from None


# ---------------------------------------------------------------------------------- processes
class Child:
    """A node process; its output is collected and (partly) echoed with a prefix.

    Each node runs in a session of its own (a Ctrl-C in the terminal reaches only the
    launcher, which stops the nodes in order) and is told to exit when the launcher dies
    (``ROLLNOISE_PARENT_PID``: the node asks for SIGTERM at its parent's death, see
    :func:`rollnoise_ros.nodes.base.exit_with_parent`), so no node outlives a killed launcher.
    Echoed lines go to ``echo`` (stdout, or stderr while stdout carries the JSON summary).
    """

    def __init__(self, name: str, args: list[str], verbose: bool, echo=sys.stdout):
        self.name = name
        self.lines: collections.deque[str] = collections.deque(maxlen=LINES_KEPT)
        self.p = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
            env=dict(os.environ, ROLLNOISE_PARENT_PID=str(os.getpid())),
        )
        self._verbose = verbose
        self._echo = echo
        self._t = threading.Thread(target=self._pump, daemon=True)
        self._t.start()

    def _pump(self):
        for line in self.p.stdout:
            line = line.rstrip("\n")
            self.lines.append(line)
            if self._verbose or "[WARN]" in line or "[ERROR]" in line or " error: " in line:
                print(f"[{self.name}] {line}", file=self._echo, flush=True)

    def running(self) -> bool:
        return self.p.poll() is None

    def stop(self, sig=signal.SIGINT):
        if self.running():
            self.p.send_signal(sig)

    def wait(self, timeout: float) -> int | None:
        """The exit code; None if the process had not exited after ``timeout`` [s]: it is then
        asked for its threads' stacks (SIGUSR1, rollnoise_ros.nodes.base) and killed."""
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.p.send_signal(signal.SIGUSR1)
            try:
                self.p.wait(STACK_WAIT_S)  # a node exits at SIGUSR1 only if it has no handler
            except subprocess.TimeoutExpired:
                pass
            self.p.kill()
            rc = None
            self.p.wait(10)
        self._t.join(2)
        return rc

    def stuck_at(self) -> str | None:
        """Where the process's main thread was when it last dumped its stacks: the innermost
        frame of the faulthandler block (``Thread 0x...`` or ``Current thread 0x...``, most
        recent call first) that runs a module's top level (below runpy's frames for ``-m``),
        or None."""
        blocks = []
        for line in self.lines:
            if line.startswith(("Thread 0x", "Current thread 0x")):
                blocks.append([])
            elif blocks and line.strip().startswith("File "):
                blocks[-1].append(line.strip())
        main = [b for b in blocks if any(f.endswith(" in <module>") for f in b)]
        return main[-1][0] if main else None

    def last_error(self) -> str | None:
        errs = [x for x in self.lines if " error: " in x or "[ERROR]" in x]
        return errs[-1] if errs else None

    def kill_group(self) -> None:
        """SIGKILL whatever is left of the node's process group."""
        try:
            os.killpg(self.p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def exit_text(rc: int | None) -> str:
    if rc is None:
        return "did not stop and was killed"
    if rc < 0:
        try:
            return f"exited with code {rc} (killed by {signal.Signals(-rc).name})"
        except ValueError:
            return f"exited with code {rc}"
    return f"exited with code {rc}"


def failure_line(name: str, rc: int | None, child: Child, out: Path, rcs: dict) -> str:
    """One line: which node died, how, and what to do about the bag."""
    from rollnoise_ros.bag import BagDamaged, BagError, BagMetadataError, open_bag

    text = f"{name} {exit_text(rc)}"
    err = child.last_error()
    if err and rc is not None and rc > 0:
        text += f" ({err.strip()})"
    crashed = rc is not None and -rc in CRASH_SIGNALS
    where = child.stuck_at() if rc is None or crashed else None  # the node's faulthandler dump
    if where:
        text += f" (it was at {where})"
    bag = shlex.quote(str(out))
    if not (out / "metadata.yaml").is_file() or rcs.get("record") != 0:
        return (
            f"{text}; the bag {out} was not closed (its last ~0.5 s may be missing): "
            f"recover it with: rollnoise-bag recover {bag}"
        )
    try:
        n = open_bag(out).message_count
    except (BagDamaged, BagMetadataError):  # what recover repairs
        return f"{text}; the bag {out} is not readable: try: rollnoise-bag recover {bag}"
    except BagError as exc:  # recover cannot help (a listed file missing, unreadable)
        return f"{text}; the bag {out} is not readable: {exc}"
    if name == "simulator":
        return (
            f"{text}; the stream ended there and the other nodes were stopped; the bag {out} is complete "
            f"up to that point ({n} messages; rollnoise-bag info {bag}); start again for a full run"
        )
    return (
        f"{text}; the stream was stopped; the bag {out} is complete up to there ({n} messages; "
        f"rollnoise-bag info {bag}), no spectra figure; start again for a full run"
    )


def _node(module: str, params: dict) -> list[str]:
    args = [sys.executable, "-P", "-m", f"rollnoise_ros.nodes.{module}", "--ros-args"]  # -P: installed code
    for k, v in params.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        elif isinstance(v, list):
            v = "[" + ",".join(f"'{x}'" for x in v) + "]"
        args += ["-p", f"{k}:={v}"]
    return args


def _f(x: float) -> str:
    """A float parameter value that ROS parses as a double."""
    return repr(float(x))


# ---------------------------------------------------------------------------------- main
def cmd_up(a) -> int:
    if a.out is None:
        a.out = "bags/rollnoise_" + datetime.now(timezone.utc).strftime("%Y%m%d_%H%M%S")
    check_args(a)
    rosenv.prepare("rollnoise")  # LOCALHOST unless set; RMW check; inherited by the nodes
    check_ros()
    out = Path(a.out).resolve()
    png = Path(a.png) if a.png else default_png(out)
    text = sys.stderr if a.json == "-" else sys.stdout  # the human-readable lines
    work = Path(tempfile.mkdtemp(prefix="rollnoise-up-"))
    sim_json, spec_json, rec_json = work / "simulator.json", work / "spectra.json", work / "record.json"
    det_json = work / "detector.json"
    chunk_topics = [c.topic for c in a.channels]
    rec_topics = chunk_topics + [T.SCENARIO_TOPIC, T.TF_TOPIC, T.TF_STATIC_TOPIC]
    rec_topics += [T.SPECTRA_TOPIC] if a.record_spectra else []
    rec_topics += [T.GROUND_TRUTH_TOPIC] if a.scenario_obj.defects or a.scenario_obj.support_faults else []
    rec_topics += [T.DETECTIONS_TOPIC] if a.detector else []
    detector_channels = (a.wild_channels + a.axlebox_channels + a.displacement_channels) if a.detector else ()
    consumers = ("spectra", "detector") if a.detector else ("spectra",)
    consumers += ("foxglove",) if a.foxglove is not None else ()

    stop_requested = []

    def on_signal(signum, frame):
        if not stop_requested:
            print(
                f"\n{PROG}: stopping (the bag is being closed; further Ctrl-C are ignored)",
                file=text,
                flush=True,
            )
        stop_requested.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    children: dict[str, Child] = {}
    t_wall = time.monotonic()
    try:
        children["record"] = Child(
            "record",
            _node(
                "record",
                {
                    "output": str(out),
                    "topics": rec_topics,
                    "discover_period": 0.2,
                    "summary_json": str(rec_json),
                    "max_bag_duration_s": _f(a.max_bag_duration_s),
                    "max_bag_size_mb": _f(a.max_bag_size_mb),
                },
            ),
            a.verbose,
            text,
        )
        children["spectra"] = Child(
            "spectra",
            _node(
                "spectra",
                {
                    "channels": a.spectra_channels,
                    "nperseg": a.nperseg,
                    "averaging": a.averaging,
                    "fd_model": a.fd_model,
                    "fd_rigid_mass": a.fd_rigid_mass,
                    "summary_json": str(spec_json),
                },
            ),
            a.verbose,
            text,
        )
        if a.detector:
            det = {"summary_json": str(det_json), "wait_for_subscribers": 1}  # 1: the recorder
            det["axlebox_channels"] = list(a.axlebox_channels)
            for key in ("wild_channels", "displacement_channels"):  # an empty list has no type
                if getattr(a, key):
                    det[key] = list(getattr(a, key))
            children["detector"] = Child(
                "detector",
                _node("detector", det),
                a.verbose,
                text,
            )
        if a.foxglove is not None:  # every topic of the namespace, /tf and /tf_static
            fox = {"port": a.foxglove, "host": a.foxglove_host, "discover_period": 0.2}
            children["foxglove"] = Child("foxglove", _node("foxglove", fox), a.verbose, text)
        sim_params = {"scenario_file": str(Path(a.scenario).resolve())} if a.scenario else {}
        if a.scenario is None:
            sim_params |= {"case": a.case, "train": a.train, "roughness_offset_db": _f(a.roughness_offset_db)}
        elif a.roughness_offset_db is not None:
            sim_params["roughness_offset_db"] = _f(a.roughness_offset_db)
        sim_params |= {
            "seed": a.seed,
            "fs_hz": _f(a.fs_hz),
            "chunk_size": a.chunk_size,
            "threads": a.threads,
            "pacing": a.pacing,
            "rate_factor": _f(a.rate_factor),
            "duration_s": _f(a.duration_s),
            # record on every chunk topic, spectra and detector on their channels
            "wait_for_subscribers": 1,
            "wait_for_subscriptions": len(chunk_topics) + len(a.spectra_channels) + len(detector_channels),
            "wait_for_tf_subscribers": 1,  # the recorder's /tf, /tf_static and ground_truth
            "summary_json": str(sim_json),
        }
        if a.microphone is not None:
            sim_params |= {"microphone": True, "microphone_x_m": _f(a.microphone)}
        if a.speed_kmh is not None:
            sim_params["speed_kmh"] = _f(a.speed_kmh)
        if a.pad_stiffness_npm is not None:
            sim_params["pad_stiffness_npm"] = _f(a.pad_stiffness_npm)
        children["simulator"] = Child("simulator", _node("simulator", sim_params), a.verbose, text)
        print(
            f"{PROG}: {a.scenario_obj.name} ({len(a.scenario_obj.wheelsets)} wheelset(s), "
            f"{len(a.scenario_obj.sensors)} trackside sensor(s)), "
            + (f"{a.duration_s:g} s simulated" if a.duration_s else "until Ctrl-C"),
            f"(pacing {a.pacing}) -> {out}",
            file=text,
            flush=True,
        )

        sim = children["simulator"]
        failed = None  # the first node that died on its own
        stop_sent = False
        while sim.running():
            if stop_requested and not stop_sent:
                sim.stop()
                stop_sent = True
            for name in ("record", *consumers):
                if not children[name].running() and failed is None:
                    failed = name
                    sim.stop()
                    stop_sent = True
            time.sleep(0.05)
        sim_rc = sim.wait(STOP_TIMEOUT_S)
        if failed is None and sim_rc != 0:
            failed = "simulator"
        for name in (*consumers, "record"):
            children[name].stop()
        rcs = {"simulator": sim_rc}
        for name in (*consumers, "record"):
            rcs[name] = children[name].wait(STOP_TIMEOUT_S)
        wall = time.monotonic() - t_wall
    finally:
        for c in children.values():
            if c.running():
                c.p.kill()
            c.kill_group()  # nothing of a node survives the launcher
        for s, h in old.items():
            signal.signal(s, h)

    bad = {k: v for k, v in rcs.items() if v != 0}
    if bad:
        name = failed or next(iter(bad))
        print(f"rollnoise: error: {failure_line(name, rcs[name], children[name], out, rcs)}", file=sys.stderr)
        shutil.rmtree(work, ignore_errors=True)
        return 2 if rcs[name] == 2 else 1
    docs = [
        json.loads(f.read_text()) if f.is_file() else {} for f in (sim_json, spec_json, rec_json, det_json)
    ]
    from rollnoise_ros.bag import BagError

    try:
        summary = report.summarize(
            out, *docs[:3], wall, png, rosenv.discovery_description(), detector=docs[3]
        )
    except BagError as exc:  # every node exited cleanly, yet the bag cannot be read
        print(f"rollnoise: error: the run finished but its bag cannot be read: {exc}", file=sys.stderr)
        shutil.rmtree(work, ignore_errors=True)
        return 1
    shutil.rmtree(work, ignore_errors=True)
    print(report.format_summary(summary, PROG), file=text, flush=True)
    if a.json:
        report.write_json(a.json, summary)
    lost = summary["lost_chunks"] or summary["record_lost_messages"] or summary["spectra_lost_chunks"]
    return 0 if not lost else 1
