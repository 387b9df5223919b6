"""Time-domain engine speed, side by side in one run: the harmonic engine (default), the table
engine and this machine's AXPY floor; trains; cost over a long run; model build and cache.

* ns per sample of ``Simulator.step`` (everything a user pays: roughness, kernel, outputs),
  the real-time factor RTF = simulated seconds per wall-clock second, and the speed-up of
  the harmonic engine over the table engine, at 25.6 and 51.2 kHz, one wheelset, one core;
* the same for the train presets (harmonic engine only: the table engine has one wheelset);
* the cost per sample over a long run in equal segments (1 h simulated; --quick: 2 min);
* the cold build of the rail model per paper case (fit table, head table, vector fit) with
  its fit error and state count, the load from the cache, and the warm start of a simulator
  in a new process.

Every figure is the minimum over repeats, interleaved so that load on the shared machine hits
all alike. Run: python benchmarks/bench_engine.py [--quick]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit

import rollnoise_core as rc
from rollnoise_core import railfit, train
from rollnoise_core.timedomain import HEAD_S, Simulator

CHUNK = 8192


@njit(cache=True, fastmath={"contract"})
def _axpy_sweep(table, y, n_steps):
    """The memory-bound reference: one AXPY of a table row into a vector per step."""
    rows = table.shape[0]
    for s in range(n_steps):
        x = table[(s // 5) % rows]
        for i in range(y.size):
            y[i] += 1e-3 * x[i]


def axpy_ns_per_tap(n_lags: int) -> float:
    """y += a x over a row of a 33-row table (the table engine's), per tap."""
    table = np.random.default_rng(0).random((33, n_lags))
    y = np.zeros(n_lags)
    _axpy_sweep(table, y, 10)
    n = 20_000
    t0 = time.perf_counter()
    _axpy_sweep(table, y, n)
    return (time.perf_counter() - t0) / (n * n_lags) * 1e9


def runner(scenario, fs_hz: float, engine: str = "harmonic"):
    """A simulator past its start-up and a function timing 4 chunks of it [ns/sample]."""
    sim = Simulator(scenario, fs_hz=fs_hz, seed=1, engine=engine)
    sim.advance(int(0.3 * fs_hz))

    def run() -> float:
        t0 = time.perf_counter()
        for _ in range(4):
            sim.advance(CHUNK)
        return (time.perf_counter() - t0) / (4 * CHUNK) * 1e9

    return sim, run


def best_of(runs: dict, repeats: int) -> dict:
    best = {k: np.inf for k in runs}
    for _ in range(repeats):
        for k, run in runs.items():
            best[k] = min(best[k], run())
    return best


def single_wheelset(repeats: int):
    print("One wheelset, ns per sample of Simulator.step (RTF), minimum of", repeats, "interleaved runs:")
    print(
        f"{'case':10s} {'fs kHz':>6s} {'harmonic':>16s} {'table':>16s} {'speed-up':>8s}  states  AXPY floor"
    )
    runs, sims = {}, {}
    for name in ("soft-300", "stiff-300"):
        for fs in (25600.0, 51200.0):
            for engine in ("harmonic", "table"):
                sims[name, fs, engine], runs[name, fs, engine] = runner(rc.case(name), fs, engine)
            lags = int(round(0.04 * fs))
            runs[name, fs, "axpy"] = lambda lags=lags: 2 * lags * axpy_ns_per_tap(lags)
    best = best_of(runs, repeats)
    for name in ("soft-300", "stiff-300"):
        for fs in (25600.0, 51200.0):
            h, t, a = (best[name, fs, e] for e in ("harmonic", "table", "axpy"))
            states = sims[name, fs, "harmonic"].stats["rail"]["states"]
            rtf_h, rtf_t = 1e9 / (h * fs), 1e9 / (t * fs)
            print(
                f"{name:10s} {fs / 1e3:6.1f} {h:7.0f} ({rtf_h:5.0f}x) {t:7.0f} ({rtf_t:5.0f}x)"
                f" {t / h:7.2f}x  {states:6d}  {a:5.0f} ns (two sweeps of the 40 ms table)"
            )


def trains(repeats: int):
    print("\nTrains (harmonic engine, 25.6 kHz), ns per sample and per wheelset-sample:")
    runs, sims = {}, {}
    for name in ("soft-300", "stiff-300"):
        for preset in ("bogie", "coach"):
            s = rc.case(name).replace(train=train.preset(preset))
            t0 = time.perf_counter()
            sims[name, preset], runs[name, preset] = runner(s, 25600.0)
            sims[name, preset].build_s = time.perf_counter() - t0
    best = best_of(runs, max(2, repeats // 3))
    for (name, preset), ns in best.items():
        sim = sims[name, preset]
        rail = sim.stats["rail"]
        n_w = len(sim.scenario.wheelsets)
        kinds = ", ".join(
            f"{sep} m: {'poles' if c['states'] else 'table'} from lag {c['onset_lag']}"
            for sep, c in rail["couplings"].items()
            if float(sep) > 0
        )
        print(
            f"{name:10s} {preset:6s} {ns:7.0f} ns ({1e9 / (ns * 25600):5.1f}x RT),"
            f" {ns / n_w:6.0f} per wheelset; {rail['states']} states; couplings {kinds};"
            f" model {sim.build_s:.1f} s (cache as found)"
        )


def long_run(seconds: float, segments: int = 6):
    fs = 25600.0
    print(f"\nCost over a long run (soft-300, harmonic, 25.6 kHz): {seconds:g} s in {segments} segments")
    sim = Simulator(rc.case("soft-300"), fs_hz=fs, seed=1)
    per = int(seconds * fs / segments) // CHUNK
    costs = []
    for _ in range(segments):
        t0 = time.perf_counter()
        for _ in range(per):
            sim.advance(CHUNK)
        costs.append((time.perf_counter() - t0) / (per * CHUNK) * 1e9)
    print("  ns per sample per segment:", " ".join(f"{c:.0f}" for c in costs))
    print(f"  last / first segment: {costs[-1] / costs[0]:.2f}; max / min: {max(costs) / min(costs):.2f}")


def builds():
    print("\nRail model per (track, speed, fs), 25.6 kHz, cold (empty cache) and from the cache:")
    fs = 25600.0
    k = int(round(HEAD_S * fs))
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["ROLLNOISE_CACHE"] = tmp
        try:
            for name in rc.CASE_NAMES:
                s = rc.case(name)
                spec = railfit.RailModelSpec(
                    "discrete", s.speed_mps, fs, head_lags=k, fit_lags=int(round(1.5 * 0.04 * fs)),
                    wheel=s.wheel, contact_stiffness_npm=s.contact_stiffness,
                )  # fmt: skip
                steps = []
                t0 = time.perf_counter()
                m = railfit.rail_model(s.track, spec, progress=steps.append)
                cold = time.perf_counter() - t0
                t0 = time.perf_counter()
                again = railfit.rail_model(s.track, spec)
                load = time.perf_counter() - t0
                assert again.info.from_cache and np.array_equal(again.pole, m.pole)
                print(
                    f"  {name:10s} cold {cold:5.2f} s ({len(steps)} progress reports),"
                    f" cache {load * 1e3:4.1f} ms; {m.n_states:3d} states,"
                    f" fit error {m.fit_error_db:.3f} dB (20 Hz - 0.4 fs)"
                )
        finally:
            del os.environ["ROLLNOISE_CACHE"]


def warm_start_s() -> float:
    code = (
        "import time; t0 = time.perf_counter(); import rollnoise_core as rc; "
        "from rollnoise_core.timedomain import Simulator; "
        "s = Simulator(rc.case('soft-300')); s.advance(1024).chunk; print(time.perf_counter() - t0)"
    )
    subprocess.run([sys.executable, "-P", "-c", code], check=True, capture_output=True)  # fills caches
    return min(
        float(
            subprocess.run(
                [sys.executable, "-P", "-c", code], check=True, capture_output=True, text=True
            ).stdout
        )
        for _ in range(3)
    )


def main(argv=None) -> int:
    quick = "--quick" in (argv if argv is not None else sys.argv[1:])
    repeats = 3 if quick else 8
    print("rollnoise engine benchmark (one core)\n")
    single_wheelset(repeats)
    trains(repeats)
    long_run(120.0 if quick else 3600.0)
    builds()
    warm = warm_start_s()
    print(f"\nWarm start of a simulator in a new process (imports, cached kernels and model): {warm:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
