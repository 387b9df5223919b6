"""The rollnoise node base class, and the entry point that runs one node.

A node is a :class:`RollnoiseNode` subclass: its class attributes say what it is, its
hooks what it does. Nothing is probed with ``hasattr``: every hook is declared here, with
its default.

========================  ===================================================================
``PROG``                  program name in messages (``simulator``); also the diagnostics prefix
``NODE_NAME``             default node name; the namespace is ``topics.DEFAULT_NAMESPACE``
``PARAMS``                :class:`rollnoise_ros.params.Param` specs, declared into ``self.p``
``setup()``               build publishers, subscriptions, timers and threads (required)
``finish()``              after spinning: stop, write outputs, say what was done (required)
``diagnostics()``         the node's :class:`Status` entries, published at 1 Hz (required)
``request_stop()``        SIGINT/SIGTERM arrived (default: nothing)
``make_executor()``       the executor to spin with (default: a SingleThreadedExecutor)
``received``              messages taken so far, or None (default): an int makes :func:`run`
                          *drain* after the stop request
========================  ===================================================================

The node sets ``done`` when it has finished on its own and ``exit_code`` for the process.
:meth:`RollnoiseNode.say` prints its result lines (to stderr when ``summary_json`` is ``-``,
so stdout carries only the JSON) and :meth:`RollnoiseNode.write_summary` writes
``summary_json`` (``-``: stdout).

:func:`run` (every node's ``main``):

* runs the environment guard (:mod:`rollnoise_ros.rosenv`) before importing rclpy;
* ``-h``/``--help`` prints the node's parameters (name, default, range, description);
* other non-ROS arguments are rejected (nodes take ROS parameters: ``--ros-args -p name:=value``);
* bad parameters or unusable input (:class:`UsageError`, ParamError, any BagError) give one line
  ``<prog>: error: ...`` on stderr and exit code 2, no traceback; so do malformed ``--ros-args``
  (``-p name`` without ``:=value``, a missing ``--params-file``, ``-r foo``, ...;
  :func:`parse_ros_args` turns rcl's parse error, and what rcl logged while parsing, into one
  line) and values rclpy itself refuses (``-p use_sim_time:=maybe``);
* spins until the node is ``done`` or SIGINT/SIGTERM arrives, then drains (nodes whose
  ``received`` is an int: keeps spinning while messages that already reached the process are
  still being taken, up to ``DRAIN_LIMIT_S``; a consumer that stops after its publisher
  finished so loses nothing), calls ``finish()`` with further SIGINT/SIGTERM ignored (a second
  Ctrl-C cannot corrupt the output) and returns ``exit_code``.

rclpy's own signal handlers are not installed (they would shut the context down at the first
SIGINT, before the drain). SIGUSR1 writes the Python stack of every thread to stderr
(``faulthandler``): a launcher asks for it before it kills a node that did not stop, so that its
report says where the node was; a fatal signal (a crash in native code) writes them too.
Import this module only after :func:`rollnoise_ros.rosenv.prepare`.
"""

from __future__ import annotations

import faulthandler
import importlib
import os
import re
import signal
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from rollnoise_core import fileio
from rollnoise_ros import reception
from rollnoise_ros import topics as T
from rollnoise_ros.params import Param, ParamError, check_value, format_params
from rollnoise_ros.report import write_json

DRAIN_IDLE_S = 0.15  # drain ends after this long without a new message
DRAIN_LIMIT_S = 3.0  # ... or after this long in total
DIAGNOSTICS_PERIOD_S = 1.0
_LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


class UsageError(ValueError):
    """Bad user input detected by a node (one-line text)."""


class Status(NamedTuple):
    """One diagnostics entry, published as ``DiagnosticStatus`` named ``"<PROG>: <task>"``."""

    task: str  #: e.g. ``pacing`` (simulator), ``bag`` (record)
    level: str  #: ``ok``, ``warn`` or ``error``
    message: str
    values: dict[str, Any]


