"""Runs that compose the engine with the acoustic output stages: engine -> spans -> radiation.

The acoustics (:mod:`rollnoise_core.microphone`, :mod:`rollnoise_core.soundpower`) are fed
with chunks or spectra and never construct a simulator; this module does, and feeds them:

* :class:`FarRail`: the far rail's simulator beside a running near-rail simulator (its own
  roughness, seed + 1), stepped with it;
* :class:`MicrophoneStream`: the virtual microphone beside a running simulator (the ROS
  simulator node's microphone), near and far rail;
* :func:`record_passby`: a whole pass-by at the microphone;
* :func:`td_velocity_bands`: band velocity spectra of the time-domain model for the
  sound-power chain (``rollnoise passby --route td``).

Units SI; signs as in the package docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import spectra, validate
from .chunk import Chunk
from .microphone import MicrophonePosition, MicrophoneStage, start_position
from .scenario import Scenario
from .soundpower import VelocityBands, velocity_bands_from_psd
from .stages import Stage
from .timedomain import Simulator


class FarRail:
    """The far rail of a running simulator ``near``: its own simulator of the same scenario
    without trackside sensors and measurements (they belong to the near rail), roughness seed
    ``near.seed + 1``, the same start position, ramp, engine and options. :meth:`follow` steps it
    by as many samples as a near-rail chunk holds and returns its wheelset chunk."""

    def __init__(self, near: Simulator):
        self.sim = Simulator(
            self.scenario(near.scenario),
            fs_hz=near.fs,
            seed=near.seed + 1,
            ramp_s=near.ramp_n / near.fs,
            x_start_m=near.x_start,
            engine=near.engine,
            contact_model=near.contact_model,
            support=near.support,
            f_max_hz=near.f_max,
        )

    @staticmethod
    def scenario(s: Scenario) -> Scenario:
        """The far rail's scenario: ``s`` without trackside sensors and measurements."""
        return s.replace(sensors=(), measurements=())

    def check(self, new: Scenario) -> None:
        self.sim.check(self.scenario(new))

    def set_scenario(self, new: Scenario) -> None:
        self.sim.set_scenario(self.scenario(new))

    def follow(self, near_chunk: Chunk) -> Chunk:
        if near_chunk.first_sample_index != self.sim.sample_index:
            raise ValueError(
                f"near chunk first_sample_index = {near_chunk.first_sample_index}: the far rail is at "
                f"{self.sim.sample_index}; feed every near chunk in order"
            )
        return self.sim.advance(near_chunk.n_samples).chunk


class MicrophoneStream(Stage):
    """A microphone beside a running simulator, stepped with it (the ROS simulator node's
    microphone): a :class:`~rollnoise_core.microphone.MicrophoneStage` and, with ``rails = 2``,
    the :class:`FarRail`, as :func:`record_passby` runs them; a
    :class:`~rollnoise_core.stages.Stage`.

    ``push(chunk)`` takes the near rail's chunk (``sim.advance(n).chunk``) and returns the
    pressure samples completed (a list of at most one Chunk with the channels of
    :data:`rollnoise_core.microphone.CHANNELS`, Pa, at :attr:`fs`; empty while the propagation
    delay fills). Runtime changes of the speed and the roughness level go to the far rail too
    (:meth:`set_scenario`; the wheels' radiation filter keeps the mode-family shares of the first
    scenario); the track cannot change (the rail table is built for it: :meth:`check`)."""

    def __init__(self, sim: Simulator, position: MicrophonePosition, rails: int = 2, **stage_options):
        self.stage = MicrophoneStage(sim.scenario, position, sim.fs, rails=rails, **stage_options)
        self.fs = self.stage.fs
        self.names, self.units = self.stage.names, self.stage.units
        self.far = FarRail(sim) if self.stage.rails == 2 else None

    def check(self, new: Scenario) -> None:
        """One-line ValueError if a runtime change would invalidate the microphone."""
        if new.track != self.stage.track:
            raise ValueError(
                "scenario track: cannot change at run time with a microphone (its rail table is built "
                "for the track); start a new Simulator"
            )
        if self.far is not None:
            self.far.check(new)

    def set_scenario(self, new: Scenario) -> None:
        self.check(new)
        if self.far is not None:
            self.far.set_scenario(new)

    def push(self, chunk: Chunk) -> list[Chunk]:
        chunks = [chunk] if self.far is None else [chunk, self.far.follow(chunk)]
        out = self.stage.push(chunks)
        return [out] if out.n_samples else []


@dataclass(frozen=True)
class Recording:
    """A pass-by at the microphone: ``pressure`` (the stage's channels, Pa) and the received
    pass-by window ``window_s`` = (start, end) [s] (front to rear of the train past the
    microphone's cross-section, delayed by the propagation time from the near rail; None if
    the train has no length); ``front_s``: when the front passes the cross-section [s]."""

    pressure: Chunk
    window_s: tuple[float, float] | None
    front_s: float
    stage: MicrophoneStage


