"""rollnoise_ros.scheduler and the drive loop of rollnoise_ros.streamer (no ROS): runtime changes
against a fake simulator, for every ordering of change request, chunk and stop.

The fake simulator records every call (check, prepare, set_scenario with the index it applies
at, advance with the first index of its chunk) in one log, as do the stream's publish callback
and the scheduler's on_applied. Ordering is forced with threading.Event gates and with hooks the
fake pacer runs when chunk k is due; every wait has a timeout, so a regression fails instead of
hanging. Today's semantics (docs/ROS.md, "Runtime changes"): a refused change returns its
one-line reason and changes nothing; the latest change wins over one that is still being
prepared or not yet applied; unpaced, a ready change applies at the next chunk boundary; paced,
after the chunks computed ahead (here 3), with set_scenario in a helper thread while they go
out.
"""

import os
import subprocess
import sys
import threading
from dataclasses import dataclass

import numpy as np
import pytest

from rollnoise_core.chunk import Chunk
from rollnoise_core.span import Span
from rollnoise_ros.pacing import Stopped
from rollnoise_ros.params import Param
from rollnoise_ros.preparer import PrepareError
from rollnoise_ros.scheduler import ChangeScheduler
from rollnoise_ros.stats import StreamStats
from rollnoise_ros.streamer import Streamer

N = 16  # samples per chunk
FS = 1000.0
AHEAD = 3  # chunks computed ahead of a paced apply
T_OUT = 10.0  # the longest any gate waits

SPECS = {
    "speed_kmh": Param("speed_kmh", 0.0, "speed", lo=0.0, hi=540.0, unit="km/h", read_only=False),
    "roughness_offset_db": Param(
        "roughness_offset_db", -10.0, "roughness", lo=-60.0, hi=40.0, read_only=False
    ),
}
VALUES = {"speed_kmh": 300.0, "roughness_offset_db": -10.0}
TOO_FAST = 500.0  # a speed the fake simulator's check refuses
BROKEN = 400.0  # a speed whose prepare raises


@dataclass(frozen=True)
class Scen:
    speed_kmh: float
    roughness_offset_db: float


def build(values):
    return Scen(values["speed_kmh"], values["roughness_offset_db"])


def wait(event: threading.Event, what: str):
    assert event.wait(T_OUT), f"timed out waiting for {what}"


class Log(list):
    def add(self, *item):
        self.append(item)  # atomic in CPython: one log for every thread


class FakeSim:
    """check/prepare/set_scenario/advance of a simulator, recorded in ``log``. ``gates[s]``
    holds a scenario's prepare until set; set_scenario waits for ``apply_gate``."""

    def __init__(self, log: Log):
        self.log = log
        self.index = 0
        self.scenario = build(VALUES)
        self.gates: dict[Scen, threading.Event] = {}
        self.prepare_started: dict[Scen, threading.Event] = {}
        self.apply_gate = threading.Event()
        self.apply_gate.set()
        self.apply_started = threading.Event()
        self.apply_done = threading.Event()
        self.apply_error = None

    def gate(self, s: Scen) -> threading.Event:
        self.gates[s] = threading.Event()
        self.prepare_started[s] = threading.Event()
        return self.gates[s]

    def check(self, s):
        self.log.add("check", s)
        if s.speed_kmh == TOO_FAST:
            raise ValueError("ir_length_s = 0.04: too short for this track")

    def prepare(self, s):
        self.log.add("prepare", s)
        if s in self.gates:
            self.prepare_started[s].set()
            wait(self.gates[s], f"the prepare gate of {s}")
        if s.speed_kmh == BROKEN:
            raise RuntimeError("disk full")

    def set_scenario(self, s):
        self.log.add("set_scenario", s, self.index)
        self.apply_started.set()
        wait(self.apply_gate, "the apply gate")
        if self.apply_error is not None:
            raise self.apply_error
        self.scenario = s
        self.log.add("set_scenario done", s)
        self.apply_done.set()
        return self.index

    def advance(self, n):
        first = self.index
        self.log.add("advance", first)
        self.index += n
        chunk = Chunk(first, FS, ("x",), ("m",), np.full((1, n), float(first)))
        return Span(chunk, {}, (), np.array([first / FS]))


