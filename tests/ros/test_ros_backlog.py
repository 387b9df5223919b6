"""A consumer that falls behind (issue 7, item 6): record and spectra are stopped (SIGSTOP)
for longer than the publisher keeps chunks; what they lose is counted exactly, reported as WARN
on /diagnostics and in the `rollnoise up` summary, and the run exits with 1; the recording goes
on after the stop, also where Fast DDS cut a consumer off (it moves to a new participant)."""

import json
import os
import re
import signal
import time

import ros_helpers as H
from test_ros_kills import node_pids


def test_stopped_consumers_report_what_they_lost(tmp_path, procs):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from rollnoise_ros import topics as T
    from rollnoise_ros.bag import open_bag

    out, summary = tmp_path / "bag", tmp_path / "summary.json"
    up = procs.start(
        [
            H.bindir() / "rollnoise",
            "up",
            "--duration",
            14,  # the stream goes on after the move, which on a loaded host came 3 s after the resume
            "--out",
            out,
            "--json",
            summary,
            "--verbose",
        ],
        "up",
    )
    up.wait_for(r"\[simulator\].*streaming", 90)
    pids = node_pids(up.p.pid)
    warns, errors, errors_at = {}, {}, {}
    with H.RosNode("test_backlog") as rn:
        heard = set()

        def on_diag(arr):
            for st in arr.status:
                heard.add(st.name.split(":")[0])
                if st.level == DiagnosticStatus.WARN:
                    warns.setdefault(st.name, set()).add(st.message)  # "behind" may come first
                elif st.level == DiagnosticStatus.ERROR:
                    errors.setdefault(st.name, st.message)
                    errors_at.setdefault(st.name, time.monotonic())

        rn.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS_TOPIC, on_diag, T.qos("diagnostics"))
        # the WARN of a loss is sent once: this subscription must have matched both consumers'
        # diagnostics before they stop (a stopped process finishes no discovery)
        rn.spin_until(lambda: {"record", "spectra"} <= heard, 30, "the consumers' diagnostics")
        rn.spin_for(0.5)
        for name in ("record", "spectra"):
            os.kill(pids[name], signal.SIGSTOP)
        time.sleep(3.5)  # 87 chunks per topic: more than the publisher keeps (CHUNK_DEPTH 50)
        for name in ("record", "spectra"):
            os.kill(pids[name], signal.SIGCONT)
        resumed, resumed_wall = time.monotonic(), time.time()
        rn.spin_until(lambda: up.p.poll() is not None, 90, "the end of the run")  # diagnostics meanwhile
    rc = up.wait(30)
    assert summary.is_file(), up.output()[-4000:]  # no summary: the run's own report says why
    s = json.loads(summary.read_text())
    lost_any = s["lost_chunks"] or s["record_lost_messages"] or s["spectra_lost_chunks"]
    assert rc == (1 if lost_any else 0), up.output()  # losses make the run fail
    published = s["chunks_per_topic"]
    in_bag = {
        T.absolute(c.topic): open_bag(out).topics[T.absolute(c.topic)].message_count for c in T.channels(1)
    }
    missing = sum(published - n for n in in_bag.values())
    assert s["lost_chunks"] == max(published - n for n in in_bag.values())  # published - recorded
    # Fast DDS's shared-memory health check may replace the port of a consumer it found stopped:
    # the consumer then moves its subscriptions to a new participant (rollnoise_ros/reception.py)
    # and counts what it missed like any other loss, so every run counts exactly
    text = up.output()
    if missing == 0:  # the backlog of a 3.5 s stop may wait in the port and arrive whole
        assert s["record_lost_messages"] == 0 and "record: bag" not in warns, warns
    else:  # the recorder counted exactly what is missing from its bag, from the sequence numbers
        lost = s["record_lost_per_topic"]
        assert all(lost.get(name, 0) == published - n for name, n in in_bag.items()), (lost, in_bag)
        said = "message(s) lost in the last 5 s (publisher sequence gaps)"
        assert any(said in m for m in warns.get("record: bag", ())), warns
        assert f"record lost {s['record_lost_messages']} message(s)" in text
    msgs = H.bag_chunks(out)
    for c in T.channels(1):  # the recording went on after the stop, to the last chunk
        idx = [int(m.first_sample_index) for m in msgs[T.absolute(c.topic)]]
        assert idx[-1] == (published - 1) * (idx[1] - idx[0]), (c.topic, idx[-3:])
    chunks = len(in_bag) * published
    if s["spectra_chunks"] != chunks:  # the spectra node counted exactly what it did not receive
        assert s["spectra_lost_chunks"] == chunks - s["spectra_chunks"] > 0, s
    assert s["consumers_behind"] <= 2
    moved = {n: s[f"{n}_new_participants"] for n in ("record", "spectra")}
    print(f"backlog: moved to a new participant {moved}")  # counted over repeated runs (docs/ROS.md)
    for name in ("record", "spectra"):  # a feed watchdog's resubscription was reported at ERROR
        if s[f"{name}_resubscriptions"]:
            said = ("subscription recreated", "receiving nothing", "cut off:")
            assert f"{name}: feeds" in errors or any(w in text for w in said), (errors, text[-2000:])
        if moved[name]:  # ... and on /diagnostics within 2 s of the resume
            assert f"[{name}] [ERROR]" in text and "moved to a new participant" in text, text[-2000:]
            delay = errors_at.get(f"{name}: feeds", float("inf")) - resumed
            logged = re.search(
                rf"\[{name}\] \[ERROR\] \[([0-9.]+)\].*cut off: (.*); nothing arrived for ([0-9.]+) s", text
            )
            quiet = float(logged.group(3))
            assert quiet <= 2.0  # reported within 2 s of the last message
            print(
                f"backlog: {name} ({logged.group(2)}) moved {quiet:.2f} s after its last message, "
                f"{float(logged.group(1)) - resumed_wall:.2f} s after the resume; ERROR on /diagnostics "
                f"{delay:.2f} s after the resume"
            )
    assert f"consumers       {s['consumers_behind']} fell behind" in text