def record_passby(
    scenario: Scenario,
    position: MicrophonePosition,
    seconds: float | None = None,
    fs_hz: float = 25600.0,
    seed: int = 0,
    chunk: int = 4096,
    ramp_s: float = 0.5,
    progress=None,
    observe=None,
    **stage_options,
) -> Recording:
    """Simulate the scenario's train passing the microphone and record it.

    The rails are simulated with seeds ``seed`` and ``seed + 1`` (``stage_options['rails']``,
    default 2; the far rail is the :class:`FarRail`). The train starts where its start-up ramp
    ends before it enters the rail window (or earlier, so that the front passes the microphone
    after ``seconds / 2``), and the run ends when the last wheelset has left the window and its
    sound has arrived (or after ``seconds`` [s]). ``observe``, if given, is called with each
    step's list of simulator chunks (one per rail)."""
    stage = MicrophoneStage(scenario, position, fs_hz, progress=progress, **stage_options)
    v = validate.in_range("scenario speed_mps", scenario.speed_mps, 1.0, 150.0, "m/s")
    trn = scenario.train
    offsets = [w.offset_m for w in scenario.wheelsets]
    length = trn.length_m if trn is not None else 0.0
    overhang = 0.5 * (length - offsets[-1]) if length else 0.0
    w = stage.window_m
    x_start = start_position(scenario, position, w, ramp_s)
    r_end = np.hypot(w, position.distance_m + position.height_m + 2.0) / stage.radiators.sound_speed_mps
    natural = (position.x_m + w + offsets[-1] + 1.0 - x_start) / v + r_end
    if seconds is not None:
        secs = validate.in_range("seconds", seconds, 0.1, 3600.0, "s")
        x_start = min(x_start, position.x_m - overhang - v * 0.5 * secs)
    else:
        secs = natural
    near = Simulator(scenario, fs_hz=fs_hz, seed=seed, ramp_s=ramp_s, x_start_m=x_start)
    far = FarRail(near) if stage.rails == 2 else None
    n_total = int(round(secs * fs_hz))
    n_chunk = validate.integer("chunk", chunk, 4, 1 << 22)
    outs = []
    for span in near.spans(n_total, n_chunk):
        chunks = [span.chunk] if far is None else [span.chunk, far.follow(span.chunk)]
        if observe:
            observe(chunks)
        outs.append(stage.push(chunks))
        if progress:
            progress(min(1.0, (span.first_sample_index + span.n_samples) / n_total))
    out = Chunk.concatenate([o for o in outs if o.n_samples] or outs[:1])
    front = (position.x_m - overhang - x_start) / v  # the leading wheelset is overhang behind the front
    half = 0.5 * stage.geometry.rail_spacing_m
    r0 = np.hypot(abs(position.distance_m - half), position.height_m - stage.geometry.rail_height_m)
    delay = r0 / stage.radiators.sound_speed_mps
    window = (front + delay, front + delay + length / v) if length else None
    return Recording(out, window, front, stage)


def td_velocity_bands(
    scenario: Scenario,
    centres_hz,
    seconds: float = 20.0,
    fs_hz: float = 25600.0,
    seed: int = 0,
    nperseg: int = 8192,
    progress=None,
) -> VelocityBands:
    """Band velocity spectra at the contact from the time-domain model: one wheelset of the
    scenario (:meth:`Scenario.for_wheelset`) simulated for ``seconds`` [s] after the start-up
    ramp at ``fs_hz`` [Hz] with roughness ``seed``, Welch PSDs (``nperseg`` samples, as
    :mod:`rollnoise_core.paper`) of its rail and wheel velocity, band mean squares by
    :func:`rollnoise_core.soundpower.velocity_bands_from_psd`. The rail velocity is that of the
    band-limited displacement followed along the moving contact (docs/engine.md §2.12)."""
    c = validate.frequencies("centres_hz", centres_hz)
    secs = validate.in_range("seconds", seconds, 1.0, 3600.0, "s")
    s = scenario.for_wheelset(0) if scenario.train is not None else scenario
    sim = Simulator(s, fs_hz=fs_hz, seed=seed)
    sim.advance(int(round((sim.ramp_n / sim.fs + 0.1) * sim.fs)))
    n_total, parts = int(round(secs * sim.fs)), []
    for span in sim.spans(n_total, 25600):
        parts.append(span.chunk)
        if progress:
            progress(min(1.0, 25600 * len(parts) / n_total))
    ch = Chunk.concatenate(parts)
    f, pr = spectra.welch(ch["wheelset_0/rail_velocity"], sim.fs, nperseg)
    _, pw = spectra.welch(ch["wheelset_0/wheel_velocity"], sim.fs, nperseg)
    return velocity_bands_from_psd(f[1:], pr[1:], pw[1:], c, s, rigid_mass=True, source="TD")
