"""``rollnoise sweep``: the runs of a sweep file on dask.distributed, one bag each, and the
Parquet manifest of their features (docs/sweeps.md).

    rollnoise sweep examples/sweep-speeds.yaml --out sweeps/speeds [--workers 2]
    rollnoise sweep SWEEP.yaml --out /shared/sweeps/x --scheduler tcp://HOST:8786

The output directory::

    runs/<run id>/              a bag per run (rosbag2 MCAP: metadata.yaml, <run id>_0.mcap)
                                and its record rollnoise-run.json (outputs and features)
    failed/<run id>.json        the record of a run that failed (its one-line error)
    manifest.parquet            one row per run (rollnoise_core.manifest)
    .staging/                   runs being written; a run's bag directory is renamed into
                                runs/ only when complete, so runs/ never holds a partial bag

By default the runs go to a ``LocalCluster`` of worker processes (one thread each), its
scheduler, workers and HTTP routes bound to 127.0.0.1 (random ports); ``--scheduler`` uses
an existing cluster, whose workers must see the output directory (and the table cache, to
share it) at the same paths. The tasks are
one ``prepare`` per distinct set of rail tables (rollnoise_core.sweep.prepare_key: it builds
them into the table cache) and one task per run, submitted when its prepare task is done (as
data, not as a dependency, so that dask does not keep the runs near it), so every table is
built once per cache directory (the cache also builds an entry once when processes miss it
together: rollnoise_core.cache).

A bag holds what the simulator node publishes (rollnoise_ros.topics): the three
single-channel VibrationChunk topics of the leading wheelset (REP-103 signs) and the latched
Scenario message, plus one multi-channel VibrationChunk topic per output stream of the
scenario (``/rollnoise/trackside/<sensor>``, ``/rollnoise/measured/<name>``; vertical
kinematics negated to z up as for the node's channels, forces as computed). Stamps start at
:data:`T0_NS` (a fixed epoch: a rerun has the same stamps and samples; not the same bytes,
since rclpy's CDR serialisation leaves the alignment padding after strings uninitialised); a
chunk's log time is the time after its last sample, when a real-time stream would publish it.
"""

from __future__ import annotations

import fcntl
import logging
import os
import re
import shutil
import signal
import sys
import time
import uuid
from pathlib import Path

from rollnoise_core import fileio, manifest, validate
from rollnoise_core import sweep as sweep_mod
from rollnoise_core.chunk import Chunk
from rollnoise_core.sweep import RunOptions, RunSpec, Sweep, prepare_key, run_key

T0_NS = 946_684_800 * 10**9  # 2000-01-01T00:00:00Z: stamp of sample 0 of every run
#: Fault injection for the tests: ``<run id>:<marker file>`` makes the worker running that
#: run kill itself (SIGKILL) half-way through, once: the marker file records that it did.
FAULT_ENV = "ROLLNOISE_SWEEP_FAULT"
#: Environment of the LocalCluster's worker processes: single-threaded numba per task (dask
#: itself sets OMP_NUM_THREADS, MKL_NUM_THREADS and OPENBLAS_NUM_THREADS to 1).
WORKER_ENV = {"NUMBA_NUM_THREADS": "1"}
#: dask's workers set MALLOC_TRIM_THRESHOLD_=65536 (its config distributed.nanny.pre-spawn-
#: environ) to hand freed memory back to the OS; with it a run's many chunk-sized numpy
#: allocations take 35-45 % longer (measured, benchmarks/bench_sweep.py), so it is unset.
DASK_CONFIG = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
_SCHEDULER_RE = re.compile(r"(tcp|tls)://\S+:\d+")


# --------------------------------------------------------------------------- the tasks


def _task_setup(cache_dir: str | None):
    """In the worker: the shared table cache, and single-threaded numba."""
    if cache_dir is not None:
        os.environ["ROLLNOISE_CACHE"] = cache_dir
    import numba

    numba.set_num_threads(1)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if isinstance(exc, ValueError) else f"{type(exc).__name__}: {text}"


def prepare(scenario, options: RunOptions, cache_dir: str | None) -> str | None:
    """Task: build the run's rail model and sensor tables into the cache (by constructing
    its Simulator). Returns None, or the one-line reason the simulator refused it."""
    from rollnoise_core.timedomain import Simulator

    _task_setup(cache_dir)
    try:
        Simulator(scenario, fs_hz=options.fs_hz, ramp_s=options.ramp_s, f_max_hz=options.f_max_hz)
    except Exception as exc:  # any refusal becomes the runs' one-line error
        return _one_line(exc)
    return None