class FakePacer:
    """paced or not; ``hooks[k]()`` runs when chunk k is due; stopped like the real Pacer
    (Stopped when paced and stopped while waiting; unpaced never waits)."""

    def __init__(self, paced: bool, hooks=None):
        self.paced = paced
        self.hooks = hooks or {}

    def chunks_ahead(self, seconds, cap):
        return AHEAD if self.paced else 0

    def wait(self, k, stop):
        if k in self.hooks:
            self.hooks[k]()
        if self.paced and stop.is_set():
            raise Stopped
        return 0.0 if self.paced else None


class Rig:
    """A fake simulator, its scheduler (prepares in this process unless ``preparer``) and a
    streamer of ``n_chunks`` chunks; ``hooks[k]()`` runs when chunk k is due, ``published[k]()``
    after it went out."""

    def __init__(self, paced=False, n_chunks=8, hooks=None, preparer=None, published=None):
        self.log = Log()
        self.sim = FakeSim(self.log)
        self.stop = threading.Event()
        self.warnings = []

        outer = self

        class Logger:
            def info(self, text):
                pass

            def warning(self, text):
                outer.warnings.append(text)

            error = warning

        self.changes = ChangeScheduler(
            self.sim,
            self.sim.scenario,
            VALUES,
            SPECS,
            build,
            preparer=preparer,
            log=Logger(),
            on_applied=lambda c: self.log.add("applied", c.scenario, c.valid_from_sample_index),
        )
        self.pacer = FakePacer(paced, hooks)
        self.stats = StreamStats(FS, N, 0.01)
        self.streamer = Streamer(
            self.sim,
            N,
            self.pacer,
            self.stats,
            self._publish,
            changes=self.changes,
            n_chunks=n_chunks,
        )
        self.published_hooks = published or {}
        self.changes.start()

    def _publish(self, span):
        self.log.add("publish", span.first_sample_index)
        hook = self.published_hooks.get(span.first_sample_index // N)
        if hook is not None:
            hook()

    def run(self):
        try:
            self.streamer.run(self.stop)
        finally:
            self.changes.stop()
            self.changes.join(T_OUT)
        assert not self.changes._worker.is_alive()

    def request(self, **changes):
        ok, reason = self.changes.request(changes)
        assert ok, reason

    def ready(self):
        assert self.changes.wait_prepared(T_OUT), "the change was not prepared"

    def calls(self, *kinds):
        """The log without the streaming entries, or only ``kinds``."""
        if kinds:
            return [c for c in self.log if c[0] in kinds]
        return [c for c in self.log if c[0] not in ("advance", "publish")]

    def stream_entries(self):
        return [c for c in self.log if c[0] in ("advance", "publish")]


def applied(s, index, prepared=False):
    """The calls of a change applied at sample ``index`` (after its check and prepare)."""
    head = [("check", s), ("prepare", s)] if prepared else []
    return [*head, ("set_scenario", s, index), ("set_scenario done", s), ("applied", s, index)]


def streamed(indices):
    """advance then publish of each chunk (the unpaced order)."""
    return [e for i in indices for e in (("advance", i * N), ("publish", i * N))]


A = Scen(250.0, -10.0)


# ----------------------------------------------------------------------------- requests
def test_an_invalid_change_is_rejected_with_its_one_line_reason_and_changes_nothing():
    rig = Rig()
    ok, reason = rig.changes.request({"speed_kmh": TOO_FAST})
    assert not ok
    assert reason == "speed_kmh = 500.0 rejected: ir_length_s = 0.04: too short for this track"
    assert rig.warnings == [reason]
    ok, reason = rig.changes.request({"speed_kmh": -5.0})  # out of range: not even checked
    assert not ok and "speed_kmh" in reason and "-5.0" in reason and "\n" not in reason
    assert rig.changes.request({"use_sim_time": True}) == (True, "")  # not a runtime parameter
    rig.run()
    assert rig.calls() == [("check", Scen(TOO_FAST, -10.0))]
    assert rig.stream_entries() == streamed(range(8))
    assert rig.changes.values == VALUES and rig.changes.n_changes == 0 and rig.changes.valid_from == 0


def test_a_change_after_a_rejected_one_starts_from_the_accepted_values():
    def requests():
        assert not rig.changes.request({"speed_kmh": TOO_FAST})[0]
        rig.request(roughness_offset_db=-5.0)
        rig.ready()

    rig = Rig(hooks={2: requests})
    rig.run()
    new = Scen(300.0, -5.0)
    assert rig.calls() == [("check", Scen(TOO_FAST, -10.0)), *applied(new, 3 * N, prepared=True)]


# ----------------------------------------------------------------------------- unpaced
def test_a_change_before_the_first_chunk_applies_from_sample_0():
    rig = Rig()
    rig.request(speed_kmh=250)  # an int, accepted as a float
    rig.ready()
    rig.run()
    assert rig.log == [*applied(A, 0, prepared=True), *streamed(range(8))]
    assert rig.changes.valid_from == 0 and rig.changes.scenario == A and rig.sim.scenario == A


def test_a_change_between_chunks_applies_at_the_next_boundary():
    def request():
        rig.request(speed_kmh=250.0)
        rig.ready()

    rig = Rig(hooks={2: request})
    rig.run()
    assert rig.log == [
        *streamed(range(2)),
        ("advance", 2 * N),
        ("check", A),
        ("prepare", A),
        ("publish", 2 * N),
        *applied(A, 3 * N),
        *streamed(range(3, 8)),
    ]
    (change,) = rig.changes.log
    assert change.valid_from_sample_index == 3 * N and change.prepare_pid == os.getpid()
    assert rig.changes.n_changes == 1 and rig.changes.prepare_s >= 0 and change.apply_s >= 0


def gated_request(rig):
    """Request A with its prepare held at the gate, once the prepare runs."""
    rig.sim.gate(A)
    rig.request(speed_kmh=250.0)
    wait(rig.sim.prepare_started[A], "the prepare")


def test_chunks_go_on_while_the_prepare_runs_and_the_change_applies_after_it():
    def release():
        assert rig.calls("set_scenario") == []  # chunks 1 .. 3 went out meanwhile
        rig.sim.gates[A].set()
        rig.ready()

    rig = Rig(hooks={1: lambda: gated_request(rig), 4: release})
    rig.run()
    assert rig.log == [
        *streamed(range(1)),
        ("advance", N),
        ("check", A),
        ("prepare", A),
        ("publish", N),
        *streamed(range(2, 5)),
        *applied(A, 5 * N),
        *streamed(range(5, 8)),
    ]


def test_stop_while_the_prepare_runs_applies_nothing():
    rig = Rig(n_chunks=None, hooks={1: lambda: gated_request(rig), 3: lambda: rig.stop.set()})
    streaming = threading.Thread(target=rig.streamer.run, args=(rig.stop,))
    streaming.start()
    streaming.join(T_OUT)
    assert not streaming.is_alive()  # the stream ended with the prepare still running
    assert rig.changes._worker.is_alive()
    rig.changes.stop()
    rig.sim.gates[A].set()  # the prepare ends after the stop: the worker ends, nothing applies
    rig.changes.join(T_OUT)
    assert not rig.changes._worker.is_alive()
    assert rig.calls() == [("check", A), ("prepare", A)]
    assert rig.stream_entries() == streamed(range(4))  # unpaced: chunk 3 still went out
    assert rig.changes.n_changes == 0


class FakeChild:
    """A ChildPreparer: ``prepare`` runs until closed (then PrepareError, as a killed child
    gives), or fails at once with ``fail``."""

    def __init__(self, fail=False):
        self.fail = fail
        self.started = threading.Event()
        self.closed = threading.Event()
        self.calls = []

    def prepare(self, s):
        self.calls.append(s)
        self.started.set()
        if self.fail:
            raise PrepareError("cannot start the prepare process: no python")
        wait(self.closed, "close")
        raise PrepareError("the prepare process died")

    def close(self):
        self.closed.set()


def test_stop_while_a_child_prepares_ends_the_worker_without_a_fallback():
    def request():
        rig.request(speed_kmh=250.0)
        wait(child.started, "the child")

    child = FakeChild()
    rig = Rig(n_chunks=None, preparer=child, hooks={1: request, 2: lambda: rig.stop.set()})
    rig.streamer.run(rig.stop)
    rig.changes.stop()
    child.close()  # as the node's finish() does: the child dies, its prepare fails
    rig.changes.join(T_OUT)
    assert not rig.changes._worker.is_alive()
    assert child.calls == [A] and rig.calls() == [("check", A)]  # not prepared in this process
    assert rig.warnings == [] and rig.stream_entries() == streamed(range(3))


def test_a_child_that_cannot_start_is_replaced_by_this_process():
    def request():
        rig.request(speed_kmh=250.0)
        rig.ready()

    child = FakeChild(fail=True)
    rig = Rig(preparer=child, hooks={2: request})
    rig.run()
    assert child.calls == [A]
    assert rig.calls() == applied(A, 3 * N, prepared=True)
    assert rig.warnings == [
        "cannot start the prepare process: no python; preparing runtime changes in this process from now on"
    ]
    assert rig.changes.log[0].prepare_pid == os.getpid()


B = Scen(250.0, -5.0)  # A, then roughness_offset_db -5 on top


def test_a_second_change_during_the_first_ones_prepare_supersedes_it():
    def requests():
        gated_request(rig)
        rig.request(roughness_offset_db=-5.0)
        rig.sim.gates[A].set()
        rig.ready()

    rig = Rig(hooks={1: requests})
    rig.run()
    assert rig.calls() == [("check", A), ("prepare", A), *applied(B, 2 * N, prepared=True)]
    assert rig.changes.n_changes == 1
    assert rig.changes.values == {"speed_kmh": 250.0, "roughness_offset_db": -5.0}
    assert rig.stream_entries() == streamed(range(8))


def test_two_changes_prepared_before_a_boundary_apply_the_latest_only():
    def requests():
        rig.request(speed_kmh=250.0)
        rig.ready()
        rig.request(roughness_offset_db=-5.0)
        rig.ready()

    rig = Rig(hooks={1: requests})
    rig.run()
    assert rig.calls() == [("check", A), ("prepare", A), *applied(B, 2 * N, prepared=True)]
    assert rig.changes.n_changes == 1


def test_a_change_after_an_applied_one_applies_after_it():
    def first():
        rig.request(speed_kmh=250.0)
        rig.ready()

    def second():
        rig.request(roughness_offset_db=-5.0)
        rig.ready()

    rig = Rig(hooks={1: first, 4: second})
    rig.run()
    assert rig.calls() == [*applied(A, 2 * N, prepared=True), *applied(B, 5 * N, prepared=True)]
    assert [c.valid_from_sample_index for c in rig.changes.log] == [2 * N, 5 * N]
    assert rig.changes.n_changes == 2 and rig.changes.valid_from == 5 * N and rig.changes.scenario == B
    assert rig.stream_entries() == streamed(range(8))


def test_a_change_whose_prepare_raises_is_counted_and_the_stream_goes_on():
    bad = Scen(BROKEN, -10.0)

    def broken():
        rig.request(speed_kmh=BROKEN)
        rig.ready()

    def good():
        rig.request(speed_kmh=250.0)
        rig.ready()

    rig = Rig(hooks={1: broken, 3: good})
    rig.run()
    assert rig.calls() == [("check", bad), ("prepare", bad), *applied(A, 4 * N, prepared=True)]
    assert rig.changes.prepare_errors == 1 and rig.changes.n_changes == 1
    assert rig.warnings == ["cannot prepare the new scenario: disk full"]
    assert rig.stream_entries() == streamed(range(8))


# ----------------------------------------------------------------------------- paced
def with_request_at_1(entries):
    """The stream's first entries when A is requested while chunk 1 is due."""
    return [*streamed(range(1)), ("advance", N), ("check", A), ("prepare", A), ("publish", N), *entries]


def held_request(rig):
    """Request A, prepared, with its set_scenario held at the apply gate."""
    rig.sim.apply_gate.clear()
    rig.request(speed_kmh=250.0)
    rig.ready()


def test_paced_the_apply_runs_while_the_chunks_computed_ahead_go_out():
    def release():  # the apply ends before chunk 4 goes out
        rig.sim.apply_gate.set()
        wait(rig.sim.apply_done, "the apply")

    rig = Rig(
        paced=True,
        n_chunks=10,
        hooks={1: lambda: held_request(rig), 2: lambda: wait(rig.sim.apply_started, "the apply"), 4: release},
    )
    rig.run()
    assert rig.log == with_request_at_1(
        [
            *[("advance", k * N) for k in (2, 3, 4)],  # ahead, with the old scenario
            ("set_scenario", A, 5 * N),  # in the helper thread, while these go out:
            ("publish", 2 * N),
            ("publish", 3 * N),
            ("set_scenario done", A),
            ("publish", 4 * N),
            ("applied", A, 5 * N),  # before the first chunk computed with it
            *streamed(range(5, 10)),
        ]
    )
    assert [t for t in threading.enumerate() if t.name == "apply"] == []


def test_paced_a_queue_that_runs_dry_waits_for_the_apply():
    def release_later():  # after chunk 4, the last one computed ahead: the stream waits
        threading.Timer(0.05, rig.sim.apply_gate.set).start()

    rig = Rig(
        paced=True,
        n_chunks=8,
        hooks={1: lambda: held_request(rig), 2: lambda: wait(rig.sim.apply_started, "the apply")},
        published={4: release_later},
    )
    rig.run()
    assert rig.log == with_request_at_1(
        [
            *[("advance", k * N) for k in (2, 3, 4)],
            ("set_scenario", A, 5 * N),
            *[("publish", k * N) for k in (2, 3, 4)],
            ("set_scenario done", A),
            ("applied", A, 5 * N),
            *streamed(range(5, 8)),
        ]
    )


def test_paced_a_change_before_the_first_chunk_applies_after_the_chunks_ahead():
    rig = Rig(paced=True)
    rig.request(speed_kmh=250.0)
    rig.ready()
    rig.sim.apply_gate.clear()  # held until the chunks computed ahead are out
    rig.pacer.hooks = {0: lambda: wait(rig.sim.apply_started, "the apply")}
    rig.published_hooks = {AHEAD - 1: rig.sim.apply_gate.set}
    rig.run()
    assert rig.log == [
        ("check", A),
        ("prepare", A),
        *[("advance", k * N) for k in range(AHEAD)],
        ("set_scenario", A, AHEAD * N),
        *[("publish", k * N) for k in range(AHEAD)],
        ("set_scenario done", A),
        ("applied", A, AHEAD * N),
        *streamed(range(AHEAD, 8)),
    ]


def test_paced_stop_during_the_apply_waits_for_it_and_records_nothing():
    def stop():
        wait(rig.sim.apply_started, "the apply")
        rig.stop.set()
        threading.Timer(0.05, rig.sim.apply_gate.set).start()

    rig = Rig(paced=True, n_chunks=None, hooks={1: lambda: held_request(rig), 2: stop})
    rig.run()  # returns after the apply ended
    assert rig.calls() == [("check", A), ("prepare", A), ("set_scenario", A, 5 * N), ("set_scenario done", A)]
    assert rig.stream_entries() == [*streamed(range(2)), *[("advance", k * N) for k in (2, 3, 4)]]
    assert rig.log[:6] == with_request_at_1([])
    assert rig.changes.n_changes == 0  # applied to the simulator, but the stream had ended


@pytest.mark.parametrize("paced", [False, True])
def test_an_apply_that_raises_ends_the_stream_with_the_error(paced):
    def request():
        rig.sim.apply_error = RuntimeError("set_scenario failed")
        rig.request(speed_kmh=250.0)
        rig.ready()

    rig = Rig(paced=paced, n_chunks=None, hooks={1: request})
    with pytest.raises(RuntimeError, match="set_scenario failed"):
        rig.run()
    assert rig.calls("applied") == [] and rig.changes.n_changes == 0


# ----------------------------------------------------------------------------- the rest
def test_an_unpaced_stream_waits_for_flow_control_every_ack_every_chunks():
    log = Log()
    stats = StreamStats(FS, N, 0.01)
    waits = []

    def flow_control():
        waits.append(len(log))
        return 1  # one topic timed out

    def publish(span):
        log.add("publish", span.first_sample_index)

    s = Streamer(FakeSim(log), N, FakePacer(False), stats, publish, flow_control=flow_control, ack_every=3,
                 n_chunks=7)  # fmt: skip
    s.run(threading.Event())
    assert waits == [6, 12] and stats.flow_waits == 2 and stats.flow_timeouts == 2
    assert log == streamed(range(7)) and stats.chunks == 7


def test_the_ros_free_modules_do_not_import_rclpy():
    code = (
        "import sys; import rollnoise_ros.scheduler, rollnoise_ros.streamer, rollnoise_ros.simulation, "
        "rollnoise_ros.convert; assert 'rclpy' not in sys.modules, 'rclpy imported'"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    r = subprocess.run(
        [sys.executable, "-P", "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert r.returncode == 0, r.stderr
