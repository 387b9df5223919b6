"""What the simulator node runs, without ROS: its parameters, the scenario and simulator they
describe, and the run's figures.

:data:`PARAMS` are the node's parameters (``rollnoise simulator --help``), :data:`RUNTIME_PARAMS`
those changeable at run time. :func:`scenario_from` is the scenario of their values (a paper
``case`` with a ``train`` preset, or a ``scenario_file``'s with the runtime values on top).
:class:`SimulatorRun` builds the simulator (and the virtual microphone riding on it), its pacer,
stream statistics and runtime-change scheduler (:mod:`rollnoise_ros.scheduler`), the channels
it publishes (:func:`rollnoise_ros.topics.scenario_channels`), and reports the run
(:meth:`SimulatorRun.summary`, ``summary_json``; :meth:`SimulatorRun.status`, ``/diagnostics``).
The node (:mod:`rollnoise_ros.nodes.simulator`) wires it to ROS; the drive loop is
:class:`rollnoise_ros.streamer.Streamer`.
"""

from __future__ import annotations

import copy
import math
import time

from rollnoise_core import scenario_file
from rollnoise_core.microphone import MicrophonePosition, start_position
from rollnoise_core.runs import MicrophoneStream
from rollnoise_core.scenario import from_parameters
from rollnoise_core.seenwheels import default_x_start
from rollnoise_core.sensorreach import for_scenario
from rollnoise_core.timedomain import DEFAULT_RAMP_S, Simulator
from rollnoise_ros import preparer
from rollnoise_ros import topics as T
from rollnoise_ros.pacing import PACINGS, Pacer, pacing_factor
from rollnoise_ros.params import Param
from rollnoise_ros.preparer import ChildPreparer
from rollnoise_ros.scheduler import ChangeScheduler
from rollnoise_ros.stats import StreamStats
from rollnoise_ros.streamer import GroundTruth, WithMicrophone

__all__ = ["PARAMS", "RUNTIME_PARAMS", "SimulatorRun", "load_base", "scenario_from"]

RUNTIME_PARAMS = ("speed_kmh", "pad_stiffness_npm", "roughness_offset_db")

