"""The simulator node in real multi-process pipelines (real rclpy, network-safe env, see
ros_helpers): simulator -> record -> replay round trip bit for bit against a direct
rollnoise_core run; runtime parameter changes without a gap, rejected changes; spectra
equal to an offline computation; SIGINT/SIGKILL of the recorder with the simulator as source.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import ros_helpers as H

FS = 25600.0
N = 1024
SEED = 5


def chunk_topics():

    return H.CHUNK_TOPICS


def check_stream(msgs_by_topic, expected, n_chunks, t0_ns=None):
    """Chunks of each topic: contiguous from 0, REP-103 data equal to `expected` bit for bit,
    stamps t0 + index/fs exactly."""
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import msg_to_arrays, sample_time_ns

    for spec in T.channels(1):
        arrs = [
            m if hasattr(m, "stamp_ns") else msg_to_arrays(m) for m in msgs_by_topic[T.absolute(spec.topic)]
        ]
        assert len(arrs) == n_chunks, (T.absolute(spec.topic), len(arrs))
        H.assert_contiguous([a.first_sample_index for a in arrs], N)
        assert all(
            a.names == (spec.name,) and a.units == (spec.quantity.unit,) and a.fs_hz == FS for a in arrs
        )
        data = np.concatenate([a.data[0] for a in arrs])
        assert H.same_bits(data, expected[spec.name][: data.size]), spec.name
        if t0_ns is not None:
            assert [a.stamp_ns for a in arrs] == [
                sample_time_ns(t0_ns, a.first_sample_index, FS) for a in arrs
            ]


def test_round_trip_simulator_record_replay(tmp_path, procs):
    """simulator (pacing max, 1 s) -> record -> replay -> subscriber: every chunk, contiguous,
    bit for bit equal to Simulator(...).advance().chunk with the same seed and REP-103 signs. The recorder
    is stopped with SIGINT right after the simulator exits: it loses nothing (acks + drain)."""
    from rollnoise_core.scenario import from_parameters
    from rollnoise_ros.bag import open_bag
    from rollnoise_ros.convert import stamp_to_ns

    n_chunks = 25
    expected, _ = H.direct_run(n_chunks, case="soft-200", seed=SEED, speed_kmh=180.0)
    bag = tmp_path / "rt"
    rec = procs.start(H.node_cmd("record", output=str(bag), discover_period=0.2), "record")
    rec.wait_for("recording to", 30)
    sim = procs.start(
        H.node_cmd(
            "simulator",
            case="soft-200",
            speed_kmh=180.0,
            seed=SEED,
            pacing="max",
            duration_s=1.0,
            wait_for_subscribers=1,
            wait_for_tf_subscribers=1,  # the recorder discovers /tf after the chunk topics
        ),
        "simulator",
    )
    assert sim.wait(90) == 0, sim.output()
    sim.wait_for(rf"published {n_chunks} chunks per topic", 1)
    rec.signal(signal.SIGINT)
    assert rec.wait(30) == 0, rec.output()

    r = open_bag(bag)
    counts = {t: i.message_count for t, i in r.topics.items()}
    assert counts.pop("/tf") == n_chunks  # discovered too, and waited for
    assert counts == {**{t: n_chunks for t in chunk_topics()}, "/rollnoise/scenario": 1}
    msgs = H.bag_chunks(bag)
    scen = msgs["/rollnoise/scenario"][0]
    want = from_parameters("soft-200", speed_kmh=180.0)
    assert json.loads(scen.parameters_json) == json.loads(json.dumps(want.to_dict()))
    assert (scen.case_name, scen.seed, scen.fs_hz, scen.valid_from_sample_index) == (
        "soft-200",
        SEED,
        FS,
        0,
    )
    assert scen.speed_mps == want.speed_mps and scen.pad_stiffness_npm == 100e6
    t0 = stamp_to_ns(scen.header.stamp)
    check_stream(msgs, expected, n_chunks, t0)

    # replay: a subscriber gets the same
    out = tmp_path / "sub.npz"
    sub = procs.start(
        H.py(
            H.HERE / "proc_sub.py",
            "--topics",
            ",".join(chunk_topics()),
            "--n",
            n_chunks,
            "--out",
            out,
            "--scenario",
            "--timeout",
            60,
        ),
        "sub",
    )
    sub.wait_for("READY", 30)
    topics = [*chunk_topics(), "/rollnoise/scenario"]  # what the subscriber takes (not /tf)
    rep = procs.start(
        H.node_cmd("replay", bag=str(bag), rate=5.0, topics=topics, wait_for_subscribers=1, start_delay=0.3),
        "replay",
    )
    sub.wait_for(r"^DONE ", 60)
    assert sub.wait(30) == 0 and rep.wait(60) == 0, rep.output()
    z = np.load(out)
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import sample_time_ns

    for s, spec in enumerate(T.channels(1)):
        idx = z[f"idx{s}"].astype(np.int64)
        H.assert_contiguous(idx, N)
        assert z[f"stamp{s}"].tolist() == [sample_time_ns(t0, int(i), FS) for i in idx]
        assert H.same_bits(z[f"data{s}"][0], expected[spec.name])


def test_two_simulators_side_by_side_in_their_namespaces(tmp_path, procs):
    """Two simulators, `-r __ns:=/train1` and `/train2` with different seeds, recorded by one
    recorder: each namespace carries its own stream, bit for bit its direct run; nothing is
    published under the default /rollnoise; each latched scenario says its seed."""
    from rollnoise_ros.bag import open_bag

    n_chunks = 8
    seeds = {"/train1": 1, "/train2": 2}
    topics = [f"{ns}/{t[len(H.NS) + 1 :]}" for ns in seeds for t in chunk_topics() + [H.SCENARIO]]
    bag = tmp_path / "two"
    rec = procs.start(H.node_cmd("record", output=str(bag), topics=topics, discover_period=0.2), "record")
    rec.wait_for("recording to", 30)
    sims = [
        procs.start(
            H.node_cmd(
                "simulator",
                namespace=ns,
                case="stiff-300",
                seed=seed,
                pacing="max",
                duration_s=n_chunks * N / FS,
                wait_for_subscribers=1,
            ),
            f"simulator{ns}",
        )
        for ns, seed in seeds.items()
    ]
    for sim in sims:
        assert sim.wait(120) == 0, sim.output()
    rec.signal(signal.SIGINT)
    assert rec.wait(30) == 0, rec.output()
    assert sorted(open_bag(bag).topics) == sorted(topics)
    msgs = H.bag_chunks(bag)
    for ns, seed in seeds.items():
        expected, _ = H.direct_run(n_chunks, case="stiff-300", seed=seed)
        mine = {H.topic(t[len(ns) + 1 :]): m for t, m in msgs.items() if t.startswith(ns + "/")}
        check_stream(mine, expected, n_chunks)
        assert mine[H.SCENARIO][0].seed == seed


@pytest.mark.realtime
def test_parameter_changes_mid_stream(tmp_path, procs):
    """Rejected changes keep the stream going; speed 300 -> 250 km/h is applied between chunks
    with no gap, a new latched scenario with the right valid_from, data bit-equal to a direct run
    with the same change, and the spectra node follows (FD of the new scenario, averages of the
    new scenario's samples only, equal to an offline Welch of the received chunks)."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from rollnoise_core import freqdomain, spectra
    from rollnoise_core.scenario import from_parameters
    from rollnoise_interfaces.msg import Spectrum
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import stamp_to_ns

    spec_json = tmp_path / "spectra.json"
    spc = procs.start(H.node_cmd("spectra", publish_period=0.1, summary_json=str(spec_json)), "spectra")
    spc.wait_for("spectra of", 30)
    sim_json = tmp_path / "simulator.json"
    sim = procs.start(
        H.node_cmd(
            "simulator",
            seed=SEED,
            pacing="factor",
            rate_factor=3.0,
            wait_for_subscribers=2,
            summary_json=str(sim_json),
        ),
        "simulator",
    )
    with H.RosNode("test_params") as rn:
        col = H.ChunkCollector(rn.node, chunk_topics())
        spectra_msgs = []
        rn.node.create_subscription(Spectrum, H.SPECTRA, spectra_msgs.append, T.qos("spectra"))
        client = rn.node.create_client(SetParameters, "/rollnoise/simulator/set_parameters")
        rn.spin_until(lambda: col.count() >= 10, 60, "10 chunks")

        def set_param(name, value):
            v = ParameterValue()
            if isinstance(value, str):
                v.type, v.string_value = ParameterType.PARAMETER_STRING, value
            elif isinstance(value, int):
                v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
            else:
                v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
            req = SetParameters.Request(parameters=[ParameterMsg(name=name, value=v)])
            return rn.call(client, req).results[0]

        bad = {
            ("speed_kmh", -5.0): "out of range",
            ("case", "soft-200"): "read-only",
            (
                "pad_stiffness_npm",
                1e6,
            ): "pad_stiffness_npm = 1000000.0 rejected: ir_length_s = 0.04: too short",
            ("chunk_size", 512): "read-only",
        }
        for (name, value), needle in bad.items():
            res = set_param(name, value)
            assert not res.successful and needle in res.reason, (name, res.reason)
        n_before = col.count()
        rn.spin_until(lambda: col.count() >= n_before + 5, 30, "the stream to go on")
        assert len(col.scenarios) == 1
        res = set_param("speed_kmh", 250)  # an integer: accepted as 250.0
        assert res.successful, res.reason
        rn.spin_until(lambda: len(col.scenarios) >= 2, 60, "the new scenario")
        new = col.scenarios[-1]
        v = int(new.valid_from_sample_index)
        rn.spin_until(lambda: col.count() * N >= v + 12 * N, 60, "chunks after the change")
        # late joiner: the latched scenario is the new one only
        late = []
        from rollnoise_interfaces.msg import Scenario

        rn.node.create_subscription(Scenario, H.SCENARIO, late.append, T.qos("scenario"))
        rn.spin_until(lambda: late, 10, "latched scenario")
        # spectra of the new scenario: measured after the change, and the new FD prediction (the
        # old one is there from the start; under load the new one can come seconds later)
        centres = spectra.third_octave_centres(50.0, 5000.0)
        _, fd_want = freqdomain.predict_bands(  # the node's default FD: with the wheel's rigid mass
            from_parameters("stiff-300", speed_kmh=250.0), 50.0, centres[-1], rigid_mass=True
        )

        def new_fd(m):
            return (
                m.kind == Spectrum.KIND_FD_PREDICTION
                and m.channel == "wheelset_0/rail_acceleration"
                and m.band_type == Spectrum.BAND_THIRD_OCTAVE
                and np.allclose(np.frombuffer(m.levels), fd_want["rail_acceleration"], atol=1e-9)
            )

        rn.spin_until(lambda: _after(spectra_msgs, v) and any(map(new_fd, spectra_msgs)), 60, "new spectra")
        rn.spin_for(0.3)
        sim.signal(signal.SIGINT)
        assert sim.wait(30) == 0, sim.output()
        rn.spin_for(0.5)
        spc.signal(signal.SIGINT)
        assert spc.wait(30) == 0, spc.output()

        assert len(late) == 1 and late[0].valid_from_sample_index == v
        # the new table was prepared in a child process of the simulator, which is gone now
        changes = json.loads(sim_json.read_text())["scenario_changes"]
        assert len(changes) == 1 and changes[0]["valid_from_sample_index"] == v
        child = changes[0]["prepare_pid"]
        assert changes[0]["prepared_in"] == "child process" and child not in (None, sim.p.pid)
        assert not Path(f"/proc/{child}").exists(), "the prepare process outlived the simulator"
        assert abs(new.speed_mps - 250 / 3.6) < 1e-12 and new.case_name == "stiff-300"
        assert json.loads(new.parameters_json) == json.loads(
            json.dumps(from_parameters("stiff-300", speed_kmh=250.0).to_dict())
        )
        t0 = stamp_to_ns(col.scenarios[0].header.stamp)
        from rollnoise_ros.convert import sample_time_ns

        assert stamp_to_ns(new.header.stamp) == sample_time_ns(t0, v, FS)
        # applied between two chunks, a few samples (the engine's look-ahead) into the next one
        k_change = v // N
        assert 0 <= v - k_change * N < 8, v
        n_chunks = min(col.count(t) for t in chunk_topics())
        for t in chunk_topics():
            H.assert_contiguous(col.indices(t)[:n_chunks], N)  # no gap across the change
        expected, v_direct = H.direct_run(
            n_chunks, seed=SEED, change_at=k_change, change={"speed_kmh": 250.0}
        )
        assert v_direct == v
        check_stream({t: col.chunks[t][:n_chunks] for t in chunk_topics()}, expected, n_chunks, t0)

        # spectra: the last measured rail spectrum belongs to the new scenario only ...
        meas = [
            m
            for m in spectra_msgs
            if m.channel == "wheelset_0/rail_acceleration"
            and m.kind == Spectrum.KIND_MEASURED
            and m.band_type == Spectrum.BAND_THIRD_OCTAVE
        ]
        last = meas[-1]
        assert last.first_sample_index == v and last.last_sample_index < n_chunks * N
        # ... and equals RunningWelch/welch + band_levels of the same samples offline
        x = col.signal("/rollnoise/wheelset_0/rail_acceleration")
        f, p = spectra.welch(x[last.first_sample_index : last.last_sample_index + 1], FS, 4096, 0.5)
        offline = spectra.band_levels(f, p, centres, "acceleration")
        assert np.allclose(np.frombuffer(last.levels), offline, rtol=0, atol=1e-9)
        assert np.array_equal(np.frombuffer(last.frequencies), spectra.nominal(centres))
        assert (last.reference, last.reference_unit) == (1e-6, "m/s^2")
        # FD prediction for the new scenario: the newest of the channel (sent on the change)
        chan = [m for m in spectra_msgs if m.channel == "wheelset_0/rail_acceleration"]
        fd = next(
            m
            for m in reversed(chan)
            if m.kind == Spectrum.KIND_FD_PREDICTION and m.band_type == Spectrum.BAND_THIRD_OCTAVE
        )
        assert np.allclose(np.frombuffer(fd.levels), fd_want["rail_acceleration"], atol=1e-9)
        # a difference is published once the new FD is known, which under load can come after
        # the last update of the run: every difference of an update after the change is the
        # measured levels of that update minus the new FD
        after = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in meas if m.first_sample_index == v}
        diffs = [
            m
            for m in chan
            if m.kind == Spectrum.KIND_TD_MINUS_FD and (m.header.stamp.sec, m.header.stamp.nanosec) in after
        ]
        for diff in diffs:
            same = after[(diff.header.stamp.sec, diff.header.stamp.nanosec)]
            f, p = spectra.welch(x[same.first_sample_index : same.last_sample_index + 1], FS, 4096, 0.5)
            offline_same = spectra.band_levels(f, p, centres, "acceleration")
            assert np.allclose(
                np.frombuffer(diff.levels), offline_same - fd_want["rail_acceleration"], atol=1e-9
            )
        nb = next(
            m
            for m in reversed(spectra_msgs)
            if m.channel == "wheelset_0/rail_acceleration"
            and m.kind == Spectrum.KIND_MEASURED
            and m.band_type == Spectrum.BAND_NARROWBAND
        )
        f_nb, p_nb = spectra.welch(x[nb.first_sample_index : nb.last_sample_index + 1], FS, 4096, 0.5)
        assert np.array_equal(np.frombuffer(nb.frequencies), f_nb[1:])
        assert np.allclose(np.frombuffer(nb.levels), spectra.level_db(p_nb[1:], 1e-6), atol=1e-9)

    assert "rejected" in sim.output()
    summary = json.loads(spec_json.read_text())
    assert (
        summary["gaps"] == 0
        and summary["channels"]["wheelset_0/rail_acceleration"]["valid_from_sample_index"] == v
    )


