"""The feed watchdog's rule (rollnoise_ros/watchdog.py) on a stand-in node and a hand-driven
clock: a feed that stops while its publisher goes on is resubscribed and reported at ERROR;
one that got everything, or that joined after the stream ended, is not."""

import pytest

from rollnoise_ros import watchdog as W


class FakeSub:
    def __init__(self, node, n):
        self.node, self.n = node, n

    def get_publisher_count(self):
        return self.node.matched

    def __eq__(self, other):
        return other == self.n


class FakeNode:
    def __init__(self):
        self.subs, self.destroyed, self.errors = [], [], []
        self.publishers = 1  # what the graph lists per topic
        self.matched = 1  # publishers each subscription has matched

    def count_publishers(self, topic):
        return self.publishers

    def get_namespace(self):
        return "/rollnoise"

    def create_subscription(self, *args, **kw):
        self.subs.append(args[1] if len(args) > 1 else kw)
        return FakeSub(self, len(self.subs))

    def destroy_subscription(self, sub):
        self.destroyed.append(sub)

    def create_timer(self, period, cb):
        return None

    def get_logger(self):
        node = self

        class L:
            def error(self, text):
                node.errors.append(text)

        return L()


class FakeReceiver:
    """reception.Receiver without DDS: never cut off unless told."""

    def __init__(self, node):
        self.node, self.renewals, self.injected = node, 0, False
        self.reasons = []

    def cut_off(self, now, first_data):
        return self.reasons.pop(0) if self.reasons else None


def watchdog(node, **kw):
    return W.FeedWatchdog(node, receiver=FakeReceiver(node), **kw)


def advert(counts: dict, remaining=100):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    st = W.published_status(counts, remaining)
    arr = DiagnosticArray()
    arr.status = [
        DiagnosticStatus(
            name=f"simulator: {st.task}", values=[KeyValue(key=k, value=str(v)) for k, v in st.values.items()]
        )
    ]
    return arr


@pytest.fixture
def clock(monkeypatch):
    t = [100.0]
    monkeypatch.setattr(W.time, "monotonic", lambda: t[0])
    return t


