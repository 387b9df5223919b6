"""The participant a consumer receives on, renewed when Fast DDS cuts it off (docs/ROS.md,
"Queues and memory limits").

**The cut-off, as measured** (``/proc/<pid>/maps`` of a cut-off consumer in
``tests/ros/test_ros_backlog.py``): while a consumer is stopped (SIGSTOP, a debugger, a loaded
host), a publishing process's shared-memory health check can find the stopped listener of
the consumer's port unresponsive; Fast DDS then removes the port's segment and makes a new
one under the same name. Once resumed, the consumer listens on the old segment, which nobody
writes to any more: it receives nothing and sees no gap. Its memory map shows it: a mapping
of ``/dev/shm/fastrtps_port<N>`` marked ``(deleted)`` whose path now names another file
(:func:`replaced_ports`), and the port is one it listens on (:func:`own_ports`; the ports of the
others, which it writes to, are mapped too, and the port of a peer that was stopped beside it
can be replaced as well). A port whose owner exited is deleted but not replaced. With
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, rmw_fastrtps adds its own shared-memory transport
with Fast DDS's default 1 s health check, whatever a profile file sets.

**The remedy** (:class:`Receiver`): the watched subscriptions live on a reception node, first
the consumer's own. With it a standby participant is made (a new rclpy context and node, with
ports and a ``/diagnostics`` publisher of its own), so that the others have discovered it long
before it is needed. When a port the reception participant listens on has been replaced, and
once nothing has arrived for QUIET_S (what waits in the old subscriptions' queues, received
before the stop, is taken first: watchdog.py), the standby becomes the reception node: the
feed watchdog moves every watched subscription and its ``/diagnostics`` subscription there,
the node's diagnostics are published from it as well as from the old participant (which may
still reach the others: only its reception was cut), and a new standby is made. The
publishers are the same, so the consumer's own gap count (the publishers' sequence numbers,
the samples' indices) counts what was missed exactly. The new node's executor is spun beside
the node's own (``RollnoiseNode.receivers``, nodes/base.py). Latched topics are delivered again
on the new subscription. At most MAX_RENEWALS moves are made.

For tests, ``ROLLNOISE_FAULT_CUT_OFF_S=T`` injects the fault T seconds after the first message:
the consumer destroys its watched subscriptions (deaf, as if its port had been replaced) and
the remedy then runs as above.
"""

from __future__ import annotations

import os

from rollnoise_ros import topics as T

MAPS = "/proc/self/maps"
FDS = "/proc/self/fd"
PORT_PREFIX = "/dev/shm/fastrtps_port"
CHECK_S = 0.5  # the memory map is read at most this often
MAX_RENEWALS = 5
FAULT_ENV = "ROLLNOISE_FAULT_CUT_OFF_S"


def own_ports(fd_dir: str = FDS, prefix: str = PORT_PREFIX) -> set[str]:
    """The ports this process listens on: Fast DDS's listener holds its port's lock file
    ``<port>_el`` open (the ports it only writes to have none)."""
    out = set()
    try:
        names = os.listdir(fd_dir)
    except OSError:
        return out
    for fd in names:
        try:
            target = os.readlink(os.path.join(fd_dir, fd))
        except OSError:
            continue
        target = target.removesuffix(" (deleted)")
        if target.startswith(prefix) and target.endswith("_el"):
            out.add(target[: -len("_el")])
    return out


def replaced_ports(maps_text: str, prefix: str = PORT_PREFIX) -> list[str]:
    """The files under ``prefix`` (Fast DDS's shared-memory ports) that a mapping of
    ``maps_text`` (the format of /proc/<pid>/maps) holds deleted while the path now names
    another file (another inode)."""
    out = []
    for line in maps_text.splitlines():
        if prefix not in line or not line.endswith("(deleted)"):
            continue
        fields = line.split(None, 5)
        if len(fields) < 6:
            continue
        path = fields[5][: -len("(deleted)")].rstrip()
        try:
            replaced = os.stat(path).st_ino != int(fields[4])
        except (OSError, ValueError):
            continue  # gone (its owner exited) or unreadable
        if replaced and path not in out:
            out.append(path)
    return out