def _after(msgs, v):
    from rollnoise_interfaces.msg import Spectrum

    return any(m.kind == Spectrum.KIND_MEASURED and m.first_sample_index >= v for m in msgs)


@pytest.mark.serial
def test_recorders_sigint_and_sigkill_with_simulator_source(tmp_path, procs):
    """Two recorders on a live simulator stream: SIGINT stops one mid-stream (complete bag),
    SIGKILL kills the other (recoverable); both hold a contiguous, bit-exact prefix."""
    from rollnoise_ros.bag import BagError, open_bag

    bag_int, bag_kill = tmp_path / "int", tmp_path / "kill"
    rec_i = procs.start(H.node_cmd("record", output=str(bag_int), discover_period=0.2), "rec-int")
    rec_k = procs.start(
        H.node_cmd("record", output=str(bag_kill), discover_period=0.2, flush_period=0.2, chunk_size=65536),
        "rec-kill",
    )
    rec_i.wait_for("recording to", 30)
    rec_k.wait_for("recording to", 30)
    sim = procs.start(
        H.node_cmd("simulator", seed=SEED, pacing="factor", rate_factor=4.0, wait_for_subscribers=2),
        "simulator",
    )
    sim.wait_for("streaming", 60)
    scratch = tmp_path / "scratch"
    from test_ros_record_replay import _wait_flushed

    # >= 20 chunks per topic on disk: 4 chunk topics and /tf (one per chunk), and the scenario
    flushed = _wait_flushed(bag_kill, scratch, 5 * 20 + 1, timeout=60)
    assert flushed >= 5 * 20 + 1
    rec_k.kill()  # SIGKILL mid-stream
    rec_i.signal(signal.SIGINT)
    assert rec_i.wait(30) == 0, rec_i.output()
    sim.signal(signal.SIGINT)
    assert sim.wait(30) == 0

    with pytest.raises(BagError, match="truncated"):
        open_bag(bag_kill)
    r = subprocess.run([H.bindir() / "rollnoise-bag", "recover", bag_kill], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    longest = 0
    for bag in (bag_int, bag_kill):
        msgs = H.bag_chunks(bag)
        n = min(len(msgs[t]) for t in chunk_topics())
        longest = max(longest, n)
        assert n >= 20
        check_stream({t: msgs[t][:n] for t in chunk_topics()}, H.direct_run(n, seed=SEED)[0], n)
    assert open_bag(bag_kill).message_count >= flushed
    shutil.rmtree(scratch, ignore_errors=True)
