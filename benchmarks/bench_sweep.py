"""Benchmark of ``rollnoise sweep`` (prints figures; no pass/fail).

Runs of 10 s (simulated) of examples/wheelset.yaml (one wheelset, soft-300, a midspan rail
accelerometer) at 25.6 kHz, each writing its bag (without ROS 2: its .npz; ``--writer``) and
its features, through the sweep's code path (rollnoise_core.sweeprun.run_sweep) on a
LocalCluster of worker processes bound to 127.0.0.1:

1. throughput: runs per hour with 1 and with 2 worker processes (target: >= 1.8x with 2 on
   this 2-core machine), each on a cluster started and warmed (numba kernels loaded, table
   cache filled) beforehand, so that the figure is the steady rate of a long sweep; the
   cluster start-up is printed on its own. Repeated ``--repeats`` times, interleaved;
2. overhead per task: the same run executed directly in this process (run_task, no dask)
   against the wall time per run of the 1-worker sweep (target: <= 5 % of a 10 s run); and,
   for reference, what the run's output and the level features cost on top of the bare
   simulation (Simulator.spans alone).

The machine is shared: compare the ratios of one invocation. Every process gets a temporary
ROLLNOISE_CACHE; no ROS node is started.
Usage: .venv/bin/python benchmarks/bench_sweep.py [--runs 24] [--repeats 2] [--seconds 10]
       [--writer auto|bag|npz]      (quick check: --runs 2 --repeats 1 --seconds 1)
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def make_sweep(n_runs: int, seconds: float, tag: str):
    from rollnoise_core import sweep as sweep_mod

    doc = {
        "name": f"bench-{tag}",
        "base": str(EXAMPLES / "wheelset.yaml"),
        "seeds": list(range(n_runs)),
        "duration_s": seconds,
        "fs_hz": 25600.0,
    }
    return sweep_mod.parse(doc, f"bench-{tag}")


def run_writer(choice: str):
    """The run writer of ``--writer``: auto = the bag writer if ROS 2 imports, else .npz."""
    from rollnoise_core.runwriter import NpzRunWriter

    if choice == "npz":
        return NpzRunWriter()
    from rollnoise_ros import sweep_bag

    writer = sweep_bag.available()
    if writer is None and choice == "bag":
        raise SystemExit("bench_sweep: --writer bag: ROS 2 is not installed")
    return writer or NpzRunWriter()


def timed_sweep(sweep, out: Path, scheduler: str, writer) -> tuple[float, float, float]:
    """Wall time of the sweep, and the mean and the median wall time of its run tasks inside
    the workers (the manifest's wall_time_s)."""
    import pyarrow.parquet as pq

    from rollnoise_core import sweeprun as runner

    t = time.perf_counter()
    with open(os.devnull, "w") as quiet:
        res = runner.run_sweep(sweep, out, scheduler=scheduler, stream=quiet, writer=writer)
    wall = time.perf_counter() - t
    assert res["ok"] == len(sweep.runs), res
    tasks = pq.read_table(out / "manifest.parquet", columns=["wall_time_s"]).column(0).to_pylist()
    return wall, sum(tasks) / len(tasks), statistics.median(tasks)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=24, help="runs per measured sweep")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--writer", choices=("auto", "bag", "npz"), default="auto", help="what a run writes")
    a = ap.parse_args()
    logging.getLogger("distributed").setLevel(logging.ERROR)  # the clusters' start/stop chatter
    work = Path(tempfile.mkdtemp(prefix="rollnoise-bench-sweep-"))
    os.environ["ROLLNOISE_CACHE"] = str(work / "cache")
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from rollnoise_core import sweeprun as runner
    from rollnoise_core.sweep import prepare_key

    writer = run_writer(a.writer)
    print(f"runs written as {writer.description}")
    try:
        probe = make_sweep(1, a.seconds, "probe")
        spec, o = probe.runs[0], probe.options
        t = time.perf_counter()
        assert runner.prepare(spec.scenario, o, None) is None
        print(f"table build (cold cache, once per sweep): {time.perf_counter() - t:.2f} s")
        assert len({prepare_key(r, o) for r in make_sweep(a.runs, a.seconds, "x").runs}) == 1

        # 2. the run in this process, no dask: the reference of the overhead
        from rollnoise_core.timedomain import Simulator

        def direct_run(tag) -> float:
            t = time.perf_counter()
            rec = runner.run_task(spec, o, str(work / f"direct-{tag}"), None, None, writer)
            assert rec["status"] == "ok", rec
            shutil.rmtree(work / f"direct-{tag}")
            return time.perf_counter() - t

        direct = [direct_run(i) for i in range(3)]
        bare = []
        for _ in range(3):
            t = time.perf_counter()
            sim = Simulator(spec.scenario, fs_hz=o.fs_hz, seed=0, ramp_s=o.ramp_s, f_max_hz=o.f_max_hz)
            for _ in sim.spans(o.n_samples, o.chunk_size):
                pass
            bare.append(time.perf_counter() - t)
        t_direct, t_bare = min(direct), min(bare)
        print(
            f"one {a.seconds:g} s run in this process: {t_direct:.3f} s with {writer.kind} and features "
            f"(bare simulation {t_bare:.3f} s; {writer.kind} + features "
            f"{100 * (t_direct / t_bare - 1):.0f} % on top)"
        )

        # 1. throughput on warmed clusters, interleaved (and direct runs between them: the
        # machine is shared, so each comparison is made under the same load)
        rates = {1: [], 2: []}
        overhead = []  # (sweep wall per run, mean task wall in the worker, direct run), 1 worker
        clusters = {}
        for n in (1, 2):
            t = time.perf_counter()
            client, cluster = runner._client(n, None)
            clusters[n] = (client, cluster)
            print(
                f"LocalCluster of {n} worker process(es) on 127.0.0.1 started in "
                f"{time.perf_counter() - t:.2f} s"
            )
            timed_sweep(
                make_sweep(2 * n, 0.6, f"warm{n}"), work / f"warm{n}", cluster.scheduler_address, writer
            )
        for rep in range(a.repeats):
            for n in (1, 2):
                sw = make_sweep(a.runs, a.seconds, f"{n}w{rep}")
                wall, task, task_median = timed_sweep(
                    sw, work / f"sweep-{n}w-{rep}", clusters[n][1].scheduler_address, writer
                )
                rates[n].append(a.runs / wall * 3600.0)
                rate = rates[n][-1]
                line = f"  repeat {rep}: {n} worker(s): {a.runs} runs in {wall:.2f} s = {rate:.0f} runs/h"
                if n == 1:
                    ref = statistics.median(direct_run(f"{rep}-{k}") for k in range(5))
                    overhead.append((wall / a.runs - task, task, task_median, ref))
                    line += (
                        f" (task in the worker: mean {task:.3f} s, median {task_median:.3f} s; the same "
                        f"run directly in this process: median of 5 {ref:.3f} s)"
                    )
                print(line)
                shutil.rmtree(work / f"sweep-{n}w-{rep}")
        for client, cluster in clusters.values():
            client.close()
            cluster.close()
        r1, r2 = max(rates[1]), max(rates[2])
        print(
            f"runs per hour ({a.seconds:g} s runs, best of {a.repeats}): 1 worker {r1:.0f}, "
            f"2 workers {r2:.0f}"
        )
        pairs = ", ".join(f"{b / x:.2f}x" for x, b in zip(rates[1], rates[2], strict=True))
        print(f"speed-up with 2 workers: {r2 / r1:.2f}x (best/best; per repeat {pairs}); target >= 1.8x")
        outside, task, task_median, ref = min(overhead)
        print(
            f"overhead per task (1 worker, best repeat): {1000 * outside:.0f} ms outside the task "
            f"(scheduling, transfer, driver, the prepare task and the manifest shared out) = "
            f"{100 * outside / task:.1f} % of the {a.seconds:g} s run's {task:.3f} s; target <= 5 %"
        )
        ratios = ", ".join(f"{100 * (m / r - 1):+.0f} %" for _, _, m, r in overhead)
        print(f"task in a worker vs the same run directly (medians, per repeat): {ratios}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
