"""SIGKILL of each node during `rollnoise up` (and of replay during a replay run), issue 7
"measured failure behaviour": `up` says which node died and what to do (one line), no process
of the run remains (checked by PID), the bag is complete or recoverable, and at most 0.5 s of
the data published before the kill is missing from it."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
import ros_helpers as H

N, FS = 1024, 25600.0
PERIOD_NS = int(N / FS * 1e9)


def children_of(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            out.append(int(d.name))
    return out


def descendants(pid: int) -> list[int]:
    todo, seen = [pid], []
    while todo:
        for c in children_of(todo.pop()):
            seen.append(c)
            todo.append(c)
    return seen


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_gone(pids, timeout=10.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        left = [p for p in pids if alive(p)]
        if not left:
            return []
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def node_pids(up_pid: int) -> dict[str, int]:
    pids = {}
    for pid in children_of(up_pid):
        for name in ("simulator", "spectra", "record"):
            if f"rollnoise_ros.nodes.{name}" in cmdline(pid):
                pids[name] = pid
    return pids


def last_chunk_end_ns(bag: Path) -> int:
    """End of the samples of the last chunk of every chunk topic (the earliest of the three)."""
    from rollnoise_ros import topics as T
    from rollnoise_ros.convert import stamp_to_ns

    msgs = H.bag_chunks(bag)
    ends = []
    for spec in T.channels(1):
        chunks = msgs[T.absolute(spec.topic)]
        H.assert_contiguous([int(m.first_sample_index) for m in chunks], N)
        ends.append(stamp_to_ns(chunks[-1].header.stamp) + PERIOD_NS)
    return min(ends)


def start_up(procs, out: Path):
    up = procs.start(
        [H.bindir() / "rollnoise", "up", "--duration", 0, "--out", out, "--verbose"],
        "up",
        env=dict(os.environ),
    )
    up.wait_for(r"\[simulator\].*streaming", 90)
    deadline = time.monotonic() + 10
    while len(node_pids(up.p.pid)) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    pids = node_pids(up.p.pid)
    assert set(pids) == {"simulator", "spectra", "record"}, up.output()
    return up, pids


def change_speed_in_the_background(kmh: float):
    """Ask the simulator for a change that needs a new rail table, so that its prepare
    process is busy when the simulator dies."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    with H.RosNode("test_kills") as rn:
        client = rn.node.create_client(SetParameters, "/rollnoise/simulator/set_parameters")
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=kmh)
        res = rn.call(client, SetParameters.Request(parameters=[ParameterMsg(name="speed_kmh", value=v)]))
        assert res.results[0].successful, res.results[0].reason


@pytest.mark.parametrize("victim", ["simulator", "spectra", "record"])
def test_sigkill_a_node_during_up(victim, tmp_path, procs):
    from rollnoise_ros.bag import open_bag, recover

    out = tmp_path / "bag"
    up, pids = start_up(procs, out)
    if victim == "simulator":
        change_speed_in_the_background(233.0)
        deadline = time.monotonic() + 10
        while not children_of(pids["simulator"]) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert any("rollnoise_ros.preparer" in cmdline(c) for c in children_of(pids["simulator"]))
    time.sleep(1.5)
    everything = descendants(up.p.pid)  # the nodes and their children (the prepare process)
    t_kill = time.time_ns()
    os.kill(pids[victim], signal.SIGKILL)
    rc = up.wait(90)
    assert rc == 1, up.output()
    errors = [x for x in up.lines if x.startswith("rollnoise: error: ")]
    assert len(errors) == 1, up.output()
    assert errors[0].startswith(f"rollnoise: error: {victim} exited with code -9 (killed by SIGKILL); ")
    assert "Traceback" not in up.output()
    assert wait_gone(everything + [up.p.pid]) == [], [cmdline(p) for p in everything if alive(p)]
    if victim == "record":
        assert (
            f"was not closed (its last ~0.5 s may be missing): recover it with: rollnoise-bag recover {out}"
            in (errors[0])
        )
        res = recover(out)
        assert not res.already_complete and res.message_count > 0
    else:
        assert f"the bag {out} is complete up to " in errors[0] and f"rollnoise-bag info {out}" in errors[0]
    r = open_bag(out)
    assert r.message_count > 3 * 25
    lost_s = (t_kill - last_chunk_end_ns(out)) / 1e9
    print(
        f"SIGKILL {victim}: data published before the kill and missing from the bag: {max(lost_s, 0):.3f} s"
    )
    assert lost_s <= 0.5, lost_s