class RollnoiseNode(Node):
    """Base of the rollnoise nodes (module docstring): declares ``PARAMS`` into ``self.p``,
    checks ``summary_json``, publishes :meth:`diagnostics` and calls :meth:`setup`; destroys
    itself if any of it fails (the error propagates).

    ``node_kwargs`` (e.g. ``parameter_overrides``, ``context``, ``namespace``) let a launcher
    run several nodes in one process.
    """

    PROG = "rollnoise"
    NODE_NAME = "rollnoise_node"
    PARAMS: Sequence[Param] = ()
    received: int | None = None

    def __init__(self, node_name: str | None = None, **node_kwargs):
        node_kwargs.setdefault("namespace", T.DEFAULT_NAMESPACE)
        super().__init__(node_name or self.NODE_NAME, **node_kwargs)
        self.done = False
        self.exit_code = 0
        self.receivers: list = []  # (context, node, executor) of new participants (reception.py)
        self.closers: list = []  # called at the end of the run, before the node is destroyed
        try:
            self.p = declare(self, self.PARAMS)
            if self.p.get("summary_json", "") not in ("", "-"):
                self.check_output("summary_json", self.p["summary_json"])
            # the node's own, and one per new reception participant (reception.py)
            self.diag_pubs = [
                self.create_publisher(DiagnosticArray, T.DIAGNOSTICS_TOPIC, T.qos("diagnostics"))
            ]
            self.setup()
            self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        except Exception:
            self.destroy_node()
            raise

    # ------------------------------------------------------------------ hooks
    def setup(self) -> None:
        """Build the node from ``self.p`` (raise UsageError for unusable input)."""
        raise NotImplementedError

    def finish(self) -> None:
        """Stop, write the outputs and say what was done (runs once, after spinning)."""
        raise NotImplementedError

    def diagnostics(self) -> list[Status]:
        """The node's state for ``/diagnostics`` (called at 1 Hz)."""
        raise NotImplementedError

    def request_stop(self) -> None:
        """SIGINT/SIGTERM arrived (called from the signal handler: take no lock here, since the
        handler may have interrupted the lock's holder)."""

    def make_executor(self):
        """The executor to spin with; None = a SingleThreadedExecutor."""
        return None

    # ------------------------------------------------------------------ helpers
    def check_output(self, param: str, path, directory: bool = False) -> None:
        """An output path can be written (UsageError naming the parameter otherwise)."""
        try:
            fileio.check_output(f"parameter '{param}'", path, directory=directory)
        except ValueError as exc:
            raise UsageError(str(exc)) from None

    def say(self, text: str, error: bool = False) -> None:
        """A result line (``<PROG>: ...``): stdout, or stderr for errors and when stdout
        carries the JSON summary."""
        to_stderr = error or self.p.get("summary_json") == "-"
        prefix = f"{self.PROG}: error: " if error else f"{self.PROG}: "
        print(prefix + text, file=sys.stderr if to_stderr else sys.stdout, flush=True)

    def write_summary(self, doc: dict) -> None:
        """Write ``summary_json`` (``-``: stdout; empty: nothing); exit code 1 if it fails."""
        path = self.p.get("summary_json", "")
        if path:
            try:
                write_json(path, doc)
            except OSError as exc:
                self.say(f"cannot write summary_json {path!r}: {exc.strerror}", error=True)
                self.exit_code = 1

    def publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for s in self.diagnostics():
            st = DiagnosticStatus(name=f"{self.PROG}: {s.task}", message=s.message)
            st.level = _LEVELS[s.level]
            st.hardware_id = self.get_fully_qualified_name()
            st.values = [KeyValue(key=k, value=_diag_value(v)) for k, v in s.values.items()]
            arr.status.append(st)
        for pub in self.diag_pubs:
            pub.publish(arr)


def _diag_value(v) -> str:
    if v is None:
        return ""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def declare(node: Node, specs: Sequence[Param]) -> dict[str, Any]:
    """Declare all parameters on ``node`` and return their validated values.

    Raises ParamError for the first bad command-line value, or an override of a parameter
    the node does not have (a misspelt or renamed one would otherwise be ignored).
    """
    overrides = getattr(node, "_parameter_overrides", None)
    if overrides is None:
        overrides = {}
    known = {p.name for p in specs} | {"use_sim_time"}
    for name in overrides:
        if name not in known and not name.startswith("qos_overrides."):
            raise ParamError(
                f"parameter '{name}' is not a parameter of this node; accepted: " + ", ".join(sorted(known))
            )
    values: dict[str, Any] = {}
    for p in specs:
        ov = overrides.get(p.name)
        if ov is not None and ov.type_ != Parameter.Type.NOT_SET:
            raw = ov.value
        elif ov is not None:
            # `-p topics:=[]` arrives as NOT_SET: an empty array without element type.
            raw = [] if p.type is list else p.default
        else:
            raw = p.default
        if p.type is list and isinstance(raw, (list, tuple)) and len(raw) == 0:
            raw = []
        value = check_value(p, raw)
        if p.type is list and not value:
            # rclpy infers BYTE_ARRAY from an empty list; declare the type only
            # (the parameter then reads as "not set", which means empty).
            overrides.pop(p.name, None)
            default = Parameter.Type.STRING_ARRAY
        else:
            default = value
            if ov is not None:
                # Make the override match the declared type (e.g. int -> double),
                # so rclpy's own type check passes.
                overrides[p.name] = Parameter(p.name, _ptype_of(p), value)
        try:
            node.declare_parameter(p.name, default, p.descriptor())
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise ParamError(f"parameter '{p.name}': {exc}") from None
        values[p.name] = value
    return values


