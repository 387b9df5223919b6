"""The fuzz's shared pieces and its in-process targets (``core``: the API, ``cli``: the
``rollnoise`` command): bad and edge values, the judges, one case per call (benchmarks/fuzz.py)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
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
#: the simulate command's cheap values (fuzz.make_cheap fills it for the test's subset)
SIMULATE_CHEAP: dict = {}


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