def verified_record(bag_dir: Path, key: str) -> dict | None:
    """The record of a finished run if it is the run of ``key`` and its bag still has the
    content hash the record gives; None otherwise."""
    rec = manifest.read_record(bag_dir / manifest.RECORD_FILE)
    if rec is None or rec.get("run_key") != key or rec.get("status") != "ok":
        return None
    try:
        digest, _ = manifest.bag_digest(bag_dir)
    except OSError:
        return None
    return rec if digest == rec.get("bag_sha256") else None


def run_task(
    spec: RunSpec, options: RunOptions, out: str, cache_dir: str | None, refusal: str | None
) -> dict:
    """Task: one run. Writes its bag under ``out/.staging``, then renames it to
    ``out/runs/<run id>``; returns its record (status ok, or failed with the one-line error).
    ``refusal`` is the result of its prepare task (None, or the simulator's refusal)."""
    _task_setup(cache_dir)
    out_dir = Path(out)
    final = out_dir / "runs" / spec.run_id
    key = run_key(spec, options)
    if final.exists():  # an earlier attempt of this task completed it (a task may run twice)
        rec = verified_record(final, key)
        if rec is not None:
            return rec
    if refusal is not None:
        return _failed(spec, key, refusal, 0.0)
    t0 = time.perf_counter()
    stage = out_dir / ".staging" / f"{spec.run_id}.{uuid.uuid4().hex[:12]}"
    bag_dir = stage / spec.run_id
    try:
        rec = _simulate(spec, options, bag_dir, key)
        rec["wall_time_s"] = time.perf_counter() - t0
        manifest.write_record(bag_dir / manifest.RECORD_FILE, rec)
        final.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.rename(bag_dir, final)
        except OSError:  # another attempt got there first: keep the one that verifies
            other = verified_record(final, key)
            if other is None:
                raise
            rec = other
        return rec
    except Exception as exc:
        return _failed(spec, key, _one_line(exc), time.perf_counter() - t0)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _failed(spec: RunSpec, key: str, error: str, wall: float) -> dict:
    return {"run_id": spec.run_id, "run_key": key, "status": "failed", "error": error, "wall_time_s": wall}


def _fault_marker(run_id: str) -> Path | None:
    value = os.environ.get(FAULT_ENV, "")
    target, _, marker = value.partition(":")
    return Path(marker) if target == run_id and marker else None


