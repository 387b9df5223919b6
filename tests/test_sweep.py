"""Sweeps (docs/sweeps.md): the sweep file and its sampling, and runs on a LocalCluster of
worker processes on 127.0.0.1 in which a worker is killed mid-run (deterministically: the
fault hook kills the worker of one run the first time it is half-way), resumption, and runs
that fail with their one-line errors. The bag test needs ROS 2 (marked ``ros``, skipped
without it); the rest runs without ROS (the runs as .npz files), the cluster tests with the
``sweep`` extra (dask, pyarrow)."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from rollnoise_core import scenario_file, spectra
from rollnoise_core import sweep as sweep_mod
from rollnoise_core.sweep import SweepFileError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SMALL = {"duration_s": 0.2, "fs_hz": 12800.0, "ramp_s": 0.05, "chunk_size": 512}


def _sweep(tmp_path, doc, name="sw"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return sweep_mod.load(path)


# ------------------------------------------------------------------------- sweep files


def test_grid_is_the_product_of_the_values_times_the_seeds(tmp_path):
    s = _sweep(
        tmp_path,
        {
            "base": {"case": "soft-300"},
            "seeds": [3, 4],
            "parameters": {
                "speed_kmh": {"values": [200, 250, 300]},
                "pad_stiffness_npm": {"range": [1e8, 1e9], "scale": "log", "steps": 3},
            },
        },
    )
    assert len(s.runs) == 3 * 3 * 2
    pads = sorted({r.scenario.track.pad.stiffness_npm for r in s.runs})
    np.testing.assert_allclose(pads, [1e8, 10**8.5, 1e9], rtol=1e-12)
    speeds = sorted({round(r.scenario.speed_kmh, 9) for r in s.runs})
    assert speeds == [200.0, 250.0, 300.0]
    assert [r.seed for r in s.runs[:4]] == [3, 4, 3, 4]
    assert len({sweep_mod.run_key(r, s.options) for r in s.runs}) == len(s.runs)
    # the rail tables depend on speed and pads, not on the seed
    assert len({sweep_mod.prepare_key(r, s.options) for r in s.runs}) == 9


def test_latin_hypercube_puts_one_point_in_every_stratum(tmp_path):
    n = 16
    s = _sweep(
        tmp_path,
        {
            "base": {"case": "stiff-300"},
            "sampling": "lhs",
            "runs": n,
            "sample_seed": 7,
            "parameters": {
                "speed_kmh": {"range": [100, 300]},
                "roughness_offset_db": {"range": [-20, 0]},
            },
        },
    )
    speed = np.array([r.scenario.speed_kmh for r in s.runs])
    rough = np.array([r.scenario.roughness_offset_db for r in s.runs])
    assert sorted(np.floor((speed - 100) / 200 * n).astype(int)) == list(range(n))
    assert sorted(np.floor((rough + 20) / 20 * n).astype(int)) == list(range(n))


def test_random_draws_are_seeded_and_keep_their_prefix(tmp_path):
    doc = {
        "base": {"case": "stiff-300"},
        "sampling": "random",
        "runs": 5,
        "sample_seed": 11,
        "seeds": {"start": 100, "per_run": True},
        "parameters": {"speed_kmh": {"range": [100, 300]}, "train": {"values": ["wheelset", "bogie"]}},
    }
    a = _sweep(tmp_path, doc)
    b = _sweep(tmp_path, dict(doc, runs=8))
    assert [r.values for r in a.runs] == [r.values for r in b.runs[:5]]
    assert [r.seed for r in b.runs] == list(range(100, 108))
    assert all(100 <= v <= 300 for r in b.runs for k, v in r.values if k == "speed_kmh")


def test_keys_inside_lists_and_a_base_file(tmp_path):
    base = EXAMPLES / "wheelset.yaml"
    s = _sweep(
        tmp_path,
        {"base": str(base), "parameters": {"sensors[0].x_m": {"values": [30.2475, 30.52]}}},
    )
    assert [r.scenario.sensors[0].x_m for r in s.runs] == [30.2475, 30.52]
    assert s.runs[0].scenario.track == scenario_file.load(base).track


@pytest.mark.parametrize(
    "doc, words",
    [
        ({"parameters": {"speed_kmh": {"values": [200, 600]}}}, ["parameters.speed_kmh = 600", "540"]),
        ({"parameters": {"speed_kmh": {"range": [0, 100], "steps": 2}}}, ["speed_kmh = 0", "(0, 540]"]),
        ({"parameters": {"speed": {"values": [1]}}}, ["'speed' is not a scenario key"]),
        ({"parameters": {"sensors[2].x_m": {"values": [1.0]}}}, ["sensors[2].x_m", "has no sensors"]),
        ({"parameters": {"speed_kmh": {"normal": {"mean": 1, "std": 1}}}}, ["normal is only allowed"]),
        ({"parameters": {"speed_kmh": {"range": [100, 200]}}}, ["needs steps"]),
        ({"sampling": "lhs", "parameters": {}}, ["runs: required"]),
        ({"runs": 3}, ["runs: only with sampling random or lhs"]),
        ({"duration_s": 0.3, "ramp_s": 0.5}, ["duration_s = 0.3", "ramp_s = 0.5"]),
        ({"fs_hz": 8000, "f_max_hz": 5000}, ["f_max_hz = 5000", "3200"]),
        ({"seeds": [1, 1]}, ["seeds", "twice"]),
        ({"colour": 1}, ["'colour' not allowed"]),
        ({"base": "missing.yaml"}, ["base = 'missing.yaml'", "cannot be read"]),
    ],
)
def test_bad_sweep_files_get_one_line(tmp_path, doc, words):
    with pytest.raises(SweepFileError) as e:
        _sweep(tmp_path, {"base": {"case": "stiff-300"}} | doc)
    text = str(e.value)
    assert "\n" not in text and text.startswith(str(tmp_path / "sw.yaml"))
    for w in words:
        assert w in text, text


def test_cli_bad_sweep_file_exit_2_one_line_before_any_work(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump({"parameters": {"preload_n": {"values": [1.0]}}}))
    out = tmp_path / "out"
    p = subprocess.run(
        [sys.executable, "-P", "-m", "rollnoise_ros.cli", "sweep", str(f), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "parameters.preload_n = 1.0" in lines[0] and "[1000, 500000] N" in lines[0]
    assert not out.exists()
    from rollnoise_ros.cli import main

    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump({"base": {"case": "stiff-300"}}))
    for args, word in (
        (["--workers", "0"], "--workers = 0"),
        (["--scheduler", "localhost"], "--scheduler = 'localhost'"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--workers and --scheduler"),
    ):
        assert main(["sweep", str(good), "--out", str(out), *args]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("rollnoise: error: ") and word in err, err
    assert not out.exists()


# ------------------------------------------------------------------------- on a cluster


def _needs_ros():
    for module in ("rclpy", "rollnoise_interfaces", "mcap", "rosbags"):
        pytest.importorskip(module, reason="ROS 2 is not installed (docs/ROS.md)")


def _decode(bag_dir, topic):
    from rclpy.serialization import deserialize_message

    from rollnoise_interfaces.msg import VibrationChunk
    from rollnoise_ros.bag import open_bag
    from rollnoise_ros.convert import msg_to_arrays

    out = [
        msg_to_arrays(deserialize_message(m.data, VibrationChunk))
        for m in open_bag(bag_dir).messages([topic])
    ]
    return out


def _fresh_run(scenario, seed: int, n: int) -> dict:
    """The run directly, in a new process as a worker is (a long-lived process was measured to
    differ from fresh ones in the last bits: tests/ros/ros_helpers._in_a_new_process)."""
    import pickle
    import subprocess
    import sys

    code = (
        "import pickle, sys; from rollnoise_core.timedomain import Simulator; "
        "s, seed, n = pickle.loads(sys.stdin.buffer.read()); "
        "c = Simulator(s, fs_hz=12800.0, seed=seed, ramp_s=0.05).advance(n).chunk; "
        "sys.stdout.buffer.write(pickle.dumps({k: c[k] for k in c.names}))"
    )
    done = subprocess.run(
        [sys.executable, "-P", "-c", code],
        input=pickle.dumps((scenario, seed, n)),
        capture_output=True,
        check=True,
    )
    return pickle.loads(done.stdout)


@pytest.mark.serial  # a dask cluster or racing processes: alone
@pytest.mark.ros
def test_six_runs_with_a_worker_killed_mid_run_then_nothing_to_do(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    pq = pytest.importorskip("pyarrow.parquet")
    _needs_ros()
    from rollnoise_core import manifest
    from rollnoise_core import sweeprun as runner
    from rollnoise_ros.bag import verify
    from rollnoise_ros.sweep_bag import BagRunWriter

    s = _sweep(
        tmp_path,
        SMALL
        | {
            "base": {"case": "stiff-300"},
            "seeds": [0, 1, 2],
            "parameters": {"roughness_offset_db": {"values": [-15.0, -5.0]}},
        },
    )
    assert len(s.runs) == 6
    out, marker = tmp_path / "out", tmp_path / "killed-once"
    monkeypatch.setenv(runner.FAULT_ENV, f"run-000002:{marker}")
    res = runner.run_sweep(s, out, workers=2, writer=BagRunWriter())
    assert marker.exists()  # the worker of run-000002 reached the hook and killed itself
    assert (res["ok"], res["failed"], res["pending"], res["ran"]) == (6, 0, 0, 6)
    assert sorted(p.name for p in (out / "runs").iterdir()) == [r.run_id for r in s.runs]
    assert not (out / ".staging").exists()

    table = pq.read_table(out / "manifest.parquet").to_pylist()
    assert [r["run_id"] for r in table] == [r.run_id for r in s.runs]
    n, chunk = 2560, 512
    for spec, row in zip(s.runs, table, strict=True):
        bag = out / row["bag"]
        assert row["status"] == "ok" and row["error"] is None
        assert row["seed"] == spec.seed and row["param/roughness_offset_db"] == spec.values[0][1]
        assert row["bag_sha256"] == manifest.bag_digest(bag)[0]
        assert row["samples"] == n and row["detections"] == [] and row["ground_truth"] == []
        assert all(d.complete and d.damaged_chunks == 0 for d in verify(bag))
        for topic in (
            f"/rollnoise/wheelset_0/{q}"
            for q in ("contact_force", "rail_acceleration", "axlebox_acceleration")
        ):
            chunks = _decode(bag, topic)
            assert [c.first_sample_index for c in chunks] == list(range(0, n, chunk))
    # the killed run, redone by another worker, is the whole run: sample for sample
    spec = s.runs[2]
    ref = _fresh_run(spec.scenario, spec.seed, n)
    got = np.concatenate(
        [c.data[0] for c in _decode(out / "runs" / spec.run_id, "/rollnoise/wheelset_0/rail_acceleration")]
    )
    np.testing.assert_array_equal(got, -ref["wheelset_0/rail_acceleration"])
    # the levels: the same seed 10 dB rougher is 10 dB louder where roughness drives the
    # contact; below ~1 kHz the sleeper-passing excitation (153 Hz and its harmonics on these
    # stiff pads), which does not scale with roughness, adds to it (measured 4.9-7.2 dB there)
    lo = next(r for r in table if r["seed"] == 1 and r["param/roughness_offset_db"] == -15.0)
    hi = next(r for r in table if r["seed"] == 1 and r["param/roughness_offset_db"] == -5.0)
    keys = [k for k in lo if k.startswith("level_db/wheelset_0/contact_force/") and lo[k] is not None]
    bands = [k for k in keys if 1250 <= float(k.rsplit("/", 1)[1]) <= 4000]
    assert len(bands) == 6
    diff = np.array([hi[k] - lo[k] for k in bands])
    assert np.all(np.abs(diff - 10.0) < 1.0), diff

    # a second invocation does no work: no cluster, the same bags and the same manifest
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*")}
    monkeypatch.setattr(runner, "_client", lambda *a: pytest.fail("a cluster was started"))
    again = runner.run_sweep(s, out, workers=2, writer=BagRunWriter())
    assert (again["ran"], again["skipped"], again["ok"]) == (0, 6, 6)
    assert stamps == {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*")}
    assert pq.read_table(out / "manifest.parquet").to_pylist() == table

    # a damaged bag does not verify: it is redone, the others are kept
    mcap = out / "runs" / "run-000004" / "run-000004_0.mcap"
    data = bytearray(mcap.read_bytes())
    data[len(data) // 2] ^= 0xFF
    mcap.write_bytes(bytes(data))
    done, todo = runner.plan(s, out)
    assert [r.run_id for r in todo] == ["run-000004"] and len(done) == 5
    assert not (out / "runs" / "run-000004").exists()


@pytest.mark.ros
def test_the_rollnoise_command_gives_the_sweep_its_bag_writer():
    """The ``rollnoise`` command of the ROS layer injects the bag writer into the core's sweep
    command (no notice); the core's own command line has none (the runs as .npz files)."""
    _needs_ros()
    from rollnoise_core import cli as core_cli
    from rollnoise_core import sweeprun
    from rollnoise_ros.cli import build_parser
    from rollnoise_ros.sweep_bag import BagRunWriter

    args = build_parser().parse_args(["sweep", "sw.yaml", "--out", "out"])
    writer, notice = sweeprun.choose_writer(args.run_writer)
    assert isinstance(writer, BagRunWriter) and writer.kind == "bag" and notice is None
    core = core_cli.build_parser().parse_args(["sweep", "sw.yaml", "--out", "out"])
    writer, notice = sweeprun.choose_writer(core.run_writer)
    assert writer.kind == "npz" and notice.startswith("sweep: this command line has no bag writer; ")