def _participant(name: str, namespace: str):
    """A new rclpy context with one node (its own DDS participant), an executor and a
    ``/diagnostics`` publisher (made now, so that it has matched the others' subscriptions by
    the time it is needed); and the ports the process listens on after it was made."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name, namespace=namespace, context=ctx, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    pub = node.create_publisher(DiagnosticArray, T.DIAGNOSTICS_TOPIC, T.qos("diagnostics"))
    return (ctx, node, executor), pub, own_ports()


class Receiver:
    """The reception node of a consumer ``node`` (module docstring). A standby participant is
    made with it, so that it is discovered long before it is needed: subscriptions made on an
    already discovered participant match at once, where a participant made after the cut-off
    took seconds to be discovered (measured: up to 4 s, sometimes longer than the rest of the
    stream)."""

    def __init__(self, node):
        self.owner = node
        self.node = node
        self.renewals = 0
        self.ports = own_ports()  # those of the current reception participant
        self._standby = None  # ((context, node, executor), its diagnostics publisher, its ports)
        self._handled: set[str] = set()
        self._next_check = 0.0
        fault = os.environ.get(FAULT_ENV, "")
        self._fault_s = float(fault) if fault else None
        self.injected = False
        node.closers.append(self.close)
        self._make_standby()

    def _make_standby(self) -> None:
        before = own_ports()
        name = f"{self.owner.get_name()}_rx{self.renewals + 1}"
        entry, pub, after = _participant(name, self.owner.get_namespace())
        self._standby = (entry, pub, after - before)

    def _drop_standby(self) -> None:
        close([self._standby[0]])
        self._standby = None

    def cut_off(self, now: float, first_data: float | None) -> str | None:
        """Why this consumer is cut off, once per replaced port (None: it is not, as far as
        can be seen); reads the memory map at most every CHECK_S. A replaced port of the
        standby participant gets a new standby."""
        if self.renewals >= MAX_RENEWALS or now < self._next_check:
            return None
        self._next_check = now + CHECK_S
        if self._fault_s is not None and first_data is not None and now - first_data >= self._fault_s:
            self._fault_s = None
            self.injected = True  # the watchdog makes the consumer deaf, as a cut-off does
            return "a replaced shared-memory port (fault injected by " + FAULT_ENV + ")"
        try:
            with open(MAPS) as f:
                text = f.read()
        except OSError:
            return None
        replaced = [p for p in replaced_ports(text) if p not in self._handled]
        self._handled.update(replaced)
        if any(p in self._standby[2] for p in replaced):
            self._drop_standby()
            self._make_standby()
        new = [p for p in replaced if p in self.ports]  # another participant's port is not a cut-off
        return f"its shared-memory port {new[0]} was replaced by another process" if new else None

    def renew(self):
        """The standby becomes the reception node (module docstring), a new standby is made;
        returns the reception node."""
        (entry, pub, ports), self._standby = self._standby, None  # made with the receiver
        self.renewals += 1
        self.owner.receivers.append(entry)
        node = entry[1]
        self.owner.diag_pubs.append(pub)
        self.node, self.ports = node, ports
        if self.renewals < MAX_RENEWALS:
            self._make_standby()
        return node

    def close(self) -> None:
        """Shut the standby down (the reception nodes are closed with the node: close())."""
        if self._standby is not None:
            self._drop_standby()


def close(receivers) -> None:
    """Destroy the reception nodes and shut their contexts down (at the end of a run)."""
    for ctx, node, executor in receivers:
        executor.shutdown(timeout_sec=0.1)
        node.destroy_node()
        ctx.try_shutdown()
    receivers.clear()


def spin(executors, timeout_s: float) -> None:
    """One turn over the node's executor and its reception executors: the newest (where the
    data arrive) may wait ``timeout_s``, the others only run what is ready."""
    last = len(executors) - 1
    for i, ex in enumerate(executors):
        ex.spin_once(timeout_sec=timeout_s if i == last else 0.0)
