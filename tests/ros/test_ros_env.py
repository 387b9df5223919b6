"""Environment guard (rosenv) and entry-point behaviour: no ROS node is started here
except in the RMW test, which exits before rclpy is imported."""

import os
import subprocess
import sys

import pytest
import ros_helpers as H

from rollnoise_ros import rosenv


def test_discovery_defaults_to_localhost():
    env = {}
    assert rosenv.default_discovery(env) is True
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": ""}
    rosenv.default_discovery(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


@pytest.mark.parametrize("value", ["SUBNET", "OFF", "SYSTEM_DEFAULT", "LOCALHOST"])
def test_user_choice_of_discovery_is_kept(value):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": value}
    assert rosenv.default_discovery(env) is False
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == value


def test_deprecated_localhost_only_is_respected():
    env = {"ROS_LOCALHOST_ONLY": "1"}
    assert rosenv.default_discovery(env) is False
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in env


@pytest.mark.parametrize(
    "rmw,wheel,bad",
    [
        (None, True, False),
        ("rmw_fastrtps_cpp", True, False),
        ("rmw_cyclonedds_cpp", True, True),
        ("rmw_zenoh_cpp", True, True),
        ("rmw_cyclonedds_cpp", False, False),  # a real ROS install dispatches to any RMW
    ],
)
def test_rmw_check(rmw, wheel, bad):
    env = {} if rmw is None else {"RMW_IMPLEMENTATION": rmw}
    err = rosenv.check_rmw(env, wheel_install=wheel)
    assert (err is not None) == bad
    if bad:
        assert rmw in err and "rmw_fastrtps_cpp" in err


def test_ament_prefix_appended_once(tmp_path):
    (tmp_path / "share" / "ament_index" / "resource_index").mkdir(parents=True)
    env = {"AMENT_PREFIX_PATH": "/opt/ros/jazzy"}
    assert rosenv.ament_prefix(env, str(tmp_path)) is True
    assert env["AMENT_PREFIX_PATH"] == f"/opt/ros/jazzy{os.pathsep}{tmp_path}"
    assert rosenv.ament_prefix(env, str(tmp_path)) is False
    env = {}
    assert rosenv.ament_prefix(env, str(tmp_path / "nothing")) is False and env == {}


@pytest.mark.parametrize(
    "exe", ["record", "replay", "simulator", "spectra", "rollnoise simulator", "rollnoise up"]
)
def test_wrong_rmw_gives_one_line_and_exit_2(exe, tmp_path):
    env = dict(os.environ, RMW_IMPLEMENTATION="rmw_cyclonedds_cpp")
    if exe == "rollnoise up":
        args, prog = [H.bindir() / "rollnoise", "up", "--out", tmp_path / "x"], "rollnoise"
    elif exe.startswith("rollnoise "):
        args, prog = [H.bindir() / "rollnoise", exe.split()[1]], exe.split()[1]
    else:
        args, prog = [H.ros2run_resolve("rollnoise_ros", exe)], exe
    r = subprocess.run(
        args + ["--ros-args", "-p", f"output:={tmp_path / 'x'}"] if exe != "rollnoise up" else args,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(
        f"{prog}: error: RMW_IMPLEMENTATION='rmw_cyclonedds_cpp' is not "
        "available: the ROS 2 PyPI wheels only provide 'rmw_fastrtps_cpp'"
    )
    assert not (tmp_path / "x").exists()


def test_fastdds_profile_default_and_user_choice(tmp_path):
    env = {}
    assert rosenv.fastdds_profile(env, cwd=str(tmp_path)) is True
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(rosenv.PROFILE_FILE)
    assert "<heartbeatPeriod>" in rosenv.PROFILE_FILE.read_text()
    for var in rosenv.PROFILE_VARS:
        env = {var: "/mine.xml"}
        assert rosenv.fastdds_profile(env, cwd=str(tmp_path)) is False and env == {var: "/mine.xml"}
    (tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").write_text("<profiles/>")
    env = {}
    assert rosenv.fastdds_profile(env, cwd=str(tmp_path)) is False and env == {}


def test_discovery_description():
    d = rosenv.discovery_description(
        {
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "_ROLLNOISE_DISCOVERY_DEFAULTED": "1",
            "ROS_DOMAIN_ID": "7",
        }
    )
    assert d.startswith("ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (rollnoise default;")
    assert d.endswith("ROS_DOMAIN_ID=7")
    d = rosenv.discovery_description(
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": "10.0.0.2"}
    )
    assert d == ("ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, ROS_STATIC_PEERS=10.0.0.2, ROS_DOMAIN_ID=0 (default)")


def test_guard_sets_localhost_before_rclpy_import():
    """Importing a node module without the variable set leaves it at LOCALHOST (no node started)."""
    env = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    code = (
        "import os, sys; import rollnoise_ros.nodes.record; "
        "print(os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'), 'rclpy' in sys.modules)"
    )
    r = subprocess.run(
        [sys.executable, "-P", "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["LOCALHOST", "True"]


def test_parallel_workers_of_one_run_get_distinct_domains(monkeypatch):
    """pytest-xdist workers gw0..gw7 of one run draw eight different private domains, none of
    them a common default; this worker's environment holds its own."""
    assert os.environ["ROS_DOMAIN_ID"] == str(H._domain_id())
    monkeypatch.delenv("ROLLNOISE_TEST_DOMAIN_ID", raising=False)
    monkeypatch.setenv("PYTEST_XDIST_TESTRUNUID", "5f3a9c0e11d24b7e")
    ids = []
    for k in range(8):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", f"gw{k}")
        ids.append(H._domain_id())
    assert len(set(ids)) == 8 and all(1 <= d <= 101 and d not in H._COMMON_DOMAIN_IDS for d in ids)
    monkeypatch.setenv("ROLLNOISE_TEST_DOMAIN_ID", "60")
    assert H._domain_id() == 67  # forced, plus the worker number (gw7)
