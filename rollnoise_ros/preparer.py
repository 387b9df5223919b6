"""Prepare a runtime scenario change in a child process (no ROS here).

:meth:`rollnoise_core.timedomain.Simulator.prepare` validates a changed scenario and does the
expensive part of the switch ahead of time (today: it builds the rail table into the disk cache,
``$ROLLNOISE_CACHE``), so that :meth:`~rollnoise_core.timedomain.Simulator.set_scenario` later
finds it ready. Run in a thread of the simulator node, that work holds the GIL for seconds and
the stream thread misses its deadlines (27-45 % late chunks during a cold change, measured). In
a child process it only competes for a CPU core, and the child runs at a lower priority.

:class:`ChildPreparer` starts ``python -m rollnoise_ros.preparer`` at its first use and keeps it
for later changes. Each request is a pickled ``(simulator_kwargs, new_scenario)``; the child
builds ``Simulator(**simulator_kwargs)`` (the running scenario: its own preparation is already
in the cache) and calls ``prepare(new_scenario)`` on it. So whatever ``prepare`` does in a
future engine, it runs there; what it leaves in the disk cache is what ``set_scenario`` uses.

The child runs at a lower priority (:func:`_lower_priority`, ``nice``). It never outlives the node:
it asks the kernel to kill it when its parent goes (``PR_SET_PDEATHSIG``, Linux), exits at the
end of its input, and :meth:`ChildPreparer.close` ends it.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
import time

__all__ = ["ChildPreparer", "PrepareError"]

_LEN = struct.Struct("<Q")
#: Default niceness of the child (its session's autogroup too, see _lower_priority): low
#: enough that a paced stream and its subscribers are never delayed by the build (measured),
#: high enough that the build still gets ~10 % of a core on a fully loaded machine (at 19 it
#: got ~1.5 %, and a change waited minutes behind a busy stream).
NICE = 10


class PrepareError(RuntimeError):
    """The child process could not be started or died (the change itself was not judged)."""


def _send(fh, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(_LEN.pack(len(data)) + data)
    fh.flush()


def _recv(fh):
    head = fh.read(_LEN.size)
    if len(head) < _LEN.size:
        raise EOFError
    (n,) = _LEN.unpack(head)
    data = fh.read(n)
    if len(data) < n:
        raise EOFError
    return pickle.loads(data)


class ChildPreparer:
    """``prepare(new)`` runs ``Simulator(**simulator_kwargs).prepare(new)`` in a child process.

    Returns ``{"pid", "seconds"}``; raises ValueError with the child's one-line reason if the
    scenario is refused, PrepareError if the child cannot do the work. Thread-safe (one
    request at a time).
    """

    def __init__(self, simulator_kwargs: dict, nice: int = NICE):
        self.simulator_kwargs = dict(simulator_kwargs)
        self.nice = int(nice)
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()
        self._closed = False

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None and self._proc.poll() is None else None

    def _start(self):
        if self._proc is not None and self._proc.poll() is None:
            return self._proc
        self._proc = subprocess.Popen(
            [sys.executable, "-P", "-m", "rollnoise_ros.preparer", str(os.getpid()), str(self.nice)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=None,  # the child's own errors reach the node's log output
            close_fds=True,
        )
        return self._proc

    def prepare(self, new) -> dict:
        with self._lock:
            if self._closed:
                raise PrepareError("the preparer is closed")
            try:
                proc = self._start()
                _send(proc.stdin, (self.simulator_kwargs, new))
                reply = _recv(proc.stdout)
            except (OSError, EOFError, pickle.PickleError) as exc:
                code = self._proc.poll() if self._proc is not None else None
                self._kill()
                raise PrepareError(
                    f"the prepare process failed ({type(exc).__name__}"
                    + (f", exit code {code}" if code is not None else "")
                    + ")"
                ) from None
        if reply.get("error") is not None:
            kind, text = reply["error"]
            if kind == "ValueError":
                raise ValueError(text)
            raise PrepareError(f"{kind}: {text}")
        return {"pid": reply["pid"], "seconds": reply["seconds"]}

    def _kill(self):
        p, self._proc = self._proc, None
        if p is None:
            return
        for fh in (p.stdin, p.stdout):
            try:
                fh.close()
            except OSError:
                pass
        try:
            p.wait(2.0)  # the end of its input makes an idle child exit
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5.0)

    def close(self) -> None:
        """End the child (waits at most ~2 s; a child still building is killed)."""
        self._closed = True
        p = self._proc
        if p is not None and p.poll() is None and self._lock.locked():
            p.kill()  # a request is running: do not wait for the build
        with self._lock:
            self._kill()


# ----------------------------------------------------------------------------- the child
def _die_with_parent(parent: int) -> None:
    """Linux: SIGKILL when the parent goes; then check it did not go already."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:
        os._exit(0)


def _lower_priority(nice: int) -> None:
    """Run below the other processes of the machine, not only below the node.

    ``nice`` alone is not enough on Linux with autogroup scheduling (the default on desktop
    and many server kernels): CPU time is first shared between sessions, so a busy child in
    the node's session takes the node's share against every other process (measured: chunks
    reached a subscriber up to 150 ms late while the table was built). A session of its own
    whose autogroup has the same niceness makes the child yield to every other session. The
    child still dies with the node (PR_SET_PDEATHSIG) and ends at the end of its input.
    """
    try:
        os.nice(nice)
    except OSError:
        pass
    try:
        os.setsid()
        with open("/proc/self/autogroup", "w") as fh:
            fh.write(str(nice))
    except OSError:
        pass


def _child(parent: int, nice: int) -> int:
    _die_with_parent(parent)
    _lower_priority(nice)
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing may write into the reply pipe
    from rollnoise_core.timedomain import Simulator

    sims: dict[bytes, Simulator] = {}
    while True:
        try:
            kwargs, new = _recv(stdin)
        except EOFError:
            return 0
        t = time.monotonic()
        try:
            key = pickle.dumps(kwargs)
            sim = sims.get(key)
            if sim is None:
                sims.clear()
                sim = sims[key] = Simulator(**kwargs)
            sim.prepare(new)
            reply = {"pid": os.getpid(), "seconds": time.monotonic() - t, "error": None}
        except Exception as exc:
            reply = {"pid": os.getpid(), "error": (type(exc).__name__, " ".join(str(exc).split()))}
        try:
            _send(stdout, reply)
        except OSError:
            return 0


if __name__ == "__main__":
    raise SystemExit(_child(int(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else NICE))