@pytest.mark.serial  # a dask cluster or racing processes: alone
def test_failed_runs_are_recorded_with_their_line_and_the_sweep_goes_on(tmp_path):
    pytest.importorskip("distributed")
    pq = pytest.importorskip("pyarrow.parquet")
    from rollnoise_core import sweeprun as runner  # the runs as .npz files: no ROS needed

    # at 9 kHz the wheel's 4 kHz mode, split by the rotation, is too high from ~150 km/h on
    # (the simulator refuses on the worker); normal draws beyond [-60, 40] dB are refused up
    # front by the scenario
    s = _sweep(
        tmp_path,
        SMALL
        | {
            "fs_hz": 9000.0,
            "f_max_hz": 3600.0,
            "base": {"case": "stiff-300"},
            "sampling": "random",
            "runs": 6,
            "sample_seed": 2,
            "parameters": {
                "speed_kmh": {"values": [50, 200]},
                "roughness_offset_db": {"normal": {"mean": -10.0, "std": 40.0}},
            },
        },
    )
    up_front = [r for r in s.runs if r.error is not None]
    fast = [r for r in s.runs if r.error is None and r.scenario.speed_kmh > 150]
    fine = [r for r in s.runs if r.error is None and r.scenario.speed_kmh < 150]
    assert up_front and fast and fine  # the draws of sample_seed 2 hold all three kinds
    res = runner.run_sweep(s, tmp_path / "out", workers=1)
    assert (res["ok"], res["failed"]) == (len(fine), len(up_front) + len(fast))
    rows = {r["run_id"]: r for r in pq.read_table(tmp_path / "out" / "manifest.parquet").to_pylist()}
    for r in up_front:
        assert rows[r.run_id]["status"] == "failed" and rows[r.run_id]["error"] == r.error
        assert "roughness_offset_db" in r.error and "[-60, 40] dB" in r.error and "\n" not in r.error
    for r in fast:
        err = rows[r.run_id]["error"]
        assert rows[r.run_id]["status"] == "failed" and "fs_hz = 9000: too low for the wheel mode" in err
        assert rows[r.run_id]["bag"] is None and not (tmp_path / "out" / "runs" / r.run_id).exists()
    for r in fine:
        assert rows[r.run_id]["status"] == "ok"
    again = runner.run_sweep(s, tmp_path / "out", workers=1)
    assert again["ran"] == 0 and again["failed"] == len(up_front) + len(fast)