def _ptype_of(p: Param) -> Parameter.Type:
    return {
        bool: Parameter.Type.BOOL,
        int: Parameter.Type.INTEGER,
        float: Parameter.Type.DOUBLE,
        str: Parameter.Type.STRING,
        list: Parameter.Type.STRING_ARRAY,
    }[p.type]


# What each --ros-args flag expects, for the one-line error of a malformed one.
_ROS_ARG_FORMS = {
    "parameter override rule": "-p NAME:=VALUE",
    "remap rule": "-r FROM:=TO with valid names",
    "log level": "--log-level LEVEL or NAME:=LEVEL, LEVEL one of debug, info, warn, error, fatal",
}
_REMAP_FORMS = {
    "__ns:=": "-r __ns:=/NAMESPACE (absolute, e.g. /train1)",
    "__node:=": "-r __node:=NAME (letters, digits and _, not starting with a digit)",
}
_TRAILING_FLAGS = {"log level": "--log-level"}
_RCL_LOCATION = re.compile(r",? at /\S+:\d+")
_RCL_LOG_PREFIX = re.compile(r"^\[(?:WARN|ERROR|INFO)\] \[[0-9.]+\] \[[^\]]*\]: ")
_RCL_RULE = re.compile(
    r"Couldn't parse (parameter override rule|remap rule|log level|params file): '(.*?)'(?:\.(?: |$)|$)(.*)"
)


def ros_args_error(text: str, log: str = "") -> str:
    """One line naming what is wrong in ``--ros-args``, from rcl's parse error ``text``
    (source locations and lexer details removed) and what rcl logged while parsing."""
    text = " ".join(_RCL_LOCATION.sub("", str(text)).split())
    text = text.removeprefix("Failed to parse ROS arguments: ")
    notes = [_RCL_LOG_PREFIX.sub("", x).strip() for x in log.splitlines() if x.strip()]
    m = re.match(r"Couldn't parse trailing (.+?) flag(?:: '[^']*')?\. (.*)", text)
    if m:
        flag = _TRAILING_FLAGS.get(m.group(1), m.group(1))
        return f"invalid ROS arguments: {flag} at the end without a value ({m.group(2).rstrip('.')})"
    m = _RCL_RULE.match(text)
    if m:
        kind, rule, detail = m.group(1), m.group(2), m.group(3).strip()
        detail = detail.removeprefix("Error:").strip().rstrip(".")
        if kind == "params file" and rule.startswith("--params-file "):
            path = rule[len("--params-file ") :]
            if not os.path.isfile(path):
                return f"invalid ROS arguments: --params-file {path!r}: no such file"
            if not os.access(path, os.R_OK):
                return f"invalid ROS arguments: --params-file {path!r}: not readable"
            return f"invalid ROS arguments: --params-file {path!r} is not a valid parameter file ({detail})"
        useless = not detail or "lexeme" in detail or detail == "error not set"
        reasons = notes + ([] if useless else [detail])
        why = f": {'; '.join(reasons)}" if reasons else ""
        form = _ROS_ARG_FORMS.get(kind, kind)
        if kind == "remap rule":
            form = next((f for k, f in _REMAP_FORMS.items() if k in rule), form)
        return f"invalid ROS arguments: cannot parse {kind} {rule!r}{why}; expected {form}"
    return f"invalid ROS arguments: {text}"


