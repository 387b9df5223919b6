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
import os
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
from fuzz_cases import (
    HERE,
    SCEN_PARAMS,
    SIM_PARAMS,
    SIMULATE_CHEAP,
    TARGETS,
    WEIGHTS,
    Fuzz,
    cli_case,
    core_case,
)
from fuzz_ros import NODE_PARAMS, RUNTIME, RuntimeTarget, node_case, role_sub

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
