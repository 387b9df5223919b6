"""Environment guard for every rollnoise ROS entry point.

Call :func:`prepare` **before** ``import rclpy`` (every node module does it at
its top). It

* keeps DDS discovery on this machine unless the user opted in to more:
  if ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is unset or empty (and the deprecated
  ``ROS_LOCALHOST_ONLY`` is not ``1``), it is set to ``LOCALHOST``. To discover
  peers on the LAN, set ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` yourself
  (optionally with ``ROS_STATIC_PEERS``), see docs/ROS.md;
* refuses an ``RMW_IMPLEMENTATION`` that cannot work with the PyPI wheels
  (they link Fast DDS directly; any other value makes ``import rclpy`` exit with
  code 102): one error line on stderr and exit code 2. On a real ROS install
  (no wheel bootstrapper) any RMW is accepted;
* optionally makes the ament index of this interpreter's prefix visible
  (``AMENT_PREFIX_PATH``), which the PyPI wheels do not set but which
  ``ament_index_python`` (message definition look-up, ``ros2 run``) needs;
* points Fast DDS at ``fastdds_profile.xml`` (1 ms writer heartbeat, so
  acknowledgements arrive within milliseconds; see that file) unless
  ``FASTRTPS_DEFAULT_PROFILES_FILE`` / ``FASTDDS_DEFAULT_PROFILES_FILE`` is set
  or a ``DEFAULT_FASTRTPS_PROFILES.xml`` in the working directory would be used.

It never sets ``ROS_DOMAIN_ID`` or ``ROS_LOG_DIR``.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import sys
from pathlib import Path

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DEFAULT_DISCOVERY = "LOCALHOST"
WHEEL_RMW = "rmw_fastrtps_cpp"
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
PROFILE_FILE = Path(__file__).with_name("fastdds_profile.xml")

__all__ = [
    "prepare",
    "check_rmw",
    "default_discovery",
    "ament_prefix",
    "is_wheel_install",
    "fastdds_profile",
    "discovery_description",
    "ros_missing",
    "start_node",
]


def is_wheel_install() -> bool:
    """True when ROS comes from the PyPI wheels (the bootstrapper is importable)."""
    if os.environ.get("_ROS_WHEELS_BOOTSTRAP_COMPLETE"):
        return True
    try:
        return importlib.util.find_spec("ros_wheels_bootstrapper") is not None
    except (ImportError, ValueError):
        return False


def check_rmw(environ=os.environ, wheel_install: bool | None = None) -> str | None:
    """Return an error text if RMW_IMPLEMENTATION cannot work here, else None."""
    rmw = environ.get("RMW_IMPLEMENTATION", "")
    if not rmw or rmw == WHEEL_RMW:
        return None
    if wheel_install is None:
        wheel_install = is_wheel_install()
    if not wheel_install:
        return None
    return (
        f"RMW_IMPLEMENTATION={rmw!r} is not available: the ROS 2 PyPI wheels only "
        f"provide {WHEEL_RMW!r}; unset RMW_IMPLEMENTATION or set it to {WHEEL_RMW}"
    )


def default_discovery(environ=os.environ) -> bool:
    """Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless the user chose. Returns True if set."""
    if environ.get(DISCOVERY_VAR, "").strip():
        return False
    if environ.get("ROS_LOCALHOST_ONLY", "").strip() == "1":
        # Deprecated variable, but already localhost-only; setting the range as
        # well only makes rmw print two warnings.
        return False
    environ[DISCOVERY_VAR] = DEFAULT_DISCOVERY
    return True


def ament_prefix(environ=os.environ, prefix: str | None = None) -> bool:
    """Append this interpreter's prefix to AMENT_PREFIX_PATH if it holds an ament index.

    Existing entries keep precedence (a sourced ROS install stays first).
    Returns True if the variable was changed.
    """
    prefix = prefix or sys.prefix
    if not os.path.isdir(os.path.join(prefix, "share", "ament_index", "resource_index")):
        return False
    current = [p for p in environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if any(os.path.realpath(p) == os.path.realpath(prefix) for p in current):
        return False
    environ["AMENT_PREFIX_PATH"] = os.pathsep.join(current + [prefix])
    return True


def fastdds_profile(environ=os.environ, cwd: str | None = None) -> bool:
    """Use the rollnoise Fast DDS profile unless the user has one. Returns True if set."""
    if any(environ.get(v, "").strip() for v in PROFILE_VARS):
        return False
    if os.path.exists(os.path.join(cwd or os.getcwd(), "DEFAULT_FASTRTPS_PROFILES.xml")):
        return False
    if not PROFILE_FILE.is_file():
        return False
    environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(PROFILE_FILE)
    return True


def discovery_description(environ=os.environ) -> str:
    """One line: which discovery range and domain the ROS nodes use."""
    rng = environ.get(DISCOVERY_VAR, "").strip()
    if not rng and environ.get("ROS_LOCALHOST_ONLY", "").strip() == "1":
        rng = "LOCALHOST (ROS_LOCALHOST_ONLY=1)"
    text = f"{DISCOVERY_VAR}={rng or 'unset (SUBNET: multicast on the LAN)'}"
    if rng == DEFAULT_DISCOVERY and environ.get("_ROLLNOISE_DISCOVERY_DEFAULTED") == "1":
        text += " (rollnoise default; set the variable to SUBNET to open discovery to the LAN)"
    peers = environ.get("ROS_STATIC_PEERS", "").strip()
    if peers:
        text += f", ROS_STATIC_PEERS={peers}"
    return text + f", ROS_DOMAIN_ID={environ.get('ROS_DOMAIN_ID', '').strip() or '0 (default)'}"


def _stopped_while_starting(signum, frame):
    raise SystemExit(0)


def start_node(prog: str) -> None:
    """:func:`prepare` for a node program, and until the node installs its own handlers
    (:func:`rollnoise_ros.nodes.base.run`), SIGINT and SIGTERM end it at once with exit code
    0, like a later Ctrl-C, instead of a KeyboardInterrupt traceback out of the imports (which
    take seconds on a loaded machine)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stopped_while_starting)
    prepare(prog)


def prepare(prog: str = "rollnoise", *, ament: bool = True) -> None:
    """Run the guard; exits with code 2 (one line on stderr) on an unusable RMW.

    Safe to call more than once. Has to run before ``import rclpy`` for the
    RMW check to be useful.
    """
    err = check_rmw()
    if err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        raise SystemExit(2)
    if default_discovery():
        # children (rollnoise up) inherit both; the marker lets the summary say who chose
        os.environ["_ROLLNOISE_DISCOVERY_DEFAULTED"] = "1"
    fastdds_profile()
    if ament:
        ament_prefix()


def ros_missing(exc: BaseException) -> str:
    """The one-line reason a ROS command cannot run here."""
    return (
        f"ROS 2 is not available ({exc}); install the ROS part with `make setup` "
        "(or pip install '.[ros]' plus the rollnoise_interfaces build, docs/ROS.md)"
    )
