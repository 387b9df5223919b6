"""The fuzz's ROS targets (benchmarks/fuzz.py): ``node`` (every node at start-up with drawn
``--ros-args``) and ``runtime`` (SetParameters on one running simulator)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
from fuzz_cases import (
    HERE,
    INF,
    NAN,
    SAMPLE_BAG,
    CaseTimeout,
    Fuzz,
    Outcome,
    captured_fds,
    judge_cli,
    pick,
    time_limit,
)

# ------------------------------------------------------------------------------ node start-up
NODE_PARAMS = {
    "simulator": {
        "case": (["'stiff-300'", "soft-200"], ["stiff-30x", "''", "42", "true"]),
        "speed_kmh": (["0.0", "540.0", "200"], ["-5.0", "540.5", "nan", "inf", "'fast'", "[1.0]"]),
        "pad_stiffness_npm": (["0.0", "1e9"], ["-1.0", "1e12", "1e6", "x"]),
        "roughness_offset_db": (["-60.0", "40.0"], ["-61.0", "99.0", "nan"]),
        "seed": (["0", "9223372036854775807"], ["-1", "1.5", "'a'"]),
        "fs_hz": (["25600.0", "12500"], ["8000.0", "3999.0", "409601.0", "nan"]),
        "chunk_size": (["16", "65536"], ["0", "15", "65537", "1.0"]),
        "pacing": (["max"], ["warp", "''", "1"]),
        "rate_factor": (["0.01", "1000.0"], ["0.0", "1000.1", "-1.0"]),
        "late_after_s": (["0.0", "60.0"], ["-0.1", "61.0"]),
        "ack_every": (["1", "49"], ["0", "50", "-1"]),
        "ack_timeout": (["0.01"], ["0.0", "601.0"]),
        "wait_for_subscribers": (["0"], ["-1", "1001"]),
        "summary_json": ([], ["/proc/fuzz.json", "'/'"]),
    },
    "spectra": {
        "nperseg": (["16", "4096"], ["15", "4194305", "0", "x"]),
        "overlap": (["0.0", "0.95"], ["-0.1", "0.96", "1.0", "nan"]),
        "averaging": (["block", "exponential"], ["median", "''"]),
        "tau_segments": (["1.0"], ["0.5", "0.0", "inf"]),
        "f_min": (["1.0", "50.0"], ["0.5", "1e6", "-1.0"]),
        "f_max": (["5000.0", "100000.0"], ["0.5", "100001.0", "20.0"]),
        "fd_model": (["paper", "extended"], ["twins", "''"]),
        "publish_period": (["0.02", "0.5"], ["0.01", "0.51", "1.0"]),
        "topics": (["['/rollnoise/wheelset_0/rail_acceleration']"], ["[]", "[1,2]", "x"]),
        "queue_depth": (["1"], ["0", "100001"]),
        "summary_json": ([], ["/proc/fuzz.json"]),
    },
    "record": {
        "chunk_size": (["4096"], ["10", "4095", "67108865", "x"]),
        "flush_period": (["0.05", "60.0"], ["0.0", "0.04", "61.0"]),
        "discover_period": (["0.05"], ["0.0", "61.0"]),
        "history": (["keep_last", "keep_all"], ["keep_none", "''"]),
        "queue_depth": (["1", "100000"], ["0", "100001"]),
        "duration": (["0.5"], ["-1.0", "1e8"]),
        "max_messages": (["0"], ["-1"]),
        "executor": (["single", "events"], ["multi", "''"]),
        "output": ([], ["/proc/fuzzbag", f"'{__file__}'"]),
        "summary_json": ([], ["/proc/fuzz.json"]),
    },
    "replay": {
        "bag": ([f"'{SAMPLE_BAG}'"], ["/nonexistent", f"'{__file__}'", "''", "/proc"]),
        "rate": (["100.0", "1000.0"], ["0.0", "-1.0", "1000.1", "fast"]),
        "loop": (["false"], ["maybe", "2"]),
        "start_delay": (["0.0"], ["-1.0", "3601.0"]),
        "queue_depth": (["1", "100000"], ["0", "100001"]),
        "topics": (["['/rollnoise/wheelset_0/rail_acceleration']"], ["['/nope']", "[1]"]),
        "wait_for_subscribers": (["0"], ["-2"]),
    },
}
# what a node needs to end on its own when every value is acceptable
NODE_RUN = {
    "simulator": ["duration_s:=0.2", "pacing:=max"],
    "record": ["duration:=0.5"],
    "replay": [f"bag:={SAMPLE_BAG}", "rate:=100.0"],
    "spectra": [],  # stopped with SIGINT
}


def node_case(fz: Fuzz, index: int, env: dict) -> Outcome:
    rng = fz.rng(index)
    node = pick(rng, list(NODE_PARAMS))
    table = NODE_PARAMS[node]
    n_bad = int(rng.choice([0, 1, 1, 1, 2, 3]))
    names = [n for n in table if table[n][1]]
    bad_names = set(rng.choice(names, size=min(n_bad, len(names)), replace=False)) if n_bad else set()
    params = []
    for name, (ok, bad) in table.items():
        if name in bad_names:
            params.append(f"{name}:={pick(rng, bad)}")
        elif ok and rng.random() < 0.3:
            params.append(f"{name}:={pick(rng, ok)}")
    if node == "record" and not any(p.startswith("output:=") for p in params):
        params.append(f"output:={fz.work / f'rec_{index}'}")
    if node == "replay" and not any(p.startswith("bag:=") for p in params):
        params.append(f"bag:={SAMPLE_BAG}")
    if node == "simulator" and not bad_names:
        params = [p for p in params if not p.startswith(("pacing:=", "rate_factor:="))]
    args = [node, "--ros-args"]
    run = NODE_RUN[node] if not bad_names else []
    for p in params + [r for r in run if not any(p.startswith(r.split(":=")[0] + ":=") for p in params)]:
        args += ["-p", p]
    case = " ".join(args)
    if bad_names:  # refused at start-up: the entry point in this process
        import importlib

        module = importlib.import_module(f"rollnoise_ros.nodes.{node}")
        try:
            with time_limit(120), captured_fds() as cap:
                rc = module.main(args)
            err = cap["stderr"]
        except CaseTimeout:
            rc, err = None, ""
        except Exception as exc:
            return Outcome("node", index, case, "traceback", f"{type(exc).__name__}: {exc}"[:300])
        # a set whose "bad" values all turned out acceptable ran and ended (duration): judge it
        kind, detail = judge_cli(rc, err, node)
        return Outcome("node", index, case, kind, detail)
    # every value acceptable: a real process that runs briefly
    p = subprocess.Popen(
        [sys.executable, "-P", "-m", f"rollnoise_ros.nodes.{node}", *args[1:]],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        if node == "spectra":
            time.sleep(2.0)
            p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=240)
        rc = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        rc, err = None, ""
    kind, detail = judge_cli(rc, err, node)
    if kind == "accepted" and " error: " in err:
        kind, detail = "exit-code", err.strip()[:300]
    return Outcome("node", index, case, kind, detail)


# ------------------------------------------------------------------------------ runtime
RUNTIME = {
    "speed_kmh": ([250.0, 540.0, 1.0, 0.0, 300], [-5.0, 540.01, NAN, INF, "fast", True, [1.0]]),
    "pad_stiffness_npm": ([0.0, 1e9, 2e9], [-1.0, 1e6, 1e12, NAN, "x"]),
    "roughness_offset_db": ([-60.0, 40.0, -10.0, 0], [-60.5, 40.5, NAN, -INF, False]),
    "case": ([], ["soft-200", "stiff-300"]),  # read-only
    "chunk_size": ([], [512, 1024]),
    "fs_hz": ([], [12800.0]),
}


RT_NODE = "fuzz_runtime_simulator"
RT_NS = "/fuzz_runtime"


def role_sub(state_path: str) -> int:
    """The runtime target's subscriber, a process of its own (the fuzz process can hold the GIL
    for seconds in a table build, and a subscriber that does not run falls behind and drops):
    wheelset 0's rail acceleration chunks and the latched scenario; its state goes to
    ``state_path`` every 0.5 s."""
    from rollnoise_core import fileio
    from rollnoise_ros import rosenv

    rosenv.prepare("fuzz_sub")
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rollnoise_interfaces.msg import Scenario as ScenarioMsg
    from rollnoise_interfaces.msg import VibrationChunk
    from rollnoise_ros import topics as T

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fuzz_runtime_sub")
    st = {"chunks": 0, "gaps": [], "nonfinite": 0, "scenario": None, "after": 0, "nonfinite_after": 0}
    last = [None]

    def on_chunk(msg):
        i = int(msg.first_sample_index)
        if last[0] is not None and i != last[0] + 1024 and len(st["gaps"]) < 10:
            st["gaps"].append([last[0], i])
        last[0] = i
        finite = bool(np.all(np.isfinite(np.frombuffer(msg.data, np.float64))))
        st["chunks"] += 1
        st["nonfinite"] += not finite
        if st["scenario"] is not None and i + 1024 > st["scenario"]["valid_from"]:
            st["after"] += 1
            st["nonfinite_after"] += not finite

    def on_scenario(m):
        st["scenario"] = {
            "speed_kmh": m.speed_mps * 3.6,
            "pad_stiffness_npm": m.pad_stiffness_npm,
            "roughness_offset_db": m.roughness_offset_db,
            "valid_from": int(m.valid_from_sample_index),
        }
        st["after"] = st["nonfinite_after"] = 0

    rail = f"{RT_NS}/wheelset_0/rail_acceleration"
    node.create_subscription(VibrationChunk, rail, on_chunk, T.qos("chunk_consumer"))
    node.create_subscription(ScenarioMsg, f"{RT_NS}/scenario", on_scenario, T.qos("scenario"))
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *a: stop.append(1))

    def save():
        fileio.write_atomic(state_path, json.dumps(st))

    next_save = 0.0
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > next_save:
            save()
            next_save = time.monotonic() + 0.5
    save()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class RuntimeTarget:
    """One simulator process and one subscriber process; SetParameters requests from here."""

    def __init__(self, fz: Fuzz, env: dict):
        import rclpy
        from rcl_interfaces.srv import SetParameters
        from rclpy.executors import SingleThreadedExecutor

        self.state_path = fz.work / "runtime_sub.json"
        self.procs = []
        self.sub = self._start(
            env, [sys.executable, str(HERE / "fuzz.py"), "--role", "sub", str(self.state_path)]
        )
        self.proc = self._start(
            env,
            [
                sys.executable,
                "-P",  # the installed code, not the checkout's (whose kernels are not compiled)
                "-m",
                "rollnoise_ros.nodes.simulator",
                "--ros-args",
                "-p",
                "case:=stiff-300",
                "-p",
                "pacing:=factor",
                "-p",
                "rate_factor:=4.0",
                # names of its own: the node target starts other simulators meanwhile
                "-r",
                f"__node:={RT_NODE}",
                "-r",
                f"__ns:={RT_NS}",
            ],
        )
        # a context of its own: the node target's entry points init and shut down the global one
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("fuzz_runtime", context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.client = self.node.create_client(SetParameters, f"{RT_NS}/{RT_NODE}/set_parameters")
        # what the stream must end up with (stiff-300: 300 km/h, pads 1e9 N/m, -10 dB)
        self.expected = {"speed_kmh": 300.0, "pad_stiffness_npm": 1e9, "roughness_offset_db": -10.0}
        deadline = time.monotonic() + 180
        while not self.client.wait_for_service(timeout_sec=0.5) or not self.state().get("chunks"):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.kill()
                raise RuntimeError("the simulator for the runtime fuzz did not start")

    def _start(self, env, args):
        p = subprocess.Popen(
            args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
        )
        self.procs.append(p)
        return p

    def state(self) -> dict:
        try:
            return json.loads(self.state_path.read_text())
        except (OSError, ValueError):
            return {}

    def request(self, params: dict):
        from rcl_interfaces.msg import Parameter as ParameterMsg
        from rcl_interfaces.msg import ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        msgs = []
        for name, value in params.items():
            v = ParameterValue()
            if isinstance(value, bool):
                v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
            elif isinstance(value, int):
                v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
            elif isinstance(value, float):
                v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
            elif isinstance(value, str):
                v.type, v.string_value = ParameterType.PARAMETER_STRING, value
            else:
                v.type, v.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(value)
            msgs.append(ParameterMsg(name=str(name), value=v))
        fut = self.client.call_async(SetParameters.Request(parameters=msgs))
        deadline = time.monotonic() + 60
        while not fut.done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
        return fut.result() if fut.done() else None

    def case(self, fz: Fuzz, index: int) -> Outcome:
        rng = fz.rng(index)
        names = list(RUNTIME)
        chosen = list(rng.choice(names, size=int(rng.choice([1, 1, 2])), replace=False))
        params = {}
        for name in chosen:
            ok, bad = RUNTIME[name]
            params[str(name)] = pick(rng, bad) if (not ok or rng.random() < 0.7) else pick(rng, ok)
        case = f"SetParameters {params}"
        if self.proc.poll() is not None:
            return Outcome(
                "runtime", index, case, "exit-code", f"the simulator exited ({self.proc.returncode})"
            )
        res = self.request(params)
        if res is None:
            return Outcome("runtime", index, case, "hang", "no SetParameters response within 60 s")
        results = res.results
        # the service sets each parameter on its own: some may be taken, others refused
        defaults = {"speed_kmh": 300.0, "pad_stiffness_npm": 1e9}
        for (name, value), r in zip(params.items(), results, strict=True):
            if r.successful and name in self.expected:
                self.expected[name] = float(value) or defaults.get(name, 0.0)
        if any(not r.successful for r in results):
            reasons = [r.reason for r in results if not r.successful]
            if all(r and "\n" not in r for r in reasons):
                return Outcome("runtime", index, case, "refused", reasons[0][:300])
            return Outcome("runtime", index, case, "not-one-line", repr(reasons)[:300])
        n = self.state().get("chunks", 0)
        time.sleep(2.0)
        st = self.state()
        if st.get("chunks", 0) <= n:
            return Outcome("runtime", index, case, "hang", "the stream stopped after the change")
        if st.get("nonfinite"):
            return Outcome("runtime", index, case, "non-finite", "non-finite samples in the stream")
        return Outcome("runtime", index, case, "accepted")

    def kill(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(10)

    def close(self) -> list[Outcome]:
        """The last accepted change is applied (the latest wins), the stream over all changes is
        gap-free and finite, the simulator exits cleanly. No process outlives this."""
        try:
            return self._close()
        finally:
            self.kill()
            self.executor.shutdown()
            self.node.destroy_node()
            self.ctx.try_shutdown()

    def _close(self) -> list[Outcome]:
        out = []
        e = self.expected

        def applied(st):
            m = st.get("scenario")
            return bool(m) and (
                math.isclose(m["speed_kmh"], e["speed_kmh"], rel_tol=1e-9)
                and math.isclose(m["pad_stiffness_npm"], e["pad_stiffness_npm"], rel_tol=1e-9)
                and math.isclose(m["roughness_offset_db"], e["roughness_offset_db"], abs_tol=1e-9)
            )

        deadline = time.monotonic() + 300
        while not applied(self.state()) and time.monotonic() < deadline and self.proc.poll() is None:
            time.sleep(0.2)
        if not applied(self.state()):
            out.append(Outcome("runtime", -1, f"the last accepted change {e}", "hang", "never applied"))
        else:
            deadline = time.monotonic() + 60
            while self.state().get("after", 0) < 5 and time.monotonic() < deadline:
                time.sleep(0.2)
            st = self.state()
            if st.get("after", 0) < 5:
                out.append(Outcome("runtime", -1, "the stream after the last change", "hang", "no chunks"))
            elif st.get("nonfinite_after"):
                out.append(Outcome("runtime", -1, "the stream after the last change", "non-finite", ""))
            else:
                out.append(Outcome("runtime", -1, f"the last accepted change {e} applied", "accepted"))
        st = self.state()
        if st.get("gaps"):
            out.append(
                Outcome("runtime", -1, "the stream over all changes", "index-gap", repr(st["gaps"][:3]))
            )
        for p in (self.proc, self.sub):
            p.send_signal(signal.SIGINT)
            try:
                text, _ = p.communicate(timeout=60)
                if p.returncode != 0 or "Traceback" in text:
                    out.append(Outcome("runtime", -1, f"{p.args[2:4]} exit", "exit-code", text[-300:]))
            except subprocess.TimeoutExpired:
                out.append(Outcome("runtime", -1, f"{p.args[2:4]} exit", "hang", "no exit after SIGINT"))
        return out