PARAMS = [
    Param.of("case", "soft pads 100 MN/m, stiff 1000 MN/m"),
    Param.of("speed_kmh", "0 = the case's; changeable at run time", 0.0, read_only=False, zero_keeps=True),
    Param.of(
        "pad_stiffness_npm", "0 = the case's; changeable at run time", 0.0, read_only=False, zero_keeps=True
    ),
    Param.of("roughness_offset_db", "the paper: -10 dB; changeable at run time", -10.0, read_only=False),
    Param(
        "scenario_file",
        "",
        "YAML scenario file (train, sensors, measurements; docs/scenarios.md) instead of case and "
        "train; the runtime parameters apply on top (0 = the file's speed and pad stiffness)",
    ),
    Param.of(
        "train",
        "wheelset = the case's single wheelset; every wheelset gets its own topics wheelset_<k>/...",
    ),
    Param.of("seed"),
    Param.of("fs_hz", "of the stream"),
    Param.of("chunk_size", "per published chunk"),
    Param.of("threads", "the trackside sensors' points split between them"),
    Param(
        "pacing",
        "realtime",
        "realtime: a chunk is published when its last sample is due; "
        "factor: rate_factor times real time; max: as fast as the slowest matched "
        "subscriber acknowledges (flow control)",
        choices=PACINGS,
    ),
    Param("rate_factor", 1.0, "Speed-up over real time for pacing factor", lo=0.01, hi=1000.0),
    Param.of("duration_s", "rounded up to whole chunks", 0.0),
    Param("publish_clock", False, "Publish /clock (sim time = time of each chunk's first sample)"),
    Param(
        "frame_prefix",
        "",
        "Prefix of every TF frame id (track, wheelset_<k>, trackside_<sensor>), e.g. train1/ for "
        "two simulators on one TF tree",
    ),
    Param(
        "microphone",
        False,
        "Also stream a virtual microphone (rollnoise_core.microphone): microphone/pressure, "
        "microphone/pressure_rail, microphone/pressure_wheel [Pa]",
    ),
    Param("microphone_x_m", 60.0, "Microphone position along the track", lo=-1e6, hi=1e6, unit="m"),
    Param("microphone_distance_m", 7.5, "Microphone from the track centre line", lo=0.0, hi=300.0, unit="m"),
    Param("microphone_height_m", 1.2, "Microphone above the rail head", lo=-0.5, hi=50.0, unit="m"),
    Param(
        "microphone_rails",
        2,
        "Rails heard: 1 = the simulated rail only, 2 = also the far rail (a second simulator "
        "with roughness seed + 1, which doubles the engine's cost)",
        lo=1,
        hi=2,
    ),
    Param(
        "microphone_window_m",
        40.0,
        "Track on each side of the microphone whose rail radiates",
        lo=5.0,
        hi=200.0,
        unit="m",
    ),
    Param(
        "late_after_s",
        0.01,
        "A paced chunk published more than this after its due time counts as late (deadline miss)",
        lo=0.0,
        hi=60.0,
        unit="s",
    ),
    Param(
        "ack_every",
        40,
        "pacing max: wait for the acknowledgements of every subscriber "
        f"after this many chunks (< the publisher depth {T.CHUNK_DEPTH})",
        lo=1,
        hi=T.CHUNK_DEPTH - 1,
        unit="chunks",
    ),
    Param(
        "ack_timeout",
        2.0,
        "pacing max: give up waiting for acknowledgements after this "
        "long (counted as a flow-control timeout)",
        lo=0.01,
        hi=600.0,
        unit="s",
    ),
    Param(
        "wait_for_subscribers",
        0,
        "Before streaming, wait until every chunk topic has this many matched subscriptions",
        lo=0,
        hi=1000,
    ),
    Param(
        "wait_for_subscriptions",
        0,
        "Before streaming, also wait until the chunk topics have this many matched subscriptions "
        "in total (rollnoise up: one per topic for record, one per analysed channel for spectra)",
        lo=0,
        hi=1_000_000,
    ),
    Param(
        "wait_for_tf_subscribers",
        0,
        "Before streaming, also wait until /tf, and /tf_static and ground_truth where published, "
        "have this many matched subscriptions each (rollnoise up: 1, its recorder, which "
        "otherwise could miss the first wheelset frames or events)",
        lo=0,
        hi=1000,
    ),
    Param(
        "wait_timeout",
        30.0,
        "Start anyway after waiting this long for subscribers",
        lo=0.0,
        hi=3600.0,
        unit="s",
    ),
    Param("summary_json", "", "Write a JSON summary of the run to this file at the end (empty = none)"),
]
SPECS = {p.name: p for p in PARAMS}


def scenario_from(values: dict, base=None):
    """rollnoise_core Scenario of the node parameters (0 = the case's value; train
    ``wheelset`` = the case's own single wheelset), or of the scenario file's ``base`` with
    the runtime parameters applied (0 = the file's speed and pad stiffness)."""
    s = from_parameters(
        case_name=values["case"],
        speed_kmh=values["speed_kmh"] or None,
        pad_stiffness_npm=values["pad_stiffness_npm"] or None,
        roughness_offset_db=values["roughness_offset_db"],
        base=base,
    )
    if base is not None:
        return s
    if values["train"] == "wheelset":
        return s
    return s.with_train(values["train"])


def load_base(p: dict, given=()):
    """The scenario of the parameters' ``scenario_file`` (None without one); ValueError with one
    line for a bad file, or for ``case``/``train`` among the ``given`` parameter names beside it."""
    path = p["scenario_file"]
    if not path:
        return None
    for name in ("case", "train"):
        if name in given:
            raise ValueError(
                f"parameter '{name}' = {p[name]!r}: cannot be combined with scenario_file "
                f"{path!r} (the file says its case and train)"
            )
    try:
        return scenario_file.load(path)
    except ValueError as exc:
        raise ValueError(f"parameter 'scenario_file': {exc}") from None