def test_example_sweep_parses():
    s = sweep_mod.load(EXAMPLES / "sweep-speeds.yaml")
    assert all(r.error is None for r in s.runs) and len(s.runs) == 8
    assert spectra.third_octave_centres(*s.options.bands_hz).size == 21


def test_the_voided_sleeper_dataset_draws_each_gap_and_checks_every_run():
    """examples/sweep-voided-sleepers.yaml: 200 Latin-hypercube points, every one a valid
    scenario, each of the three voids with its own gap spread over 0-2 mm."""
    s = sweep_mod.load(EXAMPLES / "sweep-voided-sleepers.yaml")
    assert len(s.runs) == 200 and all(r.error is None for r in s.runs)
    gaps = np.array([[f.gap_m for f in r.scenario.support_faults] for r in s.runs])
    assert gaps.shape == (200, 3) and gaps.min() >= 0.0 and gaps.max() <= 2e-3
    assert all(np.histogram(g, bins=10, range=(0, 2e-3))[0].tolist() == [20] * 10 for g in gaps.T)
    assert len({tuple(g) for g in gaps}) == 200


def test_progress_line_without_a_terminal():
    from rollnoise_core.sweeprun import Progress

    stream = io.StringIO()
    bar = Progress("x", 4, stream=stream, every_s=1e9)
    bar()
    bar(failed=True)
    assert stream.getvalue() == ""  # not a terminal: at most one line per every_s
    bar()
    bar()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "\r" not in lines[0]
    assert "4/4 runs (1 failed)" in lines[0] and "ETA 0:00:00" in lines[0]


