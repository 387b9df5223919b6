"""A consumer that falls behind (issue 7, item 6): record and spectra are stopped (SIGSTOP)
for longer than the publisher keeps chunks; what they lose is counted exactly, reported as WARN
on /diagnostics and in the `rollnoise up` summary, and the run exits with 1."""

import json
import os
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
            9,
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
    warns, errors = {}, {}
    with H.RosNode("test_backlog") as rn:
        heard = set()

        def on_diag(arr):
            for st in arr.status:
                heard.add(st.name.split(":")[0])
                if st.level == DiagnosticStatus.WARN:
                    warns.setdefault(st.name, st.message)
                elif st.level == DiagnosticStatus.ERROR:
                    errors.setdefault(st.name, st.message)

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
        rn.spin_until(lambda: up.p.poll() is not None, 90, "the end of the run")  # diagnostics meanwhile
    rc = up.wait(30)
    s = json.loads(summary.read_text())
    lost_any = s["lost_chunks"] or s["record_lost_messages"] or s["spectra_lost_chunks"]
    assert rc == (1 if lost_any else 0), up.output()  # losses make the run fail
    published = s["chunks_per_topic"]
    in_bag = {
        T.absolute(c.topic): open_bag(out).topics[T.absolute(c.topic)].message_count for c in T.channels(1)
    }
    missing = sum(published - n for n in in_bag.values())
    assert s["lost_chunks"] == max(published - n for n in in_bag.values())  # published - recorded
    # Fast DDS's shared-memory transport may cut off a reader that was stopped for longer than its
    # port health check (docs/ROS.md, "Queues and memory limits"): that consumer then gets nothing
    # more and sees no gap, and only `up`'s published - recorded count shows the loss
    text = up.output()
    # the backlog of a 3.5 s stop may also wait in the shared-memory port and arrive whole
    # (seen with a larger port than Fast DDS's default): nothing lost, nothing to count
    cut_off = 0
    if missing == 0:
        assert s["record_lost_messages"] == 0 and "record: bag" not in warns, warns
    elif s["record_lost_messages"] == 0:
        assert max(in_bag.values()) < published - 3 * 20 and "record: bag" not in warns, (in_bag, warns)
        cut_off += 1
    else:  # the recorder counted exactly what is missing from its bag, from the sequence numbers
        assert s["record_lost_messages"] == missing
        assert "message(s) lost in the last second (publisher sequence gaps)" in warns["record: bag"]
        assert f"record lost {missing} message(s)" in text
    if s["spectra_lost_chunks"] == 0 and s["spectra_chunks"] == len(in_bag) * published:
        pass  # it got every chunk
    elif s["spectra_lost_chunks"] == 0:
        assert s["spectra_chunks"] < len(in_bag) * (published - 3 * 20), s["spectra_chunks"]
        cut_off += 1
    else:  # the spectra node counted exactly what it did not receive, from first_sample_index
        assert s["spectra_lost_chunks"] == len(in_bag) * published - s["spectra_chunks"] > 0
    assert s["consumers_behind"] <= 2
    print(f"backlog: {cut_off} consumer(s) cut off")  # counted over repeated runs (docs/ROS.md)
    for name in ("record", "spectra"):  # a feed watchdog's resubscription was reported at ERROR
        if s[f"{name}_resubscriptions"]:
            said = ("subscription recreated", "receiving nothing")
            assert f"{name}: feeds" in errors or any(w in text for w in said), (errors, text[-2000:])
    assert f"consumers       {s['consumers_behind']} fell behind" in text
