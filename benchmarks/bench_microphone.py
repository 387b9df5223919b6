"""Virtual microphone cost, in one run beside the simulators that feed it: the coach at
300 km/h (stiff pads), two rails, 25.6 kHz, rail window 30 m.

* the build of the two rail pressure tables (cold, in a temporary cache) and their load;
* wall-clock per simulated second of the two simulators and of the microphone stage, over the
  coach's pass-by, interleaved chunk by chunk (minimum over repeats of the chunk sequence), and
  the real-time factor of the whole chain;
* the memory of the tables (float32 rows).

Run: python benchmarks/bench_microphone.py
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

os.environ.setdefault("ROLLNOISE_CACHE", tempfile.mkdtemp(prefix="rollnoise-bench-mic-"))

import numpy as np  # noqa: E402

from rollnoise_core import case, microphone, train  # noqa: E402
from rollnoise_core.timedomain import Simulator  # noqa: E402


def main() -> int:
    s0 = case("stiff-300")
    s = s0.replace(train=train.preset("coach", wheel=s0.wheel, preload_n=s0.preload_n))
    pos = microphone.MicrophonePosition(0.0)
    t0 = time.perf_counter()
    stage = microphone.MicrophoneStage(s, pos, 25600.0, window_m=30.0)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    microphone.MicrophoneStage(s, pos, 25600.0, window_m=30.0)
    warm = time.perf_counter() - t0
    rows = [r.point.table for r in stage._rails]
    mbytes = sum(t.nbytes for t in rows) / 1e6
    v, w = s.speed_mps, stage.window_m
    x_start = -w - v * 0.5 - 1.0
    seconds = (2 * w + 21.5 + 2.0) / v + 0.5
    n, chunk = int(seconds * 25600), 4096
    best_sim, best_mic = np.inf, np.inf
    for _ in range(3):
        stage = microphone.MicrophoneStage(s, pos, 25600.0, window_m=30.0)
        sims = [Simulator(s, fs_hz=25600.0, seed=k, x_start_m=x_start) for k in (0, 1)]
        t_sim = t_mic = 0.0
        for i in range(0, n, chunk):
            a = time.perf_counter()
            chunks = [sim.advance(min(chunk, n - i)).chunk for sim in sims]
            b = time.perf_counter()
            stage.push(chunks)
            t_mic += time.perf_counter() - b
            t_sim += b - a
        best_sim, best_mic = min(best_sim, t_sim), min(best_mic, t_mic)
    print("rollnoise virtual microphone: stiff-300 coach, 2 rails, 25.6 kHz, window 30 m")
    print(
        f"rail tables: {len(rows)} x {rows[0].shape[0]} rows x {rows[0].shape[1] - 16} lags, {mbytes:.0f} MB"
    )
    print(f"rail tables, cold build: {cold:.1f} s; from the cache: {warm:.2f} s")
    print(
        f"simulated {seconds:.2f} s: two simulators {best_sim / seconds:.3f} s per s, microphone stage "
        f"{best_mic / seconds:.3f} s per s ({best_mic / best_sim:.2f} x the simulators)"
    )
    print(f"real-time factor of simulators + microphone: {seconds / (best_sim + best_mic):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