@pytest.mark.serial  # a dask cluster or racing processes: alone
def test_a_second_sweep_on_the_same_directory_is_refused(tmp_path):
    pytest.importorskip("distributed")
    from rollnoise_core import sweeprun as runner

    s = _sweep(tmp_path, {"base": {"case": "stiff-300"}})
    (tmp_path / "out").mkdir()
    with runner._Lock(tmp_path / "out"), pytest.raises(ValueError, match="another sweep is writing to it"):
        runner.run_sweep(s, tmp_path / "out", workers=1)


# ------------------------------------------------------------------------- without ROS


def test_numbers_in_a_sweep_file_are_read_as_yaml_1_2(tmp_path):
    """Sweep files are read with the scenario files' YAML 1.2 loader: 1e9 is a float (YAML 1.1,
    yaml.safe_load, reads it as the string '1e9')."""
    f = tmp_path / "sw.yaml"
    f.write_text(
        "base: {case: stiff-300}\nduration_s: 2e0\nparameters:\n  pad_stiffness_npm: {values: [1e9, 3.0e8]}\n"
    )
    s = sweep_mod.load(f)
    assert [r.values for r in s.runs] == [(("pad_stiffness_npm", 1e9),), (("pad_stiffness_npm", 3e8),)]
    assert all(type(v) is float for r in s.runs for _, v in r.values)
    assert [r.scenario.track.pad.stiffness_npm for r in s.runs] == [1e9, 3e8]
    assert s.options.duration_s == 2.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("parameters: [\n")
    with pytest.raises(SweepFileError, match=r"^sweep file .*bad.yaml': not valid YAML at line 2$"):
        sweep_mod.load(bad)


