"""No silent consumer: a feed that stops while its publisher goes on is found, repaired and
reported (docs/ROS.md, "Queues and memory limits").

A DDS reader can stop receiving for good without seeing a gap: after the process was
stopped for more than about a second (SIGSTOP, a debugger, a loaded host), Fast DDS sometimes
delivers nothing more to it (measured: 4 of 24 runs of tests/ros/test_ros_backlog.py; the
cause, a replaced shared-memory port, and its remedy are in reception.py). Nothing in the
reader shows it. So the publisher says what it sent: the simulator's
``/diagnostics`` status ``simulator: published`` carries, per chunk topic, the number of
messages published so far (:func:`published_status`, every second). A consumer's
:class:`FeedWatchdog` compares that with what arrived:

* a topic is **stalled** when nothing arrived on it for ``stall_s`` while an advert received
  after its last message says that more was published than arrived and that the publisher
  went on since that message (a consumer that joined after the stream ended, or one that got
  everything, is not stalled);
* a subscription that has not matched its publisher yet (new, or just recreated: under load
  that can take longer than ``stall_s``) is left alone for ``MATCH_WAIT_S``; a watchdog that
  recreated it every ``stall_s`` would never let it match;
* the watchdog then destroys the topic's subscription and creates it anew (the consumer's own
  gap count, from the publisher's sequence numbers or the samples' indices, then counts the
  missing range exactly when data flow again), logs an error and reports ``<node>: feeds``
  at ERROR on ``/diagnostics`` at once and for ``HOLD_S`` after;
* the ``/diagnostics`` subscription itself is recreated when it has been silent for
  ``DIAG_SILENT_S`` (the same cut-off can hit it);
* **blind**: a consumer can be cut off from everything at once (measured after a SIGSTOP:
  its data and the simulator's adverts both stopped while its own timers ran on, and the
  others no longer heard its diagnostics either). When no watched topic and no advert arrived
  for ``BLIND_S`` although the last advert said more chunks were to come and a publisher of a
  watched topic is still matched (a publisher that exited is not a blind consumer), it reports that at
  ERROR in its log (and on /diagnostics, which may not get out) and recreates every
  subscription (a cut-off is repaired by the rule above; this one reports what is left);
* **cut off**: when Fast DDS has replaced the shared-memory port the consumer listens on
  (reception.py reads it from the process's memory map), and once nothing has arrived for
  QUIET_S, every watched subscription and the ``/diagnostics`` one move to a standby
  participant, and the move is reported at ERROR at once and for ``HOLD_S``; the other rules
  wait meanwhile;
* after the consumer itself was stopped (its check timer ran more than ``4 CHECK_PERIOD_S``
  late), every topic gets a new grace period: the backlog that waits in its queues arrives
  after the timer, and a resubscription would throw it away.

Times are the monotonic clock [s].
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rollnoise_ros import topics as T
from rollnoise_ros.nodes.base import Status
from rollnoise_ros.reception import Receiver

PUBLISHED_TASK = "published"  # the simulator's status: "<prog>: published"
STALL_S = 1.0  # nothing arrived for this long while more was published: stalled
CHECK_PERIOD_S = 0.25
DIAG_SILENT_S = 3.0  # the /diagnostics subscription is recreated after this much silence
HOLD_S = 5.0  # a stall is reported at ERROR this long
BLIND_S = 2.5  # no data on any topic and no advert for this long, publishers in the graph: blind
MATCH_WAIT_S = 5.0  # a subscription not matched to a publisher yet is left alone this long
QUIET_S = 0.5  # a cut-off consumer moves to a new participant once nothing arrived for this long


REMAINING_KEY = "remaining_chunks"  # of the advert: chunks still to come per topic ("unbounded")


def published_status(counts: dict[str, int], remaining: int | None) -> Status:
    """The publisher's advert: messages published so far per (resolved) topic name, and how
    many chunks per topic are still to come (None: the stream has no end)."""
    values = {**counts, REMAINING_KEY: "unbounded" if remaining is None else remaining}
    return Status(PUBLISHED_TASK, "ok", f"messages published on {len(counts)} topic(s)", values)


class FeedWatchdog:
    """Watches the subscriptions made through :meth:`subscribe` (module docstring). The node
    calls :meth:`arrived` for every message and adds :meth:`status` to its diagnostics;
    ``on_stall`` runs after a repair (the nodes publish their diagnostics at once)."""

    def __init__(
        self, node, on_stall: Callable[[], None] | None = None, stall_s: float = STALL_S, receiver=None
    ):
        from diagnostic_msgs.msg import DiagnosticArray

        self.node, self.on_stall, self.stall_s = node, on_stall, stall_s
        self._diag_type = DiagnosticArray
        self.receiver = receiver or Receiver(node)  # the node the subscriptions live on (reception.py)
        self._subs: dict[str, list] = {}  # topic -> [factory, subscription, when created, its node]
        self._first_data: float | None = None
        self._cut: str | None = None  # a cut-off found, not acted on yet
        self._advert: dict[str, tuple[int, float]] = {}  # topic -> (published, when heard)
        self._arrived: dict[str, int] = {}
        self._last: dict[str, float] = {}  # last arrival (or subscription) per topic
        self._base: dict[str, int] = {}  # the publisher's count as of that moment
        self.resubscriptions = 0
        self.last_stall: tuple[float, str] | None = None
        self._diag = self._diag_node = None
        self._diag_heard = self._last_check = time.monotonic()
        self._advert_heard: float | None = None  # last advert (the publisher's counts)
        self._more_to_come = False  # the last advert announced chunks still to come
        self._subscribe_diagnostics()
        node.create_timer(CHECK_PERIOD_S, self.check)

    def _subscribe_diagnostics(self) -> None:
        if self._diag is not None:
            self._diag_node.destroy_subscription(self._diag)
        self._diag_node = self.receiver.node
        self._diag = self._diag_node.create_subscription(
            self._diag_type, T.DIAGNOSTICS_TOPIC, self._on_diagnostics, T.qos("diagnostics")
        )

    def subscribe(self, topic: str, factory: Callable[[object], object]):
        """``factory(node)`` (the create_subscription call for ``topic`` on ``node``), kept to
        be called again on a stall or a new participant; returns the subscription."""
        name = self._name(topic)
        node = self.receiver.node
        sub = factory(node)
        self._subs[name] = [factory, sub, time.monotonic(), node]
        self._news(name)
        return sub

    def _renew(self, entry: list, now: float) -> None:
        """Recreate one watched subscription on the current reception node."""
        entry[3].destroy_subscription(entry[1])
        entry[3] = self.receiver.node
        entry[1], entry[2] = entry[0](entry[3]), now

    def _renew_all(self, now: float) -> None:
        """Recreate every watched subscription and the /diagnostics one on the current
        reception node, each with a new grace period."""
        for name, entry in self._subs.items():
            self._renew(entry, now)
            self._news(name)
        self._subscribe_diagnostics()
        self._diag_heard = now
        self.resubscriptions += len(self._subs)

    def arrived(self, topic: str) -> None:
        if self._first_data is None:
            self._first_data = time.monotonic()
        name = self._name(topic)
        self._arrived[name] = self._arrived.get(name, 0) + 1
        self._news(name)

    def _news(self, name: str) -> None:
        self._last[name] = time.monotonic()
        if name in self._advert:
            self._base[name] = self._advert[name][0]
        else:
            self._base.pop(name, None)

    def _name(self, topic: str) -> str:
        return T.absolute(topic, self.node.get_namespace())

    def _on_diagnostics(self, arr) -> None:
        now = time.monotonic()
        self._diag_heard = now
        for st in arr.status:
            if st.name.endswith(f": {PUBLISHED_TASK}"):
                self._advert_heard = now
                for kv in st.values:
                    if kv.key == REMAINING_KEY:
                        self._more_to_come = kv.value == "unbounded" or (
                            kv.value.isdigit() and int(kv.value) > 0
                        )
                    elif kv.value.isdigit():
                        self._advert[kv.key] = (int(kv.value), now)
                        self._base.setdefault(kv.key, int(kv.value))

    def check(self) -> None:
        now = time.monotonic()
        if now - self._last_check > 4 * CHECK_PERIOD_S:  # this process was stopped: grace
            for name in self._subs:
                self._news(name)
        self._last_check = now
        why = self.receiver.cut_off(now, self._first_data)
        if why is not None:
            self._cut = why  # moved once what waits in the queues has been taken
            if self.receiver.injected:  # the injected fault: deaf from now on
                for entry in self._subs.values():
                    entry[3].destroy_subscription(entry[1])
        if self._cut is not None:  # the other rules wait while a cut-off is pending
            if now - max(self._last.values(), default=0.0) >= QUIET_S:
                self._move(self._cut, now)
                self._cut = None
            return
        if self._blind(now):
            return
        if now - self._diag_heard > DIAG_SILENT_S:
            self._subscribe_diagnostics()
            self._diag_heard = now
        for name, entry in self._subs.items():
            advert = self._advert.get(name)
            if advert is None:
                continue
            published, heard = advert
            got, last, base = self._arrived.get(name, 0), self._last[name], self._base.get(name, published)
            matching = entry[1].get_publisher_count() == 0 and now - entry[2] < MATCH_WAIT_S
            if published > max(got, base) and heard > last and now - last > self.stall_s and not matching:
                self._repair(name, entry, now - last, published - base, now)

    def _blind(self, now: float) -> bool:
        """The blind rule (module docstring); True when it acted."""
        if self._first_data is None or not self._subs:
            return False
        if self._advert_heard is None or not self._more_to_come:
            return False
        if all(entry[1].get_publisher_count() == 0 for entry in self._subs.values()):
            return False  # the publishers have gone: the stream ended without a last advert
        quiet = min(now - self._last[n] for n in self._subs)
        if min(quiet, now - self._advert_heard) <= BLIND_S:
            return False
        text = (
            f"receiving nothing: no data on {len(self._subs)} topic(s) for {quiet:.1f} s and no advert "
            "of the publisher's counts, although its last advert announced more; every subscription "
            "recreated"
        )
        self._renew_all(now)
        self._advert_heard = now
        self._report(text, now)
        return True

    def _move(self, why: str, now: float) -> None:
        """Cut off (reception.py): every watched subscription and the /diagnostics one move to
        a node on a new participant; the consumer's gap counts count what was missed."""
        quiet = now - max(self._last.values(), default=now)  # since the last message
        node = self.receiver.renew()
        self._renew_all(now)
        text = (
            f"cut off: {why}; nothing arrived for {quiet:.2f} s; {len(self._subs)} subscription(s) "
            f"moved to a new participant ({node.get_name()}); what was missed is counted when data arrive"
        )
        self._report(text, now)

    def _report(self, text: str, now: float) -> None:
        self.last_stall = (now, text)
        self.node.get_logger().error(text)
        if self.on_stall is not None:
            self.on_stall()

    def _repair(self, name: str, entry: list, silent_s: float, missing: int, now: float) -> None:
        self._renew(entry, now)
        self._news(name)
        self.resubscriptions += 1
        text = (
            f"{name}: nothing arrived for {silent_s:.1f} s while the publisher sent {missing} more; "
            "subscription recreated (the gap is counted when data arrive)"
        )
        self._report(text, now)

    def summary(self) -> dict:
        """For a node's summary: the subscriptions recreated and the new participants made."""
        return {"resubscriptions": self.resubscriptions, "new_participants": self.receiver.renewals}

    def status(self) -> Status:
        """``feeds``: ERROR for HOLD_S after a stall, else OK; the resubscriptions so far."""
        values = {
            "resubscriptions": self.resubscriptions,
            "new_participants": self.receiver.renewals,
            "watched_topics": len(self._subs),
        }
        if self.last_stall is not None and time.monotonic() - self.last_stall[0] < HOLD_S:
            return Status("feeds", "error", self.last_stall[1], values)
        return Status("feeds", "ok", f"{len(self._subs)} topic(s) flowing or idle", values)