def test_a_node_that_crashes_during_up_says_where(tmp_path, procs):
    """A crash in native code (SIGSEGV, here sent to the spectra node): the node's faulthandler
    writes its stacks, and `up`'s one line says where its main thread was."""
    out = tmp_path / "bag"
    up, pids = start_up(procs, out)
    time.sleep(1.0)
    everything = descendants(up.p.pid)
    os.kill(pids["spectra"], signal.SIGSEGV)
    assert up.wait(90) == 1, up.output()
    errors = [x for x in up.lines if x.startswith("rollnoise: error: ")]
    assert len(errors) == 1, up.output()
    assert errors[0].startswith(
        'rollnoise: error: spectra exited with code -11 (killed by SIGSEGV) (it was at File "'
    )
    assert f"the bag {out} is complete up to " in errors[0]
    assert wait_gone(everything + [up.p.pid]) == [], [cmdline(p) for p in everything if alive(p)]


def test_sigkill_the_launcher(tmp_path, procs):
    """The nodes notice that `rollnoise up` is gone and stop like at Ctrl-C: no process
    remains and the bag is complete and indexed."""
    from rollnoise_ros.bag import open_bag

    out = tmp_path / "bag"
    up, pids = start_up(procs, out)
    time.sleep(1.0)
    everything = descendants(up.p.pid)
    os.kill(up.p.pid, signal.SIGKILL)
    up.p.wait(10)
    assert wait_gone(everything, 30) == [], [cmdline(p) for p in everything if alive(p)]
    r = open_bag(out)  # closed by the recorder at its SIGTERM
    assert (out / "metadata.yaml").is_file() and r.message_count > 25


def test_sigkill_replay_during_a_replay_run(tmp_path, procs):
    """replay -> record: the recorder keeps everything replay published before its death."""
    from rollnoise_ros.bag import open_bag

    sample = Path(__file__).resolve().parents[2] / "bags" / "sample"
    out = tmp_path / "rec"
    topic = "/rollnoise/wheelset_0/rail_acceleration"
    rec = procs.start(H.node_cmd("record", output=str(out), discover_period=0.2), "record")
    rec.wait_for("recording to", 30)
    with H.RosNode("test_replay_kill") as rn:  # sees what replay publishes, beside the recorder
        seen = H.ChunkCollector(rn.node, [topic], scenario=False)
        rep = procs.start(H.node_cmd("replay", bag=str(sample), wait_for_subscribers=1), "replay")
        rec.wait_for(rf"recording {topic}", 30)
        # killed after 20 chunks were seen (not after a fixed time: a loaded host starts it late)
        rn.spin_until(lambda: seen.count(topic) >= 20, 30, "20 replayed chunks")
        gone = [rep.p.pid, *descendants(rep.p.pid)]
        t_kill = time.time_ns()
        os.kill(rep.p.pid, signal.SIGKILL)
    assert rep.wait(10) == -signal.SIGKILL
    time.sleep(0.5)
    rec.signal(signal.SIGINT)
    assert rec.wait(30) == 0, rec.output()
    assert wait_gone(gone) == []
    r = open_bag(out)
    n = r.topics[topic].message_count
    assert 10 < n < 100  # the sample bag has 100 chunks per topic: replay died midway
    last_log = max(m.log_time_ns for m in r.messages([topic]))
    print(f"SIGKILL replay: last message recorded {(t_kill - last_log) / 1e9:.3f} s before the kill")
    assert (t_kill - last_log) / 1e9 <= 0.5