@pytest.mark.slow
def test_a_run_task_writes_an_npz_that_verifies(tmp_path):
    """The ROS-free run writer, run by the run task in this process (no dask): the .npz has
    the wheelset channels and each stream at its own rate, cut to the run, and the run's
    record verifies until a byte of the .npz changes."""
    from rollnoise_core import manifest, sweeprun

    s = _sweep(
        tmp_path,
        SMALL
        | {
            "base": {
                "case": "stiff-300",
                "measurements": [
                    {"name": "axle", "channel": "wheelset_0/axlebox_acceleration", "fs_hz": 4000}
                ],
            },
            "chunk_size": 700,
        },
    )
    spec, o = s.runs[0], s.options
    rec = sweeprun.run_task(spec, o, str(tmp_path / "out"), None, None)
    assert rec["status"] == "ok", rec
    run_dir = tmp_path / "out" / "runs" / spec.run_id
    assert rec["output"] == "npz" and rec["npz"] == f"runs/{spec.run_id}/{spec.run_id}.npz"
    assert {p.name for p in run_dir.iterdir()} == {f"{spec.run_id}.npz", manifest.RECORD_FILE}
    assert (rec["npz_sha256"], rec["npz_bytes"]) == manifest.run_digest(run_dir)
    with np.load(tmp_path / "out" / rec["npz"]) as z:
        assert z["wheelset_0/rail_acceleration"].size == o.n_samples == rec["samples"]
        assert str(z["run_key"]) == rec["run_key"] and float(z["fs_hz"]) == o.fs_hz
        axle = z["measured/axle/axle"]
        assert float(z["measured/axle/fs_hz"]) == 4000.0
        first = int(z["measured/axle/first_sample_index"])
        assert 0 < axle.size and first + axle.size <= o.n_samples * 4000.0 / o.fs_hz
    key = sweep_mod.run_key(spec, o)
    assert sweeprun.verified_record(run_dir, key) == rec
    npz = tmp_path / "out" / rec["npz"]
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0xFF
    npz.write_bytes(bytes(data))
    assert sweeprun.verified_record(run_dir, key) is None


