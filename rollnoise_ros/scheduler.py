"""Runtime scenario changes of a running simulator, scheduled across three threads (no ROS here).

The *source* is what the stream drives: a :class:`rollnoise_core.timedomain.Simulator`, or one
with a microphone riding on it (:class:`rollnoise_ros.streamer.WithMicrophone`); it has
``check(new)`` (fast, one-line ValueError), ``prepare(new)`` (slow: builds the rail table into
the disk cache), ``set_scenario(new) -> first sample index computed with it`` and
``advance(n) -> Span``. A change passes three threads:

1. **request** (the caller's thread; in the node the ROS executor, ``ros2 param set``):
   :meth:`ChangeScheduler.request` checks each value against its
   :class:`~rollnoise_ros.params.Param` spec, builds the new scenario from the values accepted
   so far with these on top (``build(values)``) and asks ``source.check``. A refused change
   returns its one-line reason and changes nothing; an accepted one becomes the *requested*
   scenario, and its values the base of the next request.
2. **prepare** (this module's worker thread, :meth:`ChangeScheduler.start`): prepares the
   requested scenario with ``preparer.prepare(new)`` (a
   :class:`rollnoise_ros.preparer.ChildPreparer`: in a child process, so the stream keeps the
   GIL), or with ``source.prepare(new)`` in this process when there is no preparer or once the
   child failed (:class:`~rollnoise_ros.preparer.PrepareError`: logged once, the same change is
   then prepared here). A prepared scenario becomes *ready*, unless a newer request came in
   meanwhile: that one is prepared next and the older one is dropped. A ready scenario that the
   stream has not taken yet is replaced by a newer ready one. So for several changes in a row
   the latest wins; a change requested after an earlier one was applied is applied after it. A
   prepare that fails otherwise (unexpected: the change was checked) is logged, counted in
   :attr:`~ChangeScheduler.prepare_errors` and dropped; the stream goes on unchanged.
3. **stream** (:class:`rollnoise_ros.streamer.Streamer`): between two chunks it takes the ready
   scenario (:meth:`~ChangeScheduler.take_ready`), applies it (:meth:`~ChangeScheduler.apply`:
   ``source.set_scenario``, in the stream thread or a helper thread) and, in the stream thread,
   records it (:meth:`~ChangeScheduler.applied`, which calls ``on_applied(change)``: the node
   publishes the latched Scenario from there).

:meth:`ChangeScheduler.stop` ends the worker: at once when it waits, after the prepare it is
running otherwise (a :class:`~rollnoise_ros.preparer.ChildPreparer` that is closed meanwhile
ends its prepare with PrepareError).
"""

from __future__ import annotations

import collections
import os
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from rollnoise_ros.params import Param, ParamError, check_value
from rollnoise_ros.preparer import PrepareError

__all__ = ["Change", "ChangeScheduler", "Ready", "CHANGES_KEPT"]

CHANGES_KEPT = 1000  # applied changes kept in ChangeScheduler.log (all are counted)


@dataclass(frozen=True)
class Ready:
    """A prepared scenario waiting for the next chunk boundary."""

    scenario: Any
    prepare_s: float  #: how long its prepare took [s]
    prepare_pid: int | None  #: the process that prepared it


@dataclass(frozen=True)
class Change:
    """An applied change: ``valid_from_sample_index`` is the first sample computed with it."""

    scenario: Any
    valid_from_sample_index: int
    prepare_s: float
    prepare_pid: int | None
    apply_s: float  #: how long ``set_scenario`` took [s]

    def to_dict(self) -> dict:
        """The change as listed in the node's ``summary_json`` (``scenario_changes``)."""
        s = self.scenario
        return {
            "valid_from_sample_index": self.valid_from_sample_index,
            "speed_mps": s.speed_mps,
            "pad_stiffness_npm": s.track.pad.stiffness_npm,
            "roughness_offset_db": s.roughness_offset_db,
            "prepare_s": self.prepare_s,
            "prepare_pid": self.prepare_pid,
            "prepared_in": "child process" if self.prepare_pid != os.getpid() else "this process",
            "apply_s": self.apply_s,
        }


class _NullLog:
    def info(self, text):
        pass

    warning = error = info


