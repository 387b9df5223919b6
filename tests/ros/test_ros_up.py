"""`rollnoise up`: simulator + spectra + record as processes, summary, PNG, clean stop."""

import json
import signal
import time

import numpy as np
import pytest
import ros_helpers as H

from rollnoise_core.spectra import third_octave_centres


def rollnoise(*args):
    return [H.bindir() / "rollnoise", *map(str, args)]


def check_bag_against_direct(bag, n_chunks, **run):
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import msg_to_arrays

    msgs = H.bag_chunks(bag)
    expected, _ = H.direct_run(n_chunks, **run)
    for spec in T.channels(1):
        arrs = [msg_to_arrays(m) for m in msgs[T.absolute(spec.topic)]]
        assert len(arrs) == n_chunks
        H.assert_contiguous([a.first_sample_index for a in arrs], 1024)
        assert H.same_bits(np.concatenate([a.data[0] for a in arrs]), expected[spec.name])
    return msgs


@pytest.mark.realtime
def test_up_runs_the_pipeline_and_reports(tmp_path, procs):
    out, summary_file = tmp_path / "bags" / "run", tmp_path / "summary.json"
    up = procs.start(
        rollnoise(
            "up",
            "--duration",
            2,
            "--pacing",
            "factor",
            "--rate-factor",
            2,
            "--seed",
            3,
            "--out",
            out,
            "--json",
            summary_file,
        ),
        "up",
    )
    assert up.wait(120) == 0, up.output()
    text = up.output()
    for needle in (
        "rollnoise up: summary",
        "lost chunks     0",
        "50 chunks per topic",
        "discovery       ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST",
        f"bag             {out}",
    ):
        assert needle in text, (needle, text)
    s = json.loads(summary_file.read_text())
    assert s["chunks_per_topic"] == 50 and s["samples_per_channel"] == 50 * 1024
    spectra_n = s["bag_topics"].pop("/rollnoise/spectra")  # recorded by default
    # the wheelset's frame once per chunk; no /tf_static (no trackside sensor)
    assert s["bag_topics"] == {**{t: 50 for t in H.CHUNK_TOPICS}, "/rollnoise/scenario": 1, "/tf": 50}
    # per channel and publication: measured, FD (narrowband and bands) and TD - FD; at least the final ones
    assert spectra_n >= 4 * 5, spectra_n
    # the axle box against -F/M of the FD force: the same difference as the force's up to 1 kHz (the
    # TD axle box is (P0 - F)/M of the TD force, as a second difference: 0.02 dB low at 1 kHz)
    cf, ax = s["spectra"]["wheelset_0/contact_force"], s["spectra"]["wheelset_0/axlebox_acceleration"]
    low = np.asarray(cf["band_nominal_hz"]) <= 1000
    assert np.allclose(np.asarray(ax["td_minus_fd_db"])[low], np.asarray(cf["td_minus_fd_db"])[low], atol=0.1)
    assert s["lost_chunks"] == 0 and s["spectra_gaps"] == 0 and s["spectra_chunks"] == 200
    assert s["late_fraction"] is not None and s["simulator"]["pacing"] == "factor"
    assert set(s["spectra"]) == {t[len(H.NS) + 1 :] for t in H.CHUNK_TOPICS}
    n_bands = len(third_octave_centres(50.0, 5000.0))  # the spectra node's default band range
    for name, ch in s["spectra"].items():
        assert len(ch["measured_band_db"]) == n_bands, name
        assert ch["fd_model"] == "paper + rigid mass"  # the default: the TD wheel has its mass
        assert len(ch["fd_band_db"]) == len(ch["td_minus_fd_db"]) == n_bands
        assert np.allclose(np.subtract(ch["measured_band_db"], ch["fd_band_db"]), ch["td_minus_fd_db"])
    # with the rigid mass, the wheel at 50-80 Hz is within a few dB of the TD wheel (without it
    # the paper's FD wheel is some 40 dB below there)
    wheel = s["spectra"]["wheelset_0/wheel_acceleration"]
    assert np.max(np.abs(wheel["td_minus_fd_db"][:3])) < 10.0, wheel["td_minus_fd_db"][:3]
    png = out.with_name("run.png")
    assert s["png"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    check_bag_against_direct(out, 50, seed=3)
    assert sorted(p.name for p in out.iterdir()) == ["metadata.yaml", "run_0.mcap"]


def test_up_stops_cleanly_on_ctrl_c(tmp_path, procs):
    from rollnoise_ros.bag import open_bag

    out = tmp_path / "live"
    up = procs.start(rollnoise("up", "--duration", 0, "--out", out, "--verbose"), "up")
    up.wait_for(r"\[simulator\].*streaming", 90)
    time.sleep(1.5)
    up.signal(signal.SIGINT)
    up.signal(signal.SIGINT)  # a second Ctrl-C is ignored while the bag is closed
    assert up.wait(60) == 0, up.output()
    assert "stopping (the bag is being closed" in up.output()
    assert "lost chunks     0" in up.output()
    r = open_bag(out)  # complete and indexed
    n = r.topics["/rollnoise/wheelset_0/rail_acceleration"].message_count
    assert n >= 25
    check_bag_against_direct(out, n)


def test_up_with_a_defect_runs_the_detector_and_scores_it(tmp_path, procs):
    """`rollnoise up --scenario examples/wheel-flat.yaml`: the detector node runs by default, the
    bag holds the ground truth and the detections, and the summary scores them (every wheel-flat
    detection within 5 ms of a flat impact, as the wheel crosses the site)."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[2] / "examples" / "wheel-flat.yaml"
    out, summary_file = tmp_path / "wf", tmp_path / "summary.json"
    up = procs.start(
        rollnoise(
            "up",
            "--scenario",
            example,
            "--duration",
            1.6,
            "--pacing",
            "realtime",  # at max the detector could publish before the recorder matched its topic
            "--out",
            out,
            "--json",
            summary_file,
            "--no-record-spectra",
        ),  # fmt: skip
        "up",
    )
    assert up.wait(240) == 0, up.output()
    s = json.loads(summary_file.read_text())
    mon = s["monitoring"]
    n_events = s["bag_topics"]["/rollnoise/ground_truth"]
    assert n_events == mon["ground_truth_events"] == mon["score"]["events"]["flat_impact"] > 0
    assert s["bag_topics"]["/rollnoise/detections"] == mon["detections"] >= 1
    flat = mon["score"]["wheel_flat"]
    assert flat["detections"] == flat["hits"] == mon["detections"] and flat["false_alarms"] == 0
    assert mon["gaps"] == 0 and mon["dropped_before_scenario"] == 0
    assert "wheel_flat: " in up.output() and " 0 false alarm(s)" in up.output()


def test_up_over_voided_sleepers_runs_the_void_detector_and_scores_it(tmp_path, procs):
    """`rollnoise up --scenario examples/voided-sleeper.yaml`: the detector runs by default
    (the scenario has support faults) on the four rail displacement sensors; the bag holds the
    12 ground-truth events (4 wheelsets x 3 voided sleepers) and the detections, all of them
    within a support of a void."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[2] / "examples" / "voided-sleeper.yaml"
    out, summary_file = tmp_path / "vs", tmp_path / "summary.json"
    up = procs.start(
        rollnoise(
            "up",
            "--scenario",
            example,
            "--duration",
            2.6,
            "--pacing",
            "max",
            "--out",
            out,
            "--json",
            summary_file,
            "--no-record-spectra",
        ),  # fmt: skip
        "up",
    )
    assert up.wait(300) == 0, up.output()
    s = json.loads(summary_file.read_text())
    mon = s["monitoring"]
    assert s["bag_topics"]["/rollnoise/ground_truth"] == mon["score"]["events"]["voided_sleeper"] == 12
    void = mon["score"]["voided_sleeper"]
    assert (
        s["bag_topics"]["/rollnoise/detections"]
        == mon["detections"]
        == void["detections"]
        == void["hits"]
        >= 2
    )
    assert void["false_alarms"] == 0 and "voided_sleeper: " in up.output()


def test_a_node_that_does_not_stop_is_killed_and_the_report_says_where_it_was(tmp_path, procs):
    """`up` stops its nodes with SIGINT; one still running after the timeout is asked for its
    stacks (SIGUSR1) and killed, and the one-line report names its main thread's innermost frame
    (not another thread's). A real node writes its stacks on SIGUSR1 and goes on."""
    import sys

    from rollnoise_ros import up

    stuck = "import faulthandler, signal, threading, time\n"
    stuck += "faulthandler.register(signal.SIGUSR1, all_threads=True)\n"
    stuck += "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    stuck += "threading.Thread(target=time.sleep, args=(60,), daemon=True).start()\n"  # not reported
    stuck += "print('ready', flush=True)\ntime.sleep(60)\n"
    child = up.Child("detector", [sys.executable, "-P", "-c", stuck], verbose=False)
    t0 = time.monotonic()
    while "ready" not in child.lines and time.monotonic() - t0 < 30:
        time.sleep(0.05)
    child.stop()
    assert child.wait(0.5) is None and not child.running()
    frame = 'File "<string>", line 6 in <module>'  # the main thread's sleep
    assert child.stuck_at() == frame
    line = up.failure_line("detector", None, child, tmp_path / "bag", {"record": 0})
    assert line.startswith(f"detector did not stop and was killed (it was at {frame})")

    node = procs.start(H.node_cmd("spectra"), "spectra")
    node.wait_for("spectra of", 30)
    node.p.send_signal(signal.SIGUSR1)
    node.wait_for(r"Current thread 0x[0-9a-f]+ \(most recent call first\)", 10)
    assert node.p.poll() is None  # still running
    node.p.send_signal(signal.SIGINT)
    assert node.wait(30) == 0