def test_a_cut_off_consumer_moves_to_a_new_participant_and_counts_what_it_missed(tmp_path, procs):
    """The remedy of rollnoise_ros/reception.py with the cut-off injected (the consumers go
    deaf 2 s into the stream, ROLLNOISE_FAULT_CUT_OFF_S): record and spectra each move to a
    new participant, report it at ERROR on /diagnostics, count what they missed exactly per
    topic, and record to the last chunk."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from rollnoise_ros import topics as T
    from rollnoise_ros.bag import open_bag

    out, summary = tmp_path / "bag", tmp_path / "summary.json"
    env = {**os.environ, "ROLLNOISE_FAULT_CUT_OFF_S": "2"}
    args = [H.bindir() / "rollnoise", "up", "--duration", 6, "--out", out, "--json", summary, "--verbose"]
    errors = {}
    with H.RosNode("test_cut_off") as rn:

        def on_diag(arr):
            for st in arr.status:
                if st.level == DiagnosticStatus.ERROR and st.name.endswith(": feeds"):
                    errors.setdefault(st.name, st.message)

        rn.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS_TOPIC, on_diag, T.qos("diagnostics"))
        up = procs.start(args, "up", env=env)
        rn.spin_until(lambda: up.p.poll() is not None, 90, "the end of the run")
    up.wait(30)
    s = json.loads(summary.read_text())
    assert s["record_new_participants"] == 1 and s["spectra_new_participants"] == 1, s
    for name in ("record", "spectra"):
        assert "moved to a new participant" in errors.get(f"{name}: feeds", ""), errors
    published = s["chunks_per_topic"]
    bag = open_bag(out)
    msgs = H.bag_chunks(out)
    total_lost = 0
    for c in T.channels(1):
        topic = T.absolute(c.topic)
        n = bag.topics[topic].message_count
        assert s["record_lost_per_topic"][topic] == published - n > 0, (topic, s["record_lost_per_topic"])
        idx = [int(m.first_sample_index) for m in msgs[topic]]
        assert idx[-1] == (published - 1) * (idx[1] - idx[0])  # recorded to the last chunk
        total_lost += published - n
    assert s["spectra_lost_chunks"] == len(T.channels(1)) * published - s["spectra_chunks"] > 0
    assert s["lost_chunks"] == max(s["record_lost_per_topic"][T.absolute(c.topic)] for c in T.channels(1))
    assert total_lost <= s["record_lost_messages"]
