"""Fuzz: seeded random bad and edge parameter sets through every entry point (prints figures).

Targets (``--targets``, default all):

* ``core``: ``scenario.from_parameters`` and ``timedomain.Simulator`` (constructor, ``check``,
  ``step``) in this process;
* ``cli``: the ``rollnoise`` command (``rollnoise_ros.cli.main``: predict, receptance,
  simulate, paper, up) in this process, every 10th as a real process;
* ``node``: the four nodes at start-up (``--ros-args -p NAME:=VALUE``; the entry point's
  ``main()`` in this process, or a real process when every value given is acceptable, which
  then runs briefly);
* ``runtime``: SetParameters on a running simulator (one process for all of them).

A run passes when a bad set is refused the way the project promises (one line on stderr
``<prog>: error: ...``, exit code 2, no traceback; a ValueError with a one-line message naming
the parameter in the API; a rejected SetParameters result with a one-line reason) or an
acceptable set works (exit code 0, every output number finite). Anything else is a failure:
a traceback or another exception type, a multi-line error, a wrong exit code, a hang (no end
within the case's time limit) or a non-finite output. Figures: runs, refused, accepted and
failures per target and kind; every failure is listed with its seed and case so it can be
replayed (``--only SEED:INDEX``).

Every process gets LOCALHOST discovery, a private ROS_DOMAIN_ID (ROLLNOISE_TEST_DOMAIN_ID if
set), a temporary ROS_LOG_DIR and ROLLNOISE_CACHE (shared by the runs: edge values are drawn
from small pools, so most accepted sets reuse a rail table).
Usage: .venv/bin/python benchmarks/fuzz.py [--n 1000] [--seed 0] [--targets core,cli,node,runtime]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SAMPLE_BAG = ROOT / "bags" / "sample"
TARGETS = ("core", "cli", "node", "runtime")
WEIGHTS = {"core": 0.3, "cli": 0.3, "node": 0.25, "runtime": 0.15}

NAN, INF = float("nan"), float("inf")
# values that are wrong for (almost) any numeric parameter
BAD_ANY = [NAN, INF, -INF, -1.0, -1e308, 1e308, "abc", "", None, True, [1.0], "1e3x"]


@dataclass
class Outcome:
    target: str
    index: int
    case: str
    kind: str  # refused | accepted | traceback | not-one-line | exit-code | hang | non-finite
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.kind in ("refused", "accepted")


@dataclass
class Fuzz:
    seed: int
    work: Path
    outcomes: list[Outcome] = field(default_factory=list)

    def rng(self, index: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, index])


# ------------------------------------------------------------------------------ helpers
class CaseTimeout(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: float):
    def on_alarm(signum, frame):
        raise CaseTimeout(f"no result within {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def captured_fds():
    """stdout and stderr of this process (Python and C level) into temporary files."""
    sys.stdout.flush()
    sys.stderr.flush()
    files = [tempfile.TemporaryFile(), tempfile.TemporaryFile()]
    saved = [os.dup(1), os.dup(2)]
    out = {"stdout": "", "stderr": ""}
    os.dup2(files[0].fileno(), 1)
    os.dup2(files[1].fileno(), 2)
    # Python-level writes to the file descriptors too (pytest replaces sys.stdout/stderr)
    py = sys.stdout, sys.stderr
    sys.stdout = open(1, "w", closefd=False, buffering=1)  # noqa: SIM115
    sys.stderr = open(2, "w", closefd=False, buffering=1)  # noqa: SIM115
    try:
        yield out
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        sys.stdout, sys.stderr = py
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        for key, fh in zip(("stdout", "stderr"), files, strict=True):
            fh.seek(0)
            out[key] = fh.read().decode(errors="replace")
            fh.close()


def all_finite(obj) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(all_finite(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(all_finite(v) for v in obj)
    if isinstance(obj, np.ndarray):
        return obj.dtype.kind not in "fc" or bool(np.all(np.isfinite(obj)))
    return True


def judge_cli(rc: int | None, err: str, prog: str, accepted_check=None) -> tuple[str, str]:
    """Outcome kind of a command-line run."""
    if rc is None:
        return "hang", ""
    if "Traceback" in err:
        return "traceback", err.strip().splitlines()[-1][:300]
    lines = [x for x in err.strip().splitlines() if x.strip()]
    if rc == 2:
        errs = [x for x in lines if x.startswith(f"{prog}: error: ")]
        if len(errs) == 1 and all(x.startswith("[INFO]") or x in errs for x in lines):
            return "refused", errs[0][:300]
        return "not-one-line", " | ".join(lines)[:300]
    if rc == 0:
        if accepted_check is not None:
            bad = accepted_check()
            if bad:
                return "non-finite", bad
        return "accepted", ""
    return "exit-code", f"exit code {rc}: " + " | ".join(lines[-3:])[:300]


def pick(rng, values):
    return values[int(rng.integers(len(values)))]


def fmt_value(v) -> str:
    return repr(v)


# ------------------------------------------------------------------------------ core
# (parameter, edge values that are accepted, values that must be refused)
SIM_PARAMS = {
    "fs_hz": ([25600.0, 12500.0, 32768], [12499.0, 4000.0, 409601.0, 0, "25600", 25600j]),
    "seed": ([0, 2**63 - 1, 7.0], [-1, 2**63, 1.5, "1", NAN]),
    "ir_length_s": ([0.04, 0.05], [0.0019, 2.0001, 0.002, 0.0]),
    "n_bins": ([1, 32, 8.0], [0, 1025, 1.5, "32"]),
    "ramp_s": ([0.0, 60.0, 0.5], [-0.1, 60.1]),
    "contact_model": (["hertz", "linear"], ["HERTZ", "", "nonlinear", 1]),
    "support": (["discrete"], ["Discrete", "heckl", "", 0]),
    "f_max_hz": ([5000.0, 100.0, 4000], [99.9, 100000.1, 20000.0]),
    "x_contact_m": ([0.0, 0.2725, 0.545], []),
}
SCEN_PARAMS = {
    "case_name": (
        ["stiff-300", "soft-200", "soft-400"],
        ["stiff-3x", "hard-200", "", "stiff-0", "soft-1000", 3],
    ),
    "speed_kmh": ([None, 540.0, 1.0, 0.5, 200], [0.0, -5.0, 540.0001, 1e6]),
    "pad_stiffness_npm": ([None, 1e8, 1e9, 5e8], [0.0, -1e8, 1e30]),
    "roughness_offset_db": ([None, -60.0, 40.0, 0], [-60.01, 40.01, 1000.0]),
}


def draw(rng, table: dict, n_bad: int) -> tuple[dict, bool]:
    """Parameters with ``n_bad`` refused values (from the table or BAD_ANY), the rest edge or
    default; returns (kwargs, every value acceptable)."""
    names = list(table)
    chosen = {}
    bad_names = set(rng.choice(names, size=min(n_bad, len(names)), replace=False)) if n_bad else set()
    for name in names:
        ok, bad = table[name]
        if name in bad_names:
            chosen[name] = pick(rng, bad + BAD_ANY) if bad and rng.random() < 0.6 else pick(rng, BAD_ANY)
        elif ok and rng.random() < 0.35:
            chosen[name] = pick(rng, ok)
    return chosen, not bad_names


def core_case(fz: Fuzz, index: int) -> Outcome:
    from rollnoise_core.scenario import from_parameters
    from rollnoise_core.timedomain import Simulator

    rng = fz.rng(index)
    n_bad = int(rng.choice([0, 1, 1, 1, 2]))
    split = int(rng.integers(0, 2))
    scen_kw, _ = draw(rng, SCEN_PARAMS, n_bad if split == 0 else 0)
    sim_kw, _ = draw(rng, SIM_PARAMS, n_bad if split == 1 else 0)
    case = f"from_parameters(**{scen_kw}); Simulator(s, **{sim_kw})"
    try:
        with time_limit(300):
            s = from_parameters(**scen_kw)
            sim = Simulator(s, **sim_kw)
            data = [sim.advance(int(n)).chunk.data for n in (1, 257, 1024)]
            sim.check(s)
    except CaseTimeout as exc:
        return Outcome("core", index, case, "hang", str(exc))
    except ValueError as exc:
        text = str(exc)
        if "\n" in text or " = " not in text and ":" not in text:
            return Outcome("core", index, case, "not-one-line", text[:300])
        return Outcome("core", index, case, "refused", text[:300])
    except Exception as exc:  # any other exception is a bug (a user would see a traceback)
        return Outcome("core", index, case, "traceback", f"{type(exc).__name__}: {exc}"[:300])
    if not all(np.all(np.isfinite(d)) for d in data):
        return Outcome("core", index, case, "non-finite", "Simulator.step returned non-finite samples")
    return Outcome("core", index, case, "accepted")


# ------------------------------------------------------------------------------ cli
def cli_argv(rng, work: Path) -> tuple[list[str], bool, Path | None]:
    """(argv, every value acceptable, JSON/NPZ output to check)."""
    a_file = Path(__file__)
    bad_paths = ["/proc/fuzz/out", str(a_file / "x"), "", "/"]
    cmd = pick(rng, ["predict", "predict", "receptance", "receptance", "simulate", "paper", "up"])
    out_json = work / f"cli_{int(rng.integers(1 << 30))}.json"
    opts = {
        "predict": {
            "--case": (["stiff-300", "soft-200"], ["x", "stiff-3000", ""]),
            "--f-min": (["50", "1e-3", "4999"], ["0", "-3", "nan", "inf", "x"]),
            "--f-max": (["5000", "20000"], ["0", "-1", "nan", "abc"]),
            "--roughness-offset-db": (["-60", "40", "0"], ["-61", "41", "nan", "inf"]),
            "--damping": (["causal", "hysteretic", "viscous"], ["Causal", "none", ""]),
            "--x-response": (["0", "0.2725"], ["nan", "-inf", "x"]),
            "--json": ([str(out_json)], bad_paths),
        },
        "receptance": {
            "--case": (["soft-300"], ["soft-30x"]),
            "--spacing": (["0.1", "0.6", "2"], ["0.09", "2.1", "0", "nan"]),
            "--pad-stiffness": (["1e6", "1e9"], ["0", "-1", "nan", "1e400"]),
            "--points": (["2", "50"], ["1", "0", "200001", "2.5", "x"]),
            "--x-force": (["0", "0.3"], ["nan", "inf"]),
            "--support": (["discrete", "heckl"], ["all2", "Discrete"]),
            "--f-min": (["50"], ["0", "-1"]),
            "--json": ([str(out_json)], bad_paths),
        },
        "simulate": {
            "--case": (["stiff-300"], ["stiff"]),
            "--seconds": (["0.05", "1e-4"], ["0", "-1", "nan", "86400.5", "x"]),
            "--fs": (["25600", "12500"], ["12499", "4000", "nan", "0", "409601"]),
            "--seed": (["0", "3"], ["-1", "1.5", "x"]),
            "--chunk": (["1", "4096"], ["0", "-5", "4194305", "1.5"]),
            "--out": (
                [str(out_json.with_suffix(".npz"))],
                ["x.txt", "/proc/fuzz/x.npz", str(a_file / "x.npz")],
            ),
        },
        "paper": {  # always at least one refused value (an accepted run takes minutes)
            "--seconds": ([], ["0.5", "3601", "nan", "-1", "x"]),
            "--cases": (["soft-300"], ["soft-300,hard-1", "", "all,", "x"]),
            "--fs": (["25600"], ["4000", "nan"]),
            "--seed": (["0"], ["-1", "x"]),
            "--out": ([str(work / "paper")], bad_paths),
        },
        "up": {  # always at least one refused value (an accepted run starts the pipeline)
            "--case": (["stiff-300"], ["stiff-30x", ""]),
            "--speed-kmh": (["540", "1"], ["0", "-5", "541", "nan"]),
            "--pad-stiffness": (["1e8"], ["0", "-1e8", "nan"]),
            "--duration": (["1"], ["-1", "1e10", "nan"]),
            "--chunk-size": (["16", "65536"], ["0", "15", "65537", "1.5"]),
            "--fs-hz": (["25600"], ["3999", "409601", "nan"]),
            "--rate-factor": (["1"], ["0", "1001", "nan"]),
            "--nperseg": (["16"], ["8", "x"]),
            "--pacing": (["realtime", "max"], ["warp", ""]),
            "--out": ([str(work / f"upbag_{int(rng.integers(1 << 30))}")], bad_paths),
            "--png": ([], ["/proc/fuzz/x.png"]),
        },
    }[cmd]
    if cmd == "simulate":
        for name, ok in SIMULATE_CHEAP.items():
            opts[name] = (ok, opts[name][1])
    must_bad = cmd in ("paper", "up")
    n_bad = int(rng.choice([1, 1, 2])) if must_bad or rng.random() < 0.75 else 0
    names = [n for n in opts if opts[n][1]]
    bad_names = set(rng.choice(names, size=min(n_bad, len(names)), replace=False)) if n_bad else set()
    argv = [cmd]
    for name, (ok, bad) in opts.items():
        if name in bad_names:
            argv += [f"{name}={pick(rng, bad)}"]
        elif ok and (rng.random() < 0.4 or name in ("--out",) and cmd in ("simulate", "paper")):
            argv += [f"{name}={pick(rng, ok)}"]
    if rng.random() < 0.05:
        argv.append(pick(rng, ["--bogus", "extra", "--json"]))
        bad_names.add("extra")
    check = None
    if not bad_names:
        check = out_json if cmd in ("predict", "receptance") else out_json.with_suffix(".npz")
        if cmd in ("predict", "receptance") and not any(x.startswith("--json=") for x in argv):
            argv.append(f"--json={out_json}")
    return argv, not bad_names, check


def cli_case(fz: Fuzz, index: int) -> Outcome:
    rng = fz.rng(index)
    argv, acceptable, check_path = cli_argv(rng, fz.work)
    case = "rollnoise " + " ".join(argv)

    def check():
        if check_path is None or not check_path.exists():
            return "" if check_path is None else f"no output {check_path}"
        if check_path.suffix == ".npz":
            with np.load(check_path) as z:
                bad = [k for k in z.files if not all_finite(z[k])]
        else:
            bad = [] if all_finite(json.loads(check_path.read_text())) else ["json"]
        return f"non-finite values in {check_path.name}: {bad}" if bad else ""

    if index % 10 == 0:  # a real process: the exit code and stderr as a user sees them
        try:
            r = subprocess.run(
                [str(Path(sys.executable).parent / "rollnoise"), *argv],
                capture_output=True,
                text=True,
                timeout=300,
            )
            rc, err = r.returncode, r.stderr
        except subprocess.TimeoutExpired:
            rc, err = None, ""
    else:
        from rollnoise_ros.cli import main

        try:
            with time_limit(300), captured_fds() as cap:
                rc = main(argv)
            err = cap["stderr"]
        except CaseTimeout:
            rc, err = None, ""
        except SystemExit as exc:
            rc, err = int(exc.code or 0), cap["stderr"]
        except Exception as exc:
            return Outcome("cli", index, case, "traceback", f"{type(exc).__name__}: {exc}"[:300])
    kind, detail = judge_cli(rc, err, "rollnoise", check)
    return Outcome("cli", index, case, kind, detail)


# ------------------------------------------------------------------------------ node start-up
NODE_PARAMS = {
    "simulator": {
        "case": (["'stiff-300'", "soft-200"], ["stiff-30x", "''", "42", "true"]),
        "speed_kmh": (["0.0", "540.0", "200"], ["-5.0", "540.5", "nan", "inf", "'fast'", "[1.0]"]),
        "pad_stiffness_npm": (["0.0", "1e9"], ["-1.0", "1e12", "1e6", "x"]),
        "roughness_offset_db": (["-60.0", "40.0"], ["-61.0", "99.0", "nan"]),
        "seed": (["0", "9223372036854775807"], ["-1", "1.5", "'a'"]),
        "fs_hz": (["25600.0", "12500"], ["8000.0", "3999.0", "409601.0", "nan"]),
        "chunk_size": (["16", "65536"], ["0", "15", "65537", "1.0"]),
        "pacing": (["max"], ["warp", "''", "1"]),
        "rate_factor": (["0.01", "1000.0"], ["0.0", "1000.1", "-1.0"]),
        "late_after_s": (["0.0", "60.0"], ["-0.1", "61.0"]),
        "ack_every": (["1", "49"], ["0", "50", "-1"]),
        "ack_timeout": (["0.01"], ["0.0", "601.0"]),
        "wait_for_subscribers": (["0"], ["-1", "1001"]),
        "summary_json": ([], ["/proc/fuzz.json", "'/'"]),
    },
    "spectra": {
        "nperseg": (["16", "4096"], ["15", "4194305", "0", "x"]),
        "overlap": (["0.0", "0.95"], ["-0.1", "0.96", "1.0", "nan"]),
        "averaging": (["block", "exponential"], ["median", "''"]),
        "tau_segments": (["1.0"], ["0.5", "0.0", "inf"]),
        "f_min": (["1.0", "50.0"], ["0.5", "1e6", "-1.0"]),
        "f_max": (["5000.0", "100000.0"], ["0.5", "100001.0", "20.0"]),
        "fd_model": (["paper", "extended"], ["twins", "''"]),
        "publish_period": (["0.02", "0.5"], ["0.01", "0.51", "1.0"]),
        "topics": (["['/rollnoise/wheelset_0/rail_acceleration']"], ["[]", "[1,2]", "x"]),
        "queue_depth": (["1"], ["0", "100001"]),
        "summary_json": ([], ["/proc/fuzz.json"]),
    },
    "record": {
        "chunk_size": (["4096"], ["10", "4095", "67108865", "x"]),
        "flush_period": (["0.05", "60.0"], ["0.0", "0.04", "61.0"]),
        "discover_period": (["0.05"], ["0.0", "61.0"]),
        "history": (["keep_last", "keep_all"], ["keep_none", "''"]),
        "queue_depth": (["1", "100000"], ["0", "100001"]),
        "duration": (["0.5"], ["-1.0", "1e8"]),
        "max_messages": (["0"], ["-1"]),
        "executor": (["single", "events"], ["multi", "''"]),
        "output": ([], ["/proc/fuzzbag", f"'{__file__}'"]),
        "summary_json": ([], ["/proc/fuzz.json"]),
    },
    "replay": {
        "bag": ([f"'{SAMPLE_BAG}'"], ["/nonexistent", f"'{__file__}'", "''", "/proc"]),
        "rate": (["100.0", "1000.0"], ["0.0", "-1.0", "1000.1", "fast"]),
        "loop": (["false"], ["maybe", "2"]),
        "start_delay": (["0.0"], ["-1.0", "3601.0"]),
        "queue_depth": (["1", "100000"], ["0", "100001"]),
        "topics": (["['/rollnoise/wheelset_0/rail_acceleration']"], ["['/nope']", "[1]"]),
        "wait_for_subscribers": (["0"], ["-2"]),
    },
}
# what a node needs to end on its own when every value is acceptable
NODE_RUN = {
    "simulator": ["duration_s:=0.2", "pacing:=max"],
    "record": ["duration:=0.5"],
    "replay": [f"bag:={SAMPLE_BAG}", "rate:=100.0"],
    "spectra": [],  # stopped with SIGINT
}


def node_case(fz: Fuzz, index: int, env: dict) -> Outcome:
    rng = fz.rng(index)
    node = pick(rng, list(NODE_PARAMS))
    table = NODE_PARAMS[node]
    n_bad = int(rng.choice([0, 1, 1, 1, 2, 3]))
    names = [n for n in table if table[n][1]]
    bad_names = set(rng.choice(names, size=min(n_bad, len(names)), replace=False)) if n_bad else set()
    params = []
    for name, (ok, bad) in table.items():
        if name in bad_names:
            params.append(f"{name}:={pick(rng, bad)}")
        elif ok and rng.random() < 0.3:
            params.append(f"{name}:={pick(rng, ok)}")
    if node == "record" and not any(p.startswith("output:=") for p in params):
        params.append(f"output:={fz.work / f'rec_{index}'}")
    if node == "replay" and not any(p.startswith("bag:=") for p in params):
        params.append(f"bag:={SAMPLE_BAG}")
    if node == "simulator" and not bad_names:
        params = [p for p in params if not p.startswith(("pacing:=", "rate_factor:="))]
    args = [node, "--ros-args"]
    run = NODE_RUN[node] if not bad_names else []
    for p in params + [r for r in run if not any(p.startswith(r.split(":=")[0] + ":=") for p in params)]:
        args += ["-p", p]
    case = " ".join(args)
    if bad_names:  # refused at start-up: the entry point in this process
        import importlib

        module = importlib.import_module(f"rollnoise_ros.nodes.{node}")
        try:
            with time_limit(120), captured_fds() as cap:
                rc = module.main(args)
            err = cap["stderr"]
        except CaseTimeout:
            rc, err = None, ""
        except Exception as exc:
            return Outcome("node", index, case, "traceback", f"{type(exc).__name__}: {exc}"[:300])
        # a set whose "bad" values all turned out acceptable ran and ended (duration): judge it
        kind, detail = judge_cli(rc, err, node)
        return Outcome("node", index, case, kind, detail)
    # every value acceptable: a real process that runs briefly
    p = subprocess.Popen(
        [sys.executable, "-m", f"rollnoise_ros.nodes.{node}", *args[1:]],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        if node == "spectra":
            time.sleep(2.0)
            p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=240)
        rc = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        rc, err = None, ""
    kind, detail = judge_cli(rc, err, node)
    if kind == "accepted" and " error: " in err:
        kind, detail = "exit-code", err.strip()[:300]
    return Outcome("node", index, case, kind, detail)


# ------------------------------------------------------------------------------ runtime
RUNTIME = {
    "speed_kmh": ([250.0, 540.0, 1.0, 0.0, 300], [-5.0, 540.01, NAN, INF, "fast", True, [1.0]]),
    "pad_stiffness_npm": ([0.0, 1e9, 2e9], [-1.0, 1e6, 1e12, NAN, "x"]),
    "roughness_offset_db": ([-60.0, 40.0, -10.0, 0], [-60.5, 40.5, NAN, -INF, False]),
    "case": ([], ["soft-200", "stiff-300"]),  # read-only
    "chunk_size": ([], [512, 1024]),
    "fs_hz": ([], [12800.0]),
}


RT_NODE = "fuzz_runtime_simulator"
RT_NS = "/fuzz_runtime"


def role_sub(state_path: str) -> int:
    """The runtime target's subscriber, a process of its own (the fuzz process can hold the GIL
    for seconds in a table build, and a subscriber that does not run falls behind and drops):
    wheelset 0's rail acceleration chunks and the latched scenario; its state goes to
    ``state_path`` every 0.5 s."""
    from rollnoise_ros import rosenv

    rosenv.prepare("fuzz_sub")
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rollnoise_interfaces.msg import Scenario as ScenarioMsg
    from rollnoise_interfaces.msg import VibrationChunk
    from rollnoise_ros import topics as T

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fuzz_runtime_sub")
    st = {"chunks": 0, "gaps": [], "nonfinite": 0, "scenario": None, "after": 0, "nonfinite_after": 0}
    last = [None]

    def on_chunk(msg):
        i = int(msg.first_sample_index)
        if last[0] is not None and i != last[0] + 1024 and len(st["gaps"]) < 10:
            st["gaps"].append([last[0], i])
        last[0] = i
        finite = bool(np.all(np.isfinite(np.frombuffer(msg.data, np.float64))))
        st["chunks"] += 1
        st["nonfinite"] += not finite
        if st["scenario"] is not None and i + 1024 > st["scenario"]["valid_from"]:
            st["after"] += 1
            st["nonfinite_after"] += not finite

    def on_scenario(m):
        st["scenario"] = {
            "speed_kmh": m.speed_mps * 3.6,
            "pad_stiffness_npm": m.pad_stiffness_npm,
            "roughness_offset_db": m.roughness_offset_db,
            "valid_from": int(m.valid_from_sample_index),
        }
        st["after"] = st["nonfinite_after"] = 0

    rail = f"{RT_NS}/wheelset_0/rail_acceleration"
    node.create_subscription(VibrationChunk, rail, on_chunk, T.qos("chunk_consumer"))
    node.create_subscription(ScenarioMsg, f"{RT_NS}/scenario", on_scenario, T.qos("scenario"))
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *a: stop.append(1))

    def save():
        tmp = state_path + ".tmp"
        Path(tmp).write_text(json.dumps(st))
        os.replace(tmp, state_path)

    next_save = 0.0
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > next_save:
            save()
            next_save = time.monotonic() + 0.5
    save()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class RuntimeTarget:
    """One simulator process and one subscriber process; SetParameters requests from here."""

    def __init__(self, fz: Fuzz, env: dict):
        import rclpy
        from rcl_interfaces.srv import SetParameters
        from rclpy.executors import SingleThreadedExecutor

        self.state_path = fz.work / "runtime_sub.json"
        self.procs = []
        self.sub = self._start(env, [sys.executable, __file__, "--role", "sub", str(self.state_path)])
        self.proc = self._start(
            env,
            [
                sys.executable,
                "-m",
                "rollnoise_ros.nodes.simulator",
                "--ros-args",
                "-p",
                "case:=stiff-300",
                "-p",
                "pacing:=factor",
                "-p",
                "rate_factor:=4.0",
                # names of its own: the node target starts other simulators meanwhile
                "-r",
                f"__node:={RT_NODE}",
                "-r",
                f"__ns:={RT_NS}",
            ],
        )
        # a context of its own: the node target's entry points init and shut down the global one
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("fuzz_runtime", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.client = self.node.create_client(SetParameters, f"{RT_NS}/{RT_NODE}/set_parameters")
        # what the stream must end up with (stiff-300: 300 km/h, pads 1e9 N/m, -10 dB)
        self.expected = {"speed_kmh": 300.0, "pad_stiffness_npm": 1e9, "roughness_offset_db": -10.0}
        deadline = time.monotonic() + 180
        while not self.client.wait_for_service(timeout_sec=0.5) or not self.state().get("chunks"):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.kill()
                raise RuntimeError("the simulator for the runtime fuzz did not start")

    def _start(self, env, args):
        p = subprocess.Popen(
            args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
        )
        self.procs.append(p)
        return p

    def state(self) -> dict:
        try:
            return json.loads(self.state_path.read_text())
        except (OSError, ValueError):
            return {}

    def request(self, params: dict):
        from rcl_interfaces.msg import Parameter as ParameterMsg
        from rcl_interfaces.msg import ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        msgs = []
        for name, value in params.items():
            v = ParameterValue()
            if isinstance(value, bool):
                v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
            elif isinstance(value, int):
                v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
            elif isinstance(value, float):
                v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
            elif isinstance(value, str):
                v.type, v.string_value = ParameterType.PARAMETER_STRING, value
            else:
                v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(value)
            msgs.append(ParameterMsg(name=str(name), value=v))
        fut = self.client.call_async(SetParameters.Request(parameters=msgs))
        deadline = time.monotonic() + 60
        while not fut.done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        return fut.result() if fut.done() else None

    def case(self, fz: Fuzz, index: int) -> Outcome:
        rng = fz.rng(index)
        names = list(RUNTIME)
        chosen = list(rng.choice(names, size=int(rng.choice([1, 1, 2])), replace=False))
        params = {}
        for name in chosen:
            ok, bad = RUNTIME[name]
            params[str(name)] = pick(rng, bad) if (not ok or rng.random() < 0.7) else pick(rng, ok)
        case = f"SetParameters {params}"
        if self.proc.poll() is not None:
            return Outcome(
                "runtime", index, case, "exit-code", f"the simulator exited ({self.proc.returncode})"
            )
        res = self.request(params)
        if res is None:
            return Outcome("runtime", index, case, "hang", "no SetParameters response within 60 s")
        results = res.results
        # the service sets each parameter on its own: some may be taken, others refused
        defaults = {"speed_kmh": 300.0, "pad_stiffness_npm": 1e9}
        for (name, value), r in zip(params.items(), results, strict=True):
            if r.successful and name in self.expected:
                self.expected[name] = float(value) or defaults.get(name, 0.0)
        if any(not r.successful for r in results):
            reasons = [r.reason for r in results if not r.successful]
            if all(r and "\n" not in r for r in reasons):
                return Outcome("runtime", index, case, "refused", reasons[0][:300])
            return Outcome("runtime", index, case, "not-one-line", repr(reasons)[:300])
        n = self.state().get("chunks", 0)
        time.sleep(2.0)
        st = self.state()
        if st.get("chunks", 0) <= n:
            return Outcome("runtime", index, case, "hang", "the stream stopped after the change")
        if st.get("nonfinite"):
            return Outcome("runtime", index, case, "non-finite", "non-finite samples in the stream")
        return Outcome("runtime", index, case, "accepted")

    def kill(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)

    def close(self) -> list[Outcome]:
        """The last accepted change is applied (the latest wins), the stream over all changes is
        gap-free and finite, the simulator exits cleanly. No process outlives this."""
        try:
            return self._close()
        finally:
            self.kill()
            self.executor.shutdown()
            self.node.destroy_node()
            self.ctx.try_shutdown()

    def _close(self) -> list[Outcome]:
        out = []
        e = self.expected

        def applied(st):
            m = st.get("scenario")
            return bool(m) and (
                math.isclose(m["speed_kmh"], e["speed_kmh"], rel_tol=1e-9)
                and math.isclose(m["pad_stiffness_npm"], e["pad_stiffness_npm"], rel_tol=1e-9)
                and math.isclose(m["roughness_offset_db"], e["roughness_offset_db"], abs_tol=1e-9)
            )

        deadline = time.monotonic() + 300
        while not applied(self.state()) and time.monotonic() < deadline and self.proc.poll() is None:
            time.sleep(0.2)
        if not applied(self.state()):
            out.append(Outcome("runtime", -1, f"the last accepted change {e}", "hang", "never applied"))
        else:
            deadline = time.monotonic() + 60
            while self.state().get("after", 0) < 5 and time.monotonic() < deadline:
                time.sleep(0.2)
            st = self.state()
            if st.get("after", 0) < 5:
                out.append(Outcome("runtime", -1, "the stream after the last change", "hang", "no chunks"))
            elif st.get("nonfinite_after"):
                out.append(Outcome("runtime", -1, "the stream after the last change", "non-finite", ""))
            else:
                out.append(Outcome("runtime", -1, f"the last accepted change {e} applied", "accepted"))
        st = self.state()
        if st.get("gaps"):
            out.append(
                Outcome("runtime", -1, "the stream over all changes", "index-gap", repr(st["gaps"][:3]))
            )
        for p in (self.proc, self.sub):
            p.send_signal(signal.SIGINT)
            try:
                text, _ = p.communicate(timeout=60)
                if p.returncode != 0 or "Traceback" in text:
                    out.append(Outcome("runtime", -1, f"{p.args[2:4]} exit", "exit-code", text[-300:]))
            except subprocess.TimeoutExpired:
                out.append(Outcome("runtime", -1, f"{p.args[2:4]} exit", "hang", "no exit after SIGINT"))
        return out


# ------------------------------------------------------------------------------ driver
# The test suite's subset (``run(cheap=True)``): accepted values that change the rail table
# (case, speed, pad, sample rate, impulse-response length, bins, band, contact position) are
# left out, so every accepted set reuses the one table of stiff-300 at 25.6 kHz; refused values
# are all kept.
CHEAP = {
    "core": {
        "case_name": ["stiff-300"],
        "speed_kmh": [None],
        "pad_stiffness_npm": [None],
        "fs_hz": [25600.0],
        "ir_length_s": [0.04],
        "n_bins": [32],
        "f_max_hz": [5000.0, 4000],
        "x_contact_m": [],
    },
    "simulate": {"--fs": ["25600"], "--case": ["stiff-300"]},
    "node": {
        "case": ["'stiff-300'"],
        "speed_kmh": ["0.0"],
        "pad_stiffness_npm": ["0.0"],
        "fs_hz": ["25600.0"],
    },
    "runtime": {"speed_kmh": [0.0, 300.0], "pad_stiffness_npm": [0.0, 1e9]},
}


def make_cheap() -> None:
    for name, ok in CHEAP["core"].items():
        table = SIM_PARAMS if name in SIM_PARAMS else SCEN_PARAMS
        table[name] = (ok, table[name][1])
    for name, ok in CHEAP["node"].items():
        NODE_PARAMS["simulator"][name] = (ok, NODE_PARAMS["simulator"][name][1])
    for name, ok in CHEAP["runtime"].items():
        RUNTIME[name] = (ok, RUNTIME[name][1])
    SIMULATE_CHEAP.update(CHEAP["simulate"])


SIMULATE_CHEAP: dict = {}


def plan(n: int, seed: int, targets) -> list[str]:
    rng = np.random.default_rng([seed, 1 << 20])
    w = np.array([WEIGHTS[t] for t in targets])
    return [targets[int(i)] for i in rng.choice(len(targets), size=n, p=w / w.sum())]


def safe_env() -> dict:
    sys.path.insert(0, str(HERE))
    from bench_record import safe_env as env_of

    return env_of()


def run(
    n: int = 1000, seed: int = 0, targets=TARGETS, only=None, verbose=False, env=None, cheap=False
) -> Fuzz:
    """Run the fuzz; returns the Fuzz with every outcome (used by tests/ros/test_ros_fuzz.py)."""
    if cheap:
        make_cheap()
    work = Path(tempfile.mkdtemp(prefix="rollnoise-fuzz-"))
    fz = Fuzz(seed, work)
    own_log = None
    if env is None:
        env = safe_env()
        env["ROLLNOISE_CACHE"] = str(work / "cache")  # never the user's ~/.cache
        own_log = env["ROS_LOG_DIR"]
    for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR", "ROLLNOISE_CACHE"):
        if k in env:
            os.environ[k] = env[k]
    from rollnoise_ros import rosenv

    rosenv.prepare("fuzz")
    kinds = plan(n, seed, list(targets))
    runtime = None
    try:
        for index, target in enumerate(kinds):
            if only is not None and index not in only:
                continue
            if target == "core":
                o = core_case(fz, index)
            elif target == "cli":
                o = cli_case(fz, index)
            elif target == "node":
                o = node_case(fz, index, env)
            else:
                if runtime is None:
                    runtime = RuntimeTarget(fz, env)
                o = runtime.case(fz, index)
            fz.outcomes.append(o)
            if verbose or not o.ok:
                print(
                    f"  [{o.kind}] {seed}:{index} {o.target}: {o.case}"
                    + (f" -> {o.detail}" if o.detail else "")
                )
    finally:
        if runtime is not None:
            for o in runtime.close():
                fz.outcomes.append(o)
                if verbose or not o.ok:
                    print(f"  [{o.kind}] {o.target}: {o.case}" + (f" -> {o.detail}" if o.detail else ""))
        shutil.rmtree(work, ignore_errors=True)
        if own_log:
            shutil.rmtree(own_log, ignore_errors=True)
    return fz


def report(fz: Fuzz, seconds: float) -> None:
    by = Counter((o.target, o.kind) for o in fz.outcomes)
    total = Counter(o.target for o in fz.outcomes)
    print(f"fuzz: {len(fz.outcomes)} runs (seed {fz.seed}) in {seconds:.0f} s")
    kinds = [
        "refused",
        "accepted",
        "traceback",
        "not-one-line",
        "exit-code",
        "hang",
        "non-finite",
        "index-gap",
    ]
    print("  target    runs " + " ".join(f"{k:>12s}" for k in kinds))
    for t in TARGETS:
        if total[t]:
            print(f"  {t:8s} {total[t]:5d} " + " ".join(f"{by[(t, k)]:12d}" for k in kinds))
    bad = [o for o in fz.outcomes if not o.ok]
    refused = sum(1 for o in fz.outcomes if o.kind == "refused")
    print(
        f"  refused with one line (exit 2 / rejected SetParameters / one-line ValueError): {refused}; "
        f"accepted with finite outputs: {sum(1 for o in fz.outcomes if o.kind == 'accepted')}; "
        f"failures: {len(bad)} (tracebacks {sum(o.kind == 'traceback' for o in bad)}, hangs "
        f"{sum(o.kind == 'hang' for o in bad)}, non-finite {sum(o.kind == 'non-finite' for o in bad)})"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--targets", default=",".join(TARGETS))
    ap.add_argument("--only", help="SEED:INDEX[,INDEX...] to replay cases")
    ap.add_argument("--verbose", action="store_true", help="print every case")
    ap.add_argument("--role", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role:
        return role_sub(args.role[1])
    targets = [t for t in args.targets.split(",") if t]
    only = None
    if args.only:
        seed_text, idx = args.only.split(":")
        args.seed = int(seed_text)
        only = {int(i) for i in idx.split(",")}
    load = os.getloadavg()
    print(f"fuzz: load average before {load[0]:.2f} {load[1]:.2f} ({os.cpu_count()} CPUs)", flush=True)
    t = time.monotonic()
    fz = run(args.n, args.seed, targets, only, args.verbose)
    report(fz, time.monotonic() - t)
    return 0 if all(o.ok for o in fz.outcomes) else 1


if __name__ == "__main__":
    raise SystemExit(main())