def test_a_stalled_feed_is_resubscribed_and_reported(clock):
    node, stalls = FakeNode(), []
    w = watchdog(node, on_stall=lambda: stalls.append(1))
    first = w.subscribe("wheelset_0/contact_force", lambda n: node.create_subscription(None, "cf"))
    topic = "/rollnoise/wheelset_0/contact_force"
    for k in range(25):  # flowing: a message every 40 ms, adverts every second
        clock[0] += 0.04
        w.arrived("wheelset_0/contact_force")
        if k % 25 == 24:
            w._on_diagnostics(advert({topic: k + 1}))
        w.check()
    assert w.resubscriptions == 0 and w.status().level == "ok"
    for k in range(8):  # cut off: nothing arrives for 2 s, the publisher goes on
        clock[0] += 0.25
        if k % 4 == 3:
            w._on_diagnostics(advert({topic: 25 + 25 * (k + 1) // 4}))
        w.check()
    assert w.resubscriptions == 1 and stalls == [1]  # once, then a new grace period
    assert node.destroyed == [first] and node.subs[-1] == "cf"
    st = w.status()
    assert st.level == "error" and topic in st.message and "subscription recreated" in st.message
    clock[0] += W.HOLD_S + 0.1
    w.arrived("wheelset_0/contact_force")
    assert w.status().level == "ok" and w.status().values["resubscriptions"] == 1


def test_a_subscription_still_matching_is_left_alone(clock):
    """After a repair the new subscription has matched no publisher yet (discovery under load
    can take longer than STALL_S): no second repair for MATCH_WAIT_S, then one if it still has
    not matched."""
    node = FakeNode()
    w = watchdog(node)
    w.subscribe("a", lambda n: node.create_subscription(None, "a"))
    w.arrived("a")
    node.matched = 0
    t0 = clock[0]
    while clock[0] - t0 < W.MATCH_WAIT_S - 0.5:
        clock[0] += W.CHECK_PERIOD_S
        w._on_diagnostics(advert({"/rollnoise/a": int(40 * (clock[0] - t0)) + 1}))
        w.check()
    assert w.resubscriptions == 0
    for _ in range(4):
        clock[0] += W.CHECK_PERIOD_S
        w._on_diagnostics(advert({"/rollnoise/a": int(40 * (clock[0] - t0)) + 1}))
        w.check()
    assert w.resubscriptions == 1


def test_no_stall_after_the_end_or_for_a_late_joiner(clock):
    node = FakeNode()
    w = watchdog(node)
    w.subscribe("a", lambda n: node.create_subscription(None, "a"))
    w.subscribe("b", lambda n: node.create_subscription(None, "b"))
    for _ in range(10):
        w.arrived("a")
    for _ in range(5):  # a got all 10; b joined after the 7 messages it will never see
        clock[0] += 1.0
        w._on_diagnostics(advert({"/rollnoise/a": 10, "/rollnoise/b": 7}))
        w.check()
    assert w.resubscriptions == 0 and node.errors == []


def test_a_consumer_that_was_stopped_itself_gets_a_grace_period(clock):
    """Its timer runs 3.5 s late (SIGSTOP): the backlog in its queue arrives after the timer,
    so the first check after the stop must not throw it away."""
    node = FakeNode()
    w = watchdog(node)
    w.subscribe("a", lambda n: node.create_subscription(None, "a"))
    w.arrived("a")
    w._on_diagnostics(advert({"/rollnoise/a": 1}))
    clock[0] += 3.5
    w._on_diagnostics(advert({"/rollnoise/a": 90}))  # queued while stopped, handled now
    w.check()
    assert w.resubscriptions == 0


def test_a_blind_consumer_is_reported_when_more_was_announced(clock):
    """No data on any topic and no advert for BLIND_S (everything it receives stopped at once)
    although the last advert announced more chunks: ERROR and every subscription recreated;
    after an advert of the stream's end (0 to come), silence is not an error."""
    for remaining, expect in ((100, 1), (None, 1), (0, 0)):
        node = FakeNode()
        w = watchdog(node)
        w.subscribe("a", lambda n=node: n.create_subscription(None, "a"))
        w.arrived("a")
        w._on_diagnostics(advert({"/rollnoise/a": 1}, remaining))
        for _ in range(int(W.BLIND_S / W.CHECK_PERIOD_S) + 2):
            clock[0] += W.CHECK_PERIOD_S
            w.check()
        assert (w.resubscriptions > 0) == bool(expect)
        assert (w.status().level == "error") == bool(expect)
        if expect:
            assert "receiving nothing" in w.status().message and "receiving nothing" in node.errors[0]


def test_silence_after_the_publisher_left_is_not_blindness(clock):
    """The publisher exited before an advert of the stream's end could arrive: its last advert
    announced more, but no subscription has a publisher any longer, so silence is no error."""
    node = FakeNode()
    w = watchdog(node)
    w.subscribe("a", lambda n: node.create_subscription(None, "a"))
    w.arrived("a")
    w._on_diagnostics(advert({"/rollnoise/a": 1}, 100))
    node.matched = 0
    for _ in range(3 * int(W.BLIND_S / W.CHECK_PERIOD_S)):
        clock[0] += W.CHECK_PERIOD_S
        w.check()
    assert w.resubscriptions == 0 and node.errors == [] and w.status().level == "ok"


def test_a_silent_diagnostics_subscription_is_recreated(clock):
    node = FakeNode()
    watchdog(node).check()
    n = len(node.subs)
    clock[0] += W.DIAG_SILENT_S + 0.1
    w = watchdog(node)
    clock[0] += W.DIAG_SILENT_S + 0.1
    w.check()
    assert len(node.subs) == n + 2 and len(node.destroyed) == 1


def test_a_replaced_port_mapping_is_found_and_a_port_whose_owner_left_is_not(tmp_path):
    """reception.replaced_ports reads a memory map: a port mapped deleted whose path names
    another file now is replaced (Fast DDS made a new segment under the same name); one whose
    path is gone (its owner exited) is not, nor one still mapped whole."""
    from rollnoise_ros import reception

    prefix = str(tmp_path / "fastrtps_port")
    replaced, gone, whole = (tmp_path / f"fastrtps_port{n}" for n in (7411, 7413, 7415))
    for f in (replaced, whole):
        f.write_bytes(b"x")
    old_inode = replaced.stat().st_ino + 1  # the inode the mapping holds, no longer the path's

    def line(inode, path, deleted):
        return f"7f00-7f10 rw-s 00000000 00:1a {inode}                   {path}" + (
            " (deleted)" if deleted else ""
        )

    text = "\n".join(
        [
            line(old_inode, replaced, True),
            line(123, gone, True),
            line(whole.stat().st_ino, whole, False),
            line(old_inode, replaced, True),  # a second mapping of the same file
            "7f20-7f30 r-xp 00000000 08:01 42 /usr/lib/libc.so.6",
        ]
    )
    assert reception.replaced_ports(text, prefix) == [str(replaced)]


def test_a_cut_off_consumer_moves_its_subscriptions_to_a_new_participant(clock):
    """When the receiver finds the process cut off, and once nothing has arrived for QUIET_S
    (the queues' backlog taken first), every watched subscription and the /diagnostics one
    are destroyed on the old node and made on the new one, the feeds are reported at ERROR
    naming the cause, and the new participant is counted."""
    node, new = FakeNode(), FakeNode()
    w = watchdog(node)
    subs = [w.subscribe(t, lambda n, t=t: n.create_subscription(None, t)) for t in ("a", "b")]
    w.receiver.reasons = ["its shared-memory port /dev/shm/fastrtps_port7411 was replaced by another process"]

    def renew():
        w.receiver.renewals += 1
        w.receiver.node = new
        new.get_name = lambda: "record_rx1"
        return new

    w.receiver.renew = renew
    clock[0] += 0.3
    w.arrived("a")  # what waited in the queues still arriving: not moved yet
    w.check()
    assert node.destroyed == [] and new.subs == []
    clock[0] += W.QUIET_S
    w.check()
    assert all(s in node.destroyed for s in subs) and len(node.destroyed) == 3  # a, b, /diagnostics
    assert new.subs[-3:-1] == ["a", "b"] and new.subs[-1] == "/diagnostics"
    st = w.status()
    assert (
        st.level == "error" and "cut off: its shared-memory port" in st.message and "record_rx1" in st.message
    )
    assert st.values["new_participants"] == 1
    clock[0] += 0.3
    w.check()  # nothing more to move
    assert len(new.subs) == 3


def test_the_ports_a_process_listens_on_are_those_whose_lock_it_holds(tmp_path):
    """reception.own_ports: a port whose ``_el`` lock file the process has open is its own;
    one it only maps (to write to) is not."""
    from rollnoise_ros import reception

    fds = tmp_path / "fd"
    fds.mkdir()
    prefix = str(tmp_path / "fastrtps_port")
    (fds / "3").symlink_to(prefix + "7411_el")
    (fds / "4").symlink_to(prefix + "7413")
    (fds / "5").symlink_to("/usr/lib/libc.so.6")
    assert reception.own_ports(str(fds), prefix) == {prefix + "7411"}
