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
    w = W.FeedWatchdog(node, on_stall=lambda: stalls.append(1))
    first = w.subscribe("wheelset_0/contact_force", lambda: node.create_subscription(None, "cf"))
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
    w = W.FeedWatchdog(node)
    w.subscribe("a", lambda: node.create_subscription(None, "a"))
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
    w = W.FeedWatchdog(node)
    w.subscribe("a", lambda: node.create_subscription(None, "a"))
    w.subscribe("b", lambda: node.create_subscription(None, "b"))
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
    w = W.FeedWatchdog(node)
    w.subscribe("a", lambda: node.create_subscription(None, "a"))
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
        w = W.FeedWatchdog(node)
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
    w = W.FeedWatchdog(node)
    w.subscribe("a", lambda: node.create_subscription(None, "a"))
    w.arrived("a")
    w._on_diagnostics(advert({"/rollnoise/a": 1}, 100))
    node.matched = 0
    for _ in range(3 * int(W.BLIND_S / W.CHECK_PERIOD_S)):
        clock[0] += W.CHECK_PERIOD_S
        w.check()
    assert w.resubscriptions == 0 and node.errors == [] and w.status().level == "ok"


def test_a_silent_diagnostics_subscription_is_recreated(clock):
    node = FakeNode()
    W.FeedWatchdog(node).check()
    n = len(node.subs)
    clock[0] += W.DIAG_SILENT_S + 0.1
    w = W.FeedWatchdog(node)
    clock[0] += W.DIAG_SILENT_S + 0.1
    w.check()
    assert len(node.subs) == n + 2 and len(node.destroyed) == 1