class SimulatorRun:
    """The simulator node's run without ROS, from its parameter values ``p`` (``given``: the
    names set on the command line; ValueError with one line for a bad scenario).

    Builds the scenario, the :class:`~rollnoise_core.timedomain.Simulator` (with
    ``microphone``: the :class:`~rollnoise_core.runs.MicrophoneStream` riding on it, the
    train started before the microphone's rail window), warms the numba kernels up on a
    throwaway copy (a process's first step compiles or loads them, seconds: the paced stream
    starts warm), and makes what the node drives: :attr:`source` (the simulator, or it with
    the microphone), :attr:`pacer`, :attr:`stats`, :attr:`changes` (runtime changes prepared in
    a child process, at a lower priority when the stream has deadlines; ``log`` and
    ``on_applied`` go to the :class:`~rollnoise_ros.scheduler.ChangeScheduler`, whose worker
    the node starts), :attr:`channels` and :attr:`truth`. The node sets :attr:`t0_ns` when
    the stream starts, counts the messages of each channel in :attr:`sent` and sets
    :attr:`error` if the stream failed.
    """

    def __init__(self, p: dict, given=(), log=None, on_applied=None):
        self.p = p
        self.fs, self.n = p["fs_hz"], p["chunk_size"]
        self.base = load_base(p, given)
        self.values = {k: p[k] for k in ("case", "train") + RUNTIME_PARAMS}
        if self.base is not None:
            if "roughness_offset_db" not in given:  # the file's, unless given
                self.values["roughness_offset_db"] = self.base.roughness_offset_db
            self.values["case"] = ""
            self.values["train"] = self.base.train.name if self.base.train is not None else "wheelset"
        t = time.monotonic()
        scenario = scenario_from(self.values, self.base)
        sim_kwargs = {"scenario": scenario, "fs_hz": self.fs, "seed": p["seed"], "threads": p["threads"]}
        position = None
        if p["microphone"]:
            position = MicrophonePosition(
                p["microphone_x_m"], p["microphone_distance_m"], p["microphone_height_m"]
            )
            sim_kwargs["x_start_m"] = min(
                default_x_start(scenario, DEFAULT_RAMP_S, for_scenario(scenario)),
                start_position(scenario, position, p["microphone_window_m"], DEFAULT_RAMP_S),
            )
        self.sim = Simulator(**sim_kwargs)
        self.mic = None
        self.source = self.sim
        if position is not None:
            self.mic = MicrophoneStream(
                self.sim, position, p["microphone_rails"], window_m=p["microphone_window_m"]
            )
            self.source = WithMicrophone(self.sim, self.mic, T.MICROPHONE_CHANNELS[0].stream)
        self.pacer = Pacer(self.n / self.fs, pacing_factor(p["pacing"], p["rate_factor"]))
        self.stats = StreamStats(self.fs, self.n, p["late_after_s"])
        self.n_chunks_total = (
            math.ceil(p["duration_s"] * self.fs / self.n - 1e-9) if p["duration_s"] > 0 else None
        )
        copy.deepcopy(self.sim).advance(self.n)  # the warm-up
        self.setup_s = time.monotonic() - t
        st = self.sim.stats
        self.table_s, self.table_from_cache = st["table_seconds"], bool(st["table_from_cache"])
        child = ChildPreparer(sim_kwargs, nice=0 if p["pacing"] == "max" else preparer.NICE)
        self.changes = ChangeScheduler(
            self.source,
            scenario,
            self.values,
            {name: SPECS[name] for name in RUNTIME_PARAMS},
            build=lambda values: scenario_from(values, self.base),
            preparer=child,
            log=log,
            on_applied=on_applied,
        )
        self.channels = T.scenario_channels(scenario) + (T.MICROPHONE_CHANNELS if self.mic else ())
        self.sent = [0] * len(self.channels)  # messages published per channel topic
        self.truth = GroundTruth()
        self.t0_ns: int | None = None
        self.error: str | None = None

    @property
    def scenario(self):
        """The running scenario (the last change applied)."""
        return self.changes.scenario

    def close(self) -> None:
        """End the prepare worker and its child process (after the stream thread ended)."""
        self.changes.stop()
        self.changes.preparer.close()
        self.changes.join(5)

    def summary(self, percentiles: bool = True) -> dict:
        """The run's figures (``summary_json``, ``rollnoise up``)."""
        s, p, ch = self.scenario, self.p, self.changes
        return {
            "case": self.values["case"],
            "scenario": s.name,
            "train": self.values["train"],
            "channels": [c.name for c in self.channels],
            "speed_kmh": s.speed_kmh,
            "pad_stiffness_npm": s.track.pad.stiffness_npm,
            "roughness_offset_db": s.roughness_offset_db,
            "seed": p["seed"],
            "fs_hz": self.fs,
            "chunk_size": self.n,
            "pacing": p["pacing"],
            "rate_factor": self.pacer.factor if self.pacer.paced else None,
            "messages": sum(self.sent) + 1 + ch.n_changes + self.truth.published,
            "messages_per_topic": {c.topic: n for c, n in zip(self.channels, self.sent, strict=True)},
            "sensors": [sn.name for sn in s.sensors],
            "defects": len(s.defects),
            "support_faults": len(s.support_faults),
            "varied_supports": 0 if s.support_variability is None else s.support_variability.n_supports,
            "ground_truth_events": self.truth.published,
            "ground_truth": self.truth.kept,
            "measurements": [m.name for m in s.measurements],
            "scenario_file": p["scenario_file"],
            **self.stats.summary(percentiles=percentiles),
            "lost_contact_samples": int(self.sim.stats["lost_contact_samples"]),
            "setup_s": self.setup_s,
            "table_build_s": self.table_s,
            "table_from_cache": self.table_from_cache,
            "scenario_changes": [c.to_dict() for c in ch.log],
            "scenario_changes_total": ch.n_changes,
            "prepare_errors": ch.prepare_errors,
            "t0_ns": self.t0_ns,
            "error": self.error,
        }

    def status(self) -> tuple[str, str, dict]:
        """``(level, message, values)`` of the ``simulator: pacing`` diagnostics (called at 1 Hz:
        the real-time factor and late chunks are those since the last call)."""
        window_rtf, new_late = self.stats.window()
        s = self.summary(percentiles=False)
        if self.error or self.changes.prepare_errors:
            level, message = "error", self.error or "a scenario change failed"
        elif new_late or s["flow_control_timeouts"]:
            level = "warn"
            message = f"{new_late} late chunk(s) in the last second" if new_late else "flow-control timeouts"
        elif self.stats.t_start is None:
            level, message = "ok", "waiting for subscribers"
        else:
            level, message = "ok", f"streaming at {window_rtf:.2f}x real time"
        values = {
            "real_time_factor": window_rtf,
            "real_time_factor_total": s["real_time_factor"],
            "pacing": s["pacing"],
            "chunks_published": s["chunks_per_topic"],
            "samples_published": s["samples"],
            "simulated_s": s["simulated_s"],
            "deadline_misses": s["late_chunks"],
            "late_fraction": s["late_fraction"],
            "lateness_max_ms": s["lateness_max_ms"],
            "late_after_s": s["late_after_s"],
            "lost_contact_samples": s["lost_contact_samples"],
            "table_build_s": s["table_build_s"],
            "table_from_cache": s["table_from_cache"],
            "last_change_prepare_s": self.changes.prepare_s,
            "scenario_changes": self.changes.n_changes,
            "valid_from_sample_index": self.changes.valid_from,
            "flow_control_waits": s["flow_control_waits"],
            "flow_control_timeouts": s["flow_control_timeouts"],
            "wheelsets": len(self.scenario.wheelsets),
            "speed_kmh": s["speed_kmh"],
            "pad_stiffness_npm": s["pad_stiffness_npm"],
            "roughness_offset_db": s["roughness_offset_db"],
        }
        return level, message, values