@pytest.mark.serial  # a dask cluster or racing processes: alone
@pytest.mark.slow
def test_a_sweep_without_ros_writes_npz_runs_and_the_manifest(tmp_path, monkeypatch, capsys):
    """``rollnoise sweep`` where ROS 2 is missing (rclpy and the message package made
    unimportable): one line on stderr says so, every run is an .npz (the same samples as a
    fresh simulator's), the manifest has every run; a second invocation does no work, and a
    writer of bags refuses the directory."""
    pytest.importorskip("distributed")
    pq = pytest.importorskip("pyarrow.parquet")
    from rollnoise_core import sweeprun
    from rollnoise_ros.cli import main

    for module in ("rclpy", "rclpy.serialization", "rollnoise_interfaces", "rollnoise_interfaces.msg"):
        monkeypatch.setitem(sys.modules, module, None)  # import fails: "ROS 2 is not installed"
    f = tmp_path / "sw.yaml"
    f.write_text(yaml.safe_dump(SMALL | {"base": {"case": "stiff-300"}, "seeds": [0, 5]}))
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == 0
    cap = capsys.readouterr()
    err = cap.err.splitlines()
    assert err[0] == "sweep: ROS 2 is not installed; runs are written as .npz files instead of bags"
    assert all(line.startswith("sweep sw [") for line in err[1:]), err
    assert "2 runs, 2 run now, 0 done before; 2 ok, 0 failed, 0 pending" in cap.out
    rows = pq.read_table(out / "manifest.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["ok", "ok"] and [r["seed"] for r in rows] == [0, 5]
    for row in rows:
        assert row["output"] == "npz" and row["bag"] is None and row["npz_sha256"].startswith("sha256:")
        assert row["samples"] == 2560 and any(k.startswith("level_db/wheelset_0/") for k in row)
    spec = sweep_mod.load(f).runs[1]
    ref = _fresh_run(spec.scenario, spec.seed, 2560)
    with np.load(out / rows[1]["npz"]) as z:
        np.testing.assert_array_equal(z["wheelset_0/rail_acceleration"], ref["wheelset_0/rail_acceleration"])
    monkeypatch.setattr(sweeprun, "_client", lambda *a: pytest.fail("a cluster was started"))
    assert main(["sweep", str(f), "--out", str(out)]) == 0
    assert "2 runs, 0 run now, 2 done before" in capsys.readouterr().out

    class Bags:
        kind, description = "bag", "bags"

    with pytest.raises(
        ValueError, match="run-000000 there was written by the npz run writer, this sweep writes bags"
    ):
        sweeprun.plan(sweep_mod.load(f), out, writer=Bags())


def test_without_dask_the_sweep_command_says_what_to_install(tmp_path, monkeypatch, capsys):
    from rollnoise_core import cli as core_cli
    from rollnoise_core import sweeprun
    from rollnoise_ros.cli import main

    f = tmp_path / "sw.yaml"
    f.write_text(yaml.safe_dump({"base": {"case": "stiff-300"}}))
    for module in ("dask.distributed", "pyarrow"):
        with monkeypatch.context() as m:
            m.setitem(sys.modules, module, None)
            for entry in (main, core_cli.main):
                assert entry(["sweep", str(f), "--out", str(tmp_path / "out")]) == 2
                err = capsys.readouterr().err
                assert err == f"rollnoise: error: {sweeprun.NEEDS}\n"
                assert sweeprun.NEEDS == (
                    "sweep: needs dask.distributed and pyarrow (pip install 'rollnoise[sweep]')"
                )
    assert not (tmp_path / "out").exists()


_CACHE_CHILD = """
import os, sys, time
from pathlib import Path
import numpy as np
from rollnoise_core import cache
log, go = Path(sys.argv[1]), Path(sys.argv[2])
def build():
    with open(log, "a") as fh:
        fh.write(f"{os.getpid()}\\n")
    time.sleep(1.0)
    return {"x": np.arange(5.0)}
print("ready", flush=True)
while not go.exists():
    time.sleep(0.01)
arrays, info = cache.load_or_build("probe", "the same entry", build)
assert list(arrays["x"]) == [0.0, 1.0, 2.0, 3.0, 4.0]
print("cached" if info.from_cache else "built", flush=True)
"""


@pytest.mark.serial  # a dask cluster or racing processes: alone
def test_the_cache_builds_an_entry_once_when_processes_miss_it_together(tmp_path):
    env = dict(os.environ, ROLLNOISE_CACHE=str(tmp_path / "cache"))
    log, go = tmp_path / "builds.log", tmp_path / "go"
    procs = [
        subprocess.Popen(
            [sys.executable, "-P", "-c", _CACHE_CHILD, str(log), str(go)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(3)
    ]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    go.touch()  # all three miss the entry at the same moment
    results = sorted(p.communicate(timeout=60)[0].strip() for p in procs)
    assert [p.returncode for p in procs] == [0, 0, 0]
    assert results == ["built", "cached", "cached"]
    assert len(log.read_text().split()) == 1


def test_manifest_rows_of_ground_truth_and_detections():
    """The defects' events and the detector's detections become manifest rows with the event
    schema: type, wheelset, index, time, position, severity and confidence in their columns,
    the rest (with NaN as null) in details_json."""
    import json as _json
    import math

    from rollnoise_core import manifest
    from rollnoise_core.defects import GroundTruthEvent
    from rollnoise_core.monitoring import Detection

    e = GroundTruthEvent("flat_impact", 1, 5120, 0.2, 31.5, 0, {"type": "wheel_flat", "length_m": 0.04})
    d = Detection("wheel_flat", 5121, 0.40008, 1, 0.037, 0.93, peak_force_n=2.1e5, channel=3)
    (g,) = manifest.ground_truth([e])
    (k,) = manifest.detections([d])
    names = {n for n, _ in manifest.EVENT_FIELDS}
    assert set(g) == names and set(k) == names
    assert (g["kind"], g["wheelset"], g["sample_index"], g["time_s"], g["position_m"]) == (
        "flat_impact",
        1,
        5120,
        0.2,
        31.5,
    )
    assert _json.loads(g["details_json"]) == {"defect": 0, "type": "wheel_flat", "length_m": 0.04}
    assert (k["kind"], k["wheelset"], k["value"], k["score"], k["channel"]) == (
        "wheel_flat",
        1,
        0.037,
        0.93,
        "3",
    )
    extra = _json.loads(k["details_json"])
    assert extra["peak_force_n"] == 2.1e5 and extra["dynamic_ratio"] is None and math.isnan(k["position_m"])