def parse_ros_args(args: list[str]) -> list[str]:
    """The non-ROS arguments of ``args`` (``args[0]`` is the program); raises UsageError with
    one line for malformed ``--ros-args`` (what rcl logs while parsing is folded into it)."""
    from rclpy.utilities import remove_ros_args

    try:
        from rclpy._rclpy_pybind11 import RCLInvalidROSArgsError, UnknownROSArgsError
    except ImportError:  # pragma: no cover - other rclpy builds
        RCLInvalidROSArgsError = UnknownROSArgsError = RuntimeError  # noqa: N806
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(captured.fileno(), 2)
        try:
            return remove_ros_args(args=args)[1:]  # rclpy.init parses (and logs) again
        except UnknownROSArgsError as exc:
            unknown = exc.args[0] if exc.args else exc
            raise UsageError(
                f"invalid ROS arguments: unknown ROS argument(s) {unknown}; "
                "accepted: -p NAME:=VALUE, -r FROM:=TO, --params-file FILE, --log-level LEVEL, ..."
            ) from None
        except RCLInvalidROSArgsError as exc:
            os.dup2(saved, 2)
            captured.seek(0)
            raise UsageError(ros_args_error(str(exc), captured.read().decode(errors="replace"))) from None
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def drain(executors, node, idle_s: float = DRAIN_IDLE_S, limit_s: float = DRAIN_LIMIT_S) -> int:
    """Spin until ``node.received`` stops growing for ``idle_s`` (at most ``limit_s``, or
    until the node sets ``done``: a node that sees a message received after the stop
    request knows it has taken everything that arrived before).

    Returns the number of messages taken while draining.
    """
    start = node.received
    t_end = time.monotonic() + limit_s
    last_change = time.monotonic()
    last = node.received
    while time.monotonic() < t_end and not node.done:
        reception.spin(executors, 0.02)
        now = time.monotonic()
        if node.received != last:
            last, last_change = node.received, now
        elif now - last_change >= idle_s:
            break
    return node.received - start


def import_message_class(type_name: str):
    """``pkg/msg/Type`` -> the Python message class (raises ImportError/AttributeError)."""
    parts = type_name.split("/")
    if len(parts) != 3:
        raise ImportError(f"not a message type name: {type_name}")
    pkg, kind, name = parts
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def exit_with_parent() -> None:
    """Launched by ``rollnoise up`` (``ROLLNOISE_PARENT_PID``): get SIGTERM when the launcher
    dies (Linux ``PR_SET_PDEATHSIG``), so a node never outlives it; SIGTERM stops a node like
    Ctrl-C (the recorder closes its bag). If the launcher is already gone, stop at once."""
    parent = os.environ.get("ROLLNOISE_PARENT_PID", "")
    if not parent.isdigit():
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != int(parent):
        os.kill(os.getpid(), signal.SIGTERM)


def run(node_class: type[RollnoiseNode], argv=None) -> int:
    """Run one node as a program (module docstring); returns the exit code."""
    import rclpy
    from rclpy.exceptions import NameValidationException, ParameterException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from rollnoise_ros.bag import BagError

    prog = node_class.PROG
    args = list(sys.argv if argv is None else argv)
    try:
        user_args = parse_ros_args(args)
    except UsageError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if any(a in ("-h", "--help") for a in user_args):
        print(format_params(prog, node_class.PARAMS))
        return 0
    if user_args:
        print(
            f"{prog}: error: unexpected argument {user_args[0]!r}; "
            f"nodes take ROS parameters: {prog} --ros-args -p NAME:=VALUE (see --help)",
            file=sys.stderr,
        )
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # malformed --ros-args
        print(f"{prog}: error: {ros_args_error(str(exc))}", file=sys.stderr)
        return 2
    stop = []
    node = executor = None

    def on_signal(signum, frame):
        stop.append(signum)
        if node is not None:
            node.request_stop()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # the stacks, for a launcher's report
    faulthandler.enable(all_threads=True)  # and where a crash (SIGSEGV, SIGABRT, ...) happened
    exit_with_parent()  # after the handlers: the launcher's death stops the node like Ctrl-C
    try:
        try:
            node = node_class()
        except (ParamError, BagError, UsageError) as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return 2
        except (ParameterException, NameValidationException) as exc:
            # rclpy's own checks of --ros-args values: -p use_sim_time:=maybe, bad remapped names
            print(f"{prog}: error: invalid ROS arguments: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
        if stop:  # signalled while the node was being set up
            on_signal(stop[0], None)
        executor = node.make_executor() or SingleThreadedExecutor()
        executor.add_node(node)

        def executors():
            return [executor, *(r[2] for r in node.receivers)]

        try:
            while rclpy.ok() and not node.done and not stop:
                reception.spin(executors(), 0.1)
            if stop and rclpy.ok() and node.received is not None:
                drain(executors(), node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except (BagError, UsageError) as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            node.exit_code = 2
        for s in old:
            signal.signal(s, signal.SIG_IGN)
        node.finish()
        return int(node.exit_code)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if node is not None:
            for close in node.closers:
                close()
            reception.close(node.receivers)
            if executor is not None:
                # before the node, as reception.close does: the executor's suspended wait (after
                # a spin_once that left ready callbacks) holds the node's entities in use, and
                # destroying the node under it crashed the recorder (SIGSEGV) now and then
                executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
        rclpy.try_shutdown()
