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
  ``ament_index_python`` (message definition look-up, ``ros2 run``) needs.

It never sets ``ROS_DOMAIN_ID`` or ``ROS_LOG_DIR``.
"""

from __future__ import annotations

import importlib.util
import os
import sys

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DEFAULT_DISCOVERY = "LOCALHOST"
WHEEL_RMW = "rmw_fastrtps_cpp"

__all__ = ["prepare", "check_rmw", "default_discovery", "ament_prefix", "is_wheel_install"]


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


def prepare(prog: str = "rollnoise", *, ament: bool = True) -> None:
    """Run the guard; exits with code 2 (one line on stderr) on an unusable RMW.

    Safe to call more than once. Has to run before ``import rclpy`` for the
    RMW check to be useful.
    """
    err = check_rmw()
    if err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        raise SystemExit(2)
    default_discovery()
    if ament:
        ament_prefix()