def _fault(marker: Path):
    try:
        os.close(os.open(marker, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
    except FileExistsError:
        return  # the fault happened already: this is the retry
    os.kill(os.getpid(), signal.SIGKILL)


def _simulate(spec: RunSpec, o: RunOptions, bag_dir: Path, key: str) -> dict:
    from rclpy.serialization import serialize_message

    from rollnoise_core.monitoring import Monitor
    from rollnoise_core.timedomain import Simulator
    from rollnoise_ros import rosenv
    from rollnoise_ros import topics as T
    from rollnoise_ros.bag import BagWriter, qos_to_dict
    from rollnoise_ros.convert import chunk_to_msg, sample_time_ns, scenario_to_msg

    rosenv.ament_prefix()  # the message definitions are looked up in the ament index
    s = spec.scenario
    sim = Simulator(s, fs_hz=o.fs_hz, seed=spec.seed, ramp_s=o.ramp_s, f_max_hz=o.f_max_hz)
    fs = sim.fs
    levels = manifest.BandLevels(o)
    writer = BagWriter(bag_dir, custom_data={"rollnoise.run_id": spec.run_id, "rollnoise.run_key": key})
    chunk_qos = [qos_to_dict(T.qos("chunk"))]
    specs = T.scenario_channels(s)  # the topics the simulator node publishes for s
    for ch in specs:
        writer.add_topic(T.absolute(ch.topic), T.VIBRATION_CHUNK_TYPE, chunk_qos)
    scenario_topic = T.absolute(T.SCENARIO_TOPIC)
    writer.add_topic(scenario_topic, T.SCENARIO_TYPE, [qos_to_dict(T.qos("scenario"))])
    m = scenario_to_msg(s, 0, T0_NS, fs, spec.seed, str(spec.scenario_data.get("case", "stiff-300")))
    writer.write(scenario_topic, serialize_message(m), T0_NS)
    monitor = Monitor.for_simulator(sim)
    events, found = [], []
    fault = _fault_marker(spec.run_id)
    n_total, done, seq = o.n_samples, 0, 0
    try:
        while done < n_total:
            c = sim.step(min(o.chunk_size, n_total - done))
            streams = sim.take_streams()
            levels.push(c.names, c)
            for name, sc in streams.items():
                levels.push(
                    [f"{name}/{q}" for q in sc.names] if name.startswith("trackside/") else [name], sc
                )
            for ch in specs:
                src = c if not ch.stream else streams.get(ch.stream)
                if src is None:  # a stream that completed nothing in this chunk
                    continue
                row = src[ch.core_channel] * ch.quantity.sign
                view = Chunk(src.first_sample_index, src.fs_hz, (ch.name,), (ch.quantity.unit,), row[None, :])
                stamp = sample_time_ns(T0_NS, src.first_sample_index, src.fs_hz)
                log = sample_time_ns(T0_NS, src.first_sample_index + src.n_samples, src.fs_hz)
                msg = chunk_to_msg(view, stamp, frame_id=ch.frame)
                writer.write(T.absolute(ch.topic), serialize_message(msg), log, sequence=seq)
            events += [e for e in sim.take_events() if e.sample_index < n_total]
            found += monitor.push(c, streams)
            done += c.n_samples
            seq += 1
            if fault is not None and 2 * done >= n_total:
                _fault(fault)
    finally:
        writer.close()
    digest, nbytes = manifest.bag_digest(bag_dir)
    lv = levels.levels()
    return {
        "run_id": spec.run_id,
        "run_key": key,
        "status": "ok",
        "error": None,
        "bag": f"runs/{spec.run_id}",
        "bag_sha256": digest,
        "bag_bytes": nbytes,
        "samples": done,
        "lost_contact_samples": int(sim.lost_contact_samples),
        "levels": lv,
        "ground_truth": manifest.ground_truth(events),
        "detections": manifest.detections(found),
    }


# --------------------------------------------------------------------------- the driver


class Progress:
    """A progress line on stderr: done/total, failures, runs per hour and the ETA. On a
    terminal it is redrawn in place; otherwise a line at most every ``every_s`` seconds."""

    def __init__(self, name: str, todo: int, stream=None, every_s: float = 10.0):
        self.name, self.todo = name, todo
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self.t0 = time.monotonic()
        self.done = self.failed = 0
        self.last = self.t0

    def __call__(self, failed: bool = False):
        """One more run finished."""
        self.done += 1
        self.failed += int(failed)
        now = time.monotonic()
        left = self.todo - self.done
        if not (self.tty or left == 0 or now - self.last >= self.every_s):
            return
        self.last = now
        elapsed = now - self.t0
        rate = self.done / elapsed * 3600.0 if elapsed > 0 else 0.0
        eta = _hms(left / rate * 3600.0) if rate > 0 else "--:--:--"
        width = 24
        bar = "#" * (self.done * width // self.todo)
        line = (
            f"sweep {self.name} [{bar:<{width}}] {self.done}/{self.todo} runs ({self.failed} failed), "
            f"{rate:.0f} runs/h, ETA {eta}"
        )
        end = "\n" if not self.tty or left == 0 else ""
        self.stream.write(("\r" if self.tty else "") + line + end)
        self.stream.flush()


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


class _Lock:
    """An exclusive lock on the output directory (one sweep writes to it at a time)."""

    def __init__(self, out: Path):
        self.path = out / ".lock"

    def __enter__(self):
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise ValueError(f"--out = {str(self.path.parent)!r}: another sweep is writing to it") from None
        return self

    def __exit__(self, *exc):
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)
        return False


def plan(sweep: Sweep, out: Path, retry_failed: bool = False) -> tuple[dict[str, dict], list[RunSpec]]:
    """What exists already: records of the runs that are done (their bag verifies) or failed
    for good (same run key; refused up front, or failed before and ``retry_failed`` is off),
    and the runs still to do. A damaged or incomplete bag is removed (it is redone). Raises a
    one-line ValueError if ``out`` holds a run of another sweep."""
    done: dict[str, dict] = {}
    todo: list[RunSpec] = []
    for spec in sweep.runs:
        key = run_key(spec, sweep.options)
        final = out / "runs" / spec.run_id
        if final.exists():
            rec = manifest.read_record(final / manifest.RECORD_FILE)
            if rec is not None and rec.get("run_key") != key:
                raise ValueError(
                    f"--out = {str(out)!r}: {spec.run_id} there is a run of another sweep (other "
                    "parameters or options); use a new --out directory"
                )
            rec = verified_record(final, key)
            if rec is not None:
                done[spec.run_id] = rec
                continue
            shutil.rmtree(final)  # no record or the hash does not match: redone
        if spec.error is not None:
            done[spec.run_id] = _failed(spec, key, spec.error, 0.0)
            continue
        rec = manifest.read_record(out / "failed" / f"{spec.run_id}.json")
        if rec is not None and rec.get("run_key") == key and not retry_failed:
            done[spec.run_id] = rec
            continue
        todo.append(spec)
    return done, todo


def run_sweep(
    sweep: Sweep,
    out,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    cache_dir: str | None = None,
    stream=None,
) -> dict:
    """Run every run of ``sweep`` that is not done yet and write the manifest; returns
    ``{"runs", "ran", "skipped", "ok", "failed", "pending", "manifest"}``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with _Lock(out):
        shutil.rmtree(out / ".staging", ignore_errors=True)  # a killed earlier sweep's leftovers
        records, todo = plan(sweep, out, retry_failed)
        skipped = len(records)
        try:
            for rec in records.values():
                if rec["status"] == "failed":
                    _keep_failed(out, rec)
            if todo:
                _execute(sweep, out, todo, records, workers, scheduler, cache_dir, stream)
        finally:
            path = _write_manifest(sweep, out, records)
            shutil.rmtree(out / ".staging", ignore_errors=True)
    status = [r["status"] for r in records.values()]
    return {
        "runs": len(sweep.runs),
        "ran": len(records) - skipped,
        "skipped": skipped,
        "ok": status.count("ok"),
        "failed": status.count("failed"),
        "pending": len(sweep.runs) - len(records),
        "manifest": str(path),
    }


def _keep_failed(out: Path, rec: dict):
    path = out / "failed" / f"{rec['run_id']}.json"
    if manifest.read_record(path) != rec:
        manifest.write_record(path, rec)


def _client(workers, scheduler):
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler, timeout="30s"), None
    n = workers or os.cpu_count() or 1
    with dask.config.set(DASK_CONFIG):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",  # the scheduler's HTTP routes (health, metrics)
            silence_logs=logging.ERROR,
            env=dict(WORKER_ENV),
        )
    return Client(cluster), cluster


def _execute(sweep, out, todo, records, workers, scheduler, cache_dir, stream):
    from dask.distributed import as_completed

    o = sweep.options
    client, cluster = _client(workers, scheduler)
    token = uuid.uuid4().hex[:8]
    bar = Progress(sweep.name, len(todo), stream)
    try:
        groups: dict[str, list[RunSpec]] = {}
        for spec in todo:
            groups.setdefault(prepare_key(spec, o), []).append(spec)
        pending = as_completed()
        prepares, runs = {}, {}
        for pk, specs in groups.items():
            f = client.submit(
                prepare, specs[0].scenario, o, cache_dir, key=f"prepare-{pk[:16]}-{token}", pure=False
            )
            prepares[f] = pk
            pending.add(f)
        for f in pending:
            if f in prepares:  # its tables are in the cache: its runs go (with the refusal, if any)
                try:
                    refusal = f.result()
                except Exception as exc:  # the prepare task's worker kept dying
                    refusal = _one_line(exc)
                for spec in groups[prepares.pop(f)]:
                    g = client.submit(
                        run_task,
                        spec,
                        o,
                        str(out),
                        cache_dir,
                        refusal,
                        key=f"{spec.run_id}-{token}",
                        pure=False,
                    )
                    runs[g] = spec
                    pending.add(g)
                continue
            spec = runs.pop(f)
            try:
                rec = f.result()
            except Exception as exc:  # the task itself never raises: its worker kept dying
                rec = _failed(spec, run_key(spec, o), _one_line(exc), 0.0)
            records[spec.run_id] = rec
            if rec["status"] == "failed":
                _keep_failed(out, rec)
            else:
                (out / "failed" / f"{spec.run_id}.json").unlink(missing_ok=True)
            bar(failed=rec["status"] == "failed")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _write_manifest(sweep: Sweep, out: Path, records: dict) -> Path:
    rows = []
    for spec in sweep.runs:
        row = manifest.base_row(spec, sweep)
        row |= records.get(spec.run_id, {"status": "pending"})
        row["run_key"] = run_key(spec, sweep.options)
        rows.append(row)
    return manifest.write_manifest(out / "manifest.parquet", rows, sweep)


def cmd_sweep(args) -> int:
    """``rollnoise sweep``: checks everything before any work (one-line errors)."""
    sweep = sweep_mod.load(args.sweep)
    fileio.check_output("--out", args.out, directory=True)
    if args.scheduler is not None:
        if args.workers is not None:
            raise ValueError("--workers and --scheduler: give one of them (a cluster has its own workers)")
        if not _SCHEDULER_RE.fullmatch(args.scheduler):
            raise ValueError(f"--scheduler = {args.scheduler!r}: must be tcp://HOST:PORT or tls://HOST:PORT")
    workers = None if args.workers is None else validate.integer("--workers", args.workers, 1, 1024)
    cache_dir = None
    if args.cache is not None:
        cache_dir = str(fileio.check_output("--cache", args.cache, directory=True).resolve())
    s = run_sweep(sweep, args.out, workers, args.scheduler, args.retry_failed, cache_dir)
    print(
        f"sweep {sweep.name}: {s['runs']} runs, {s['ran']} run now, {s['skipped']} done before; "
        f"{s['ok']} ok, {s['failed']} failed, {s['pending']} pending; manifest {s['manifest']}"
    )
    return 0
