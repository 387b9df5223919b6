"""What a sweep's run writes: the run-writer interface and its ROS-free writer (docs/sweeps.md §3).

The run task (sweeprun.run_task) drives the run's Simulator through its one drive loop
(``Simulator.spans``) and hands every :class:`~rollnoise_core.span.Span` to a *run writer*,
which writes the run's files into the run's directory. The core writes no bags: the ROS
layer has the bag writer, and the ``rollnoise`` command of the ROS layer injects it into
``rollnoise sweep`` when ROS 2 is installed. Without it the runs are written by
:class:`NpzRunWriter`.

A run writer is a small picklable object (it goes to the workers with every task) with

``kind``
    a short name, ``[a-z][a-z0-9_]*`` (``bag``, ``npz``): the run record's ``output`` and the
    prefix of its manifest columns ``<kind>``, ``<kind>_sha256``, ``<kind>_bytes``;
``description``
    what a run is written as, for messages (``bags``, ``.npz files``);
``open(run_dir, run, sim)``
    the :class:`RunSink` of one run: ``run_dir`` the run's empty directory (a staging
    directory, renamed into ``runs/`` when the run is complete), ``run`` its
    :class:`RunInfo`, ``sim`` its Simulator before the first span.

A :class:`RunSink` gets ``write(span)`` for every span in order, then ``close()`` (the run
succeeded: complete the files, return a :class:`RunOutput`) or ``abort()`` (it failed: release
what is open; the staging directory is removed). Every file of the run directory but the
run record is the run's output: its content hash (manifest.run_digest) is what a re-run
verifies.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Protocol

import numpy as np

from . import fileio
from .scenario import Scenario
from .span import Span
from .sweep import RunOptions, RunSpec

KIND_RE = re.compile(r"[a-z][a-z0-9_]*")
#: Names of a run record's other fields: no kind may be one of them.
RECORD_FIELDS = (
    "run_id",
    "run_key",
    "status",
    "error",
    "output",
    "samples",
    "lost_contact_samples",
    "levels",
    "ground_truth",
    "detections",
    "wall_time_s",
)


@dataclass(frozen=True)
class RunInfo:
    """What a writer knows of its run: id, run key, scenario, its case (the sweep file's
    ``case``, default stiff-300), roughness seed and the sweep's run options."""

    run_id: str
    run_key: str
    scenario: Scenario
    case: str
    seed: int
    options: RunOptions

    @classmethod
    def of(cls, spec: RunSpec, options: RunOptions, key: str) -> RunInfo:
        case = str(spec.scenario_data.get("case", "stiff-300"))
        return cls(spec.run_id, key, spec.scenario, case, int(spec.seed), options)


@dataclass(frozen=True)
class RunOutput:
    """A completed run's output: ``path`` of its main file or directory, relative to the run
    directory (``""``: the directory itself, e.g. a bag)."""

    path: str = ""


class RunSink(Protocol):
    def write(self, span: Span) -> None: ...

    def close(self) -> RunOutput: ...

    def abort(self) -> None: ...


class RunWriter(Protocol):
    kind: str
    description: str

    def open(self, run_dir: Path, run: RunInfo, sim) -> RunSink: ...


def check(writer) -> RunWriter:
    """``writer`` if it has the interface (module docstring); else a one-line ValueError."""
    kind = getattr(writer, "kind", None)
    ok = isinstance(kind, str) and KIND_RE.fullmatch(kind) is not None and kind not in RECORD_FIELDS
    if (
        not ok
        or not isinstance(getattr(writer, "description", None), str)
        or not callable(getattr(writer, "open", None))
    ):
        raise ValueError(
            f"run writer {writer!r}: needs a kind ([a-z][a-z0-9_]*, not a record field), a description "
            "and open(run_dir, run, sim) (rollnoise_core.runwriter)"
        )
    return writer


# ------------------------------------------------------------------------------ .npz


class NpzRunWriter:
    """The ROS-free run writer: ``<run id>.npz`` in the run directory, in the layout of
    ``rollnoise simulate --out`` (fileio.NpzStreamWriter, bounded memory): one float64 array
    per wheelset channel (``wheelset_<k>/<quantity>``, core signs, sample 0 on), one per
    stream channel (``trackside/<sensor>/<quantity>``, ``measured/<name>/<name>``) at its own
    rate with ``<stream>/first_sample_index``, ``<stream>/fs_hz`` and ``<stream>/units``, cut
    to the run's duration, and ``fs_hz``, ``first_sample_index``, ``units``, ``scenario_json``,
    ``seed``, ``lost_contact_samples``, ``ground_truth_json``, ``run_id``, ``run_key``. The
    reference detector's detections are in the manifest only."""

    kind = "npz"
    description = ".npz files"

    def open(self, run_dir, run: RunInfo, sim) -> _NpzRun:
        return _NpzRun(Path(run_dir), run, sim)

    def __repr__(self) -> str:
        return "NpzRunWriter()"


class _NpzRun:
    def __init__(self, run_dir: Path, run: RunInfo, sim):
        self.run, self.sim = run, sim
        self.n = run.options.n_samples
        self.file = f"{run.run_id}.npz"
        self.events: list[dict] = []
        self.streams: dict[str, tuple] = {}  # stream -> (group, first index, rate, units, end index)
        self.writer = fileio.NpzStreamWriter(run_dir / self.file, sim.names, self.n).__enter__()

    def write(self, span: Span) -> None:
        self.writer.write(span.chunk.data)
        self.events += [e.to_dict() for e in span.events_before(self.n)]
        for name, sc in span.streams.items():
            if name not in self.streams:
                # the stream's samples within the run: index < n_samples * fs_stream / fs
                end = -(-(self.n * Fraction(sc.fs_hz)) // Fraction(self.sim.fs))
                group = self.writer.group(
                    [f"{name}/{q}" for q in sc.names], max(0, end - sc.first_sample_index)
                )
                self.streams[name] = (group, sc.first_sample_index, sc.fs_hz, sc.units, end)
            group, _, _, _, end = self.streams[name]
            keep = min(sc.n_samples, end - sc.first_sample_index)
            if keep > 0:
                self.writer.write(sc.data[:, :keep], group)

    def close(self) -> RunOutput:
        meta = {f"{k}/first_sample_index": v[1] for k, v in self.streams.items()}
        meta |= {f"{k}/fs_hz": v[2] for k, v in self.streams.items()}
        meta |= {f"{k}/units": np.array(v[3]) for k, v in self.streams.items()}
        self.writer.meta(
            fs_hz=self.sim.fs,
            first_sample_index=0,
            units=np.array(self.sim.units),
            scenario_json=np.array(json.dumps(self.run.scenario.to_dict(), sort_keys=True)),
            seed=self.run.seed,
            lost_contact_samples=self.sim.lost_contact_samples,
            ground_truth_json=np.array(json.dumps(self.events)),
            run_id=np.array(self.run.run_id),
            run_key=np.array(self.run.run_key),
            **meta,
        )
        self.writer.__exit__(None, None, None)
        return RunOutput(self.file)

    def abort(self) -> None:
        self.writer.__exit__(RuntimeError, None, None)  # discards the partial arrays