class ChangeScheduler:
    """The runtime changes of one source (module docstring).

    ``scenario``: the running one; ``values``: the parameter values it was built from;
    ``specs``: the changeable parameters (others given to :meth:`request` are ignored);
    ``build(values)``: the scenario of a set of values (ValueError with one line);
    ``preparer``: has ``prepare(scenario)`` returning ``{"pid": ...}`` (None: prepare in this
    process); ``log``: has ``info``, ``warning`` and ``error`` (an rclpy or logging logger);
    ``on_applied(change)``: called by :meth:`applied`.

    State, read by the stream thread and the diagnostics: :attr:`scenario` (the last applied),
    :attr:`valid_from` (its first sample), :attr:`n_changes`, :attr:`log` (the last
    ``CHANGES_KEPT`` :class:`Change`), :attr:`prepare_s` and :attr:`prepare_pid` (the last
    prepare), :attr:`prepare_errors`.
    """

    def __init__(
        self,
        source,
        scenario,
        values: Mapping[str, Any],
        specs: Mapping[str, Param],
        build: Callable[[dict], Any],
        preparer=None,
        log=None,
        on_applied: Callable[[Change], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.source = source
        self.scenario = scenario
        self.values = dict(values)
        self.specs = dict(specs)
        self.build = build
        self.preparer = preparer
        self.logger = log if log is not None else _NullLog()
        self.on_applied = on_applied
        self.clock = clock
        self.valid_from = 0
        self.n_changes = 0
        self.log: collections.deque[Change] = collections.deque(maxlen=CHANGES_KEPT)
        self.prepare_s: float | None = None
        self.prepare_pid: int | None = None
        self.prepare_errors = 0
        self._cond = threading.Condition()
        self._requested = None  # the latest accepted scenario not yet prepared
        self._ready: Ready | None = None  # prepared, to be applied at the next chunk boundary
        self._wake = False
        self._stopped = False
        self._in_process = preparer is None
        self._worker: threading.Thread | None = None

    # ------------------------------------------------------------------ request (any thread)
    def request(self, changes: Mapping[str, Any]) -> tuple[bool, str]:
        """Accept or refuse a change of some parameters: ``(True, "")``, or ``(False, reason)``
        with nothing changed. Names not in ``specs`` are ignored (nothing to change: accepted)."""
        checked = {}
        for name, value in changes.items():
            if name not in self.specs:
                continue
            try:
                checked[name] = check_value(self.specs[name], value)
            except ParamError as exc:
                return False, str(exc)
        if not checked:
            return True, ""
        with self._cond:
            values = {**self.values, **checked}
        try:
            new = self.build(values)
            self.source.check(new)
        except ValueError as exc:
            what = ", ".join(f"{k} = {v!r}" for k, v in checked.items())
            reason = f"{what} rejected: {exc}"
            self.logger.warning(reason)
            return False, reason
        with self._cond:
            self.values = values
            self._requested = new
            self._wake = True
            self._cond.notify_all()
        self.logger.info(f"accepted {checked}; preparing the new scenario")
        return True, ""

    # ------------------------------------------------------------------ prepare (worker)
    def start(self) -> None:
        """Start the prepare worker (a daemon thread)."""
        self._worker = threading.Thread(target=self._prepare_loop, name="prepare", daemon=True)
        self._worker.start()

    def stop(self) -> None:
        """Ask the worker to end (it finishes a prepare it is running first)."""
        with self._cond:
            self._stopped = True
            self._cond.notify_all()

    def join(self, timeout: float | None = None) -> None:
        if self._worker is not None:
            self._worker.join(timeout)

    def wait_prepared(self, timeout: float | None = None) -> bool:
        """Wait until no accepted change waits for its prepare (True), or ``timeout`` [s]."""
        with self._cond:
            return self._cond.wait_for(lambda: self._requested is None, timeout)

    def _next_request(self):
        """The requested scenario to prepare, once woken; None when stopped."""
        with self._cond:
            while True:
                self._cond.wait_for(lambda: self._wake or self._stopped)
                self._wake = False
                if self._stopped:
                    return None
                if self._requested is not None:
                    return self._requested

    def _prepare_loop(self) -> None:
        while True:
            s = self._next_request()
            if s is None:
                return
            t = self.clock()
            try:
                if self._in_process:
                    self.source.prepare(s)
                    pid = os.getpid()
                else:
                    pid = self.preparer.prepare(s)["pid"]
            except PrepareError as exc:
                with self._cond:
                    if self._stopped:
                        return
                    # go on without the child; pacing may suffer while a table builds
                    self._in_process = True
                    self._wake = True
                self.logger.warning(f"{exc}; preparing runtime changes in this process from now on")
                continue
            except Exception as exc:  # checked before, so unexpected
                with self._cond:
                    self.prepare_errors += 1
                    if self._requested is s:
                        self._requested = None
                    self._cond.notify_all()
                self.logger.error(f"cannot prepare the new scenario: {exc}")
                continue
            with self._cond:
                self.prepare_s, self.prepare_pid = self.clock() - t, pid
                if self._requested is s:  # else superseded: the newer one is prepared next
                    self._requested = None
                    self._ready = Ready(s, self.prepare_s, pid)
                self._cond.notify_all()

    # ------------------------------------------------------------------ apply (stream)
    def take_ready(self) -> Ready | None:
        """The prepared change to apply now, if any (it is then no longer ready)."""
        with self._cond:
            ready, self._ready = self._ready, None
            return ready

    def apply(self, ready: Ready) -> Change:
        """``source.set_scenario`` (any thread; the stream does not advance meanwhile)."""
        t = self.clock()
        valid_from = self.source.set_scenario(ready.scenario)
        return Change(ready.scenario, int(valid_from), ready.prepare_s, ready.prepare_pid, self.clock() - t)

    def applied(self, change: Change) -> None:
        """Record an applied change and call ``on_applied`` (the stream thread, before any
        chunk computed with the new scenario is published)."""
        self.scenario = change.scenario
        self.valid_from = change.valid_from_sample_index
        self.n_changes += 1
        self.log.append(change)
        if self.on_applied is not None:
            self.on_applied(change)
