"""The rail back-ends of :class:`rollnoise_core.timedomain.Simulator`: what each engine keeps
of the track, and its per-sample loop (docs/engine.md §2).

* :class:`TableRail` (engine ``table``, the reference; one wheelset): the moving-point Green's
  function as a table of lags (greens.py), scattered into a ring of future displacements;
* :class:`HarmonicRail` (engine ``harmonic``, the default; any train): a short exact head table
  plus bay-harmonic pole recursions (railfit.py), the coupling between wheelsets by the same
  recursions fitted at their separations.

Both are driven by the simulator they belong to (``sim``): its rate, lags, bins, cache and
state arrays. Units SI, displacements positive downward.
"""

from __future__ import annotations

from collections import namedtuple
from typing import TYPE_CHECKING

import numpy as np

from . import faultengine, greens, kernels, railfit, spectra, track
from .couplingreach import left_out
from .scenario import Scenario

if TYPE_CHECKING:
    from .timedomain import Simulator

HEAD_S = 0.005  # harmonic engine: length of the exact head [s]
FIT_FACTOR = 1.5  # harmonic engine: fitted length / ir_length_s
DECAY_DROP = 1e-12  # harmonic engine: groups of an earlier speed are dropped at this decay
RING_BLOCK = 8192

# Arrays of the kernels, grouped (kernels.py)
TableInputs = namedtuple("TableInputs", "phase_bin rough blend")
TableArrays = namedtuple("TableArrays", "table hbar ring head")
HarmonicInputs = namedtuple("HarmonicInputs", "pos_bin rough blend theta index0 active")
HarmonicHead = namedtuple("HarmonicHead", "table hbar ring index xtable xindex")
Banks = namedtuple("Banks", "poles index amp theta")
Outputs = namedtuple("Outputs", "force rail wheel delta")


class TableRail:
    """One wheelset; the rail as a moving-point Green's function table (greens.py)."""

    def __init__(self, sim: Simulator, s: Scenario):
        if s.support_faults or s.support_variability:
            raise ValueError(
                "engine = 'table': support faults and variability need the harmonic engine "
                "(engine='harmonic')"
            )
        self.sim = sim
        self._load(s)
        n = sim.n_lags
        p0 = s.wheelsets[0].preload_n
        # static equilibrium on the bay-averaged track: ring = contributions of an infinite
        # past of constant force P0 to the coming samples
        self.ring = np.zeros(RING_BLOCK + n + kernels.GROUP)
        tail = np.cumsum(self.hbar[::-1])[::-1]  # sum_{m>=k} hbar[m]
        self.ring[: n - 1] = p0 * tail[1:]
        self.ring[0] = p0 * tail[2]  # lag 1 of sample -1 is the carry
        self.carry0 = p0 * self.hbar[1]
        self.head = np.zeros(1, np.int64)

    def _load(self, s: Scenario):
        sim = self.sim
        spec = greens.TableSpec(sim.support, sim._speed(s), sim.fs, sim.n_lags, sim.n_bins, sim.x_contact)
        h, info = greens.moving_table(s.track, spec, sim.progress, sim.use_cache)
        sim.builds.append(info)
        self.n_builds = 1
        self.rows = h.shape[0]
        padded = np.zeros((h.shape[0] + 1, h.shape[1] + kernels.GROUP))
        padded[:-1, : h.shape[1]] = h
        padded[-1, : h.shape[1]] = h[0]  # periodic wrap row
        self.table = padded
        self.hbar = np.ascontiguousarray(h.mean(axis=0))

    def prepare(self, s: Scenario):
        sim = self.sim
        spec = greens.TableSpec(sim.support, sim._speed(s), sim.fs, sim.n_lags, sim.n_bins, sim.x_contact)
        greens.moving_table(s.track, spec, None, sim.use_cache)

    def change(self, s: Scenario):
        self._load(s)

    def static_rail(self, p0s) -> np.ndarray:
        """Rail displacement at the contact in the initial equilibrium [m]."""
        return np.array([self.ring[0] + self.carry0 + self.hbar[0] * p0s[0]])

    def initial_state(self, state):
        state[0, kernels.S_CARRY] = self.carry0

    def take_events(self) -> list:
        """No support faults here: no events of theirs."""
        return []

    def sources(self, force: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the trackside sensors see: the wheel's force and position."""
        return force, x

    def fixed_sources(self) -> np.ndarray:
        """The track positions of the sources that do not move, last in :meth:`sources`: none."""
        return np.zeros(0)

    def run(self, model, x, phase_rows, rough, blend, wheels, params, state, out, active=None) -> int:
        blend = blend[0]
        phase = phase_rows[0] * self.rows if self.rows > 1 else np.zeros(x.shape[1])
        if self.rows > 1:
            np.minimum(phase, np.nextafter(self.rows, 0.0), out=phase)
        return kernels.run_table(
            model,
            TableInputs(phase, rough[0], blend),
            TableArrays(self.table, self.hbar, self.ring, self.head),
            wheels,
            params,
            state,
            Outputs(out[0][0], out[1][0], out[2][0], out[3][0]),
        )

    def describe(self) -> dict:
        return {"engine": "table", "lags": int(self.hbar.size), "rows": int(self.rows)}


class HarmonicRail:
    """Any number of wheelsets; the rail as head table + bay-harmonic pole banks (railfit.py),
    the coupling between wheelsets by banks fitted at their separations."""

    def __init__(self, sim: Simulator, s: Scenario):
        self.sim = sim
        self.n_w = len(s.wheelsets)
        self.k = max(8, int(round(HEAD_S * sim.fs)))
        self.fit_lags = max(4 * self.k, int(round(FIT_FACTOR * sim.n_lags)))
        self.hist = railfit.max_tail_lag(self.fit_lags) + 1  # input rings: the longest tail delay + 1
        self.old = None  # (poles, groups, drop index) of an earlier speed, decaying without input
        self._left_out_key = None  # (track, left-out pairs) of self.left_out
        # phase history of the reference position, extended back at constant speed
        step = sim._speed(s) / sim.fs / s.track.spacing_m
        back = np.arange(-self.hist, 0)
        self.theta = np.zeros(self.hist)
        self.theta[back % self.hist] = 2.0 * np.pi * ((sim.x_start / s.track.spacing_m + back * step) % 1.0)
        self._load(s)
        self.p0 = np.array([ws.preload_n for ws in s.wheelsets])
        self.ring = np.zeros((self.n_w, RING_BLOCK + self._keep()))
        self._static_ring()
        self.ring[:, : self.ring0.shape[1]] = self.ring0
        self.index = np.array([0, RING_BLOCK], np.int64)  # ring head, ring block
        self.amp = np.zeros((2, self.n_w + 1, self.hist))  # row n_w: no input (decaying groups)

    def _static_ring(self):
        """The static equilibrium on the bay-averaged heads, as TableRail: ``ring0`` = the
        contributions of an infinite past of constant forces P0 to the coming samples (from
        the ring head on), ``carry0`` its lag 1."""
        p0 = self.p0
        self.ring0 = np.zeros((self.n_w, self._keep()))
        tail = np.cumsum(self.hbar[::-1])[::-1]
        self.ring0[:, : self.k - 1] = p0[:, None] * tail[None, 1:]
        self.ring0[:, 0] = p0 * tail[2]  # lag 1 of sample -1 is the carry
        self.carry0 = p0 * self.hbar[1]
        for c in range(self.xindex.shape[1]):
            a, b, hi = (self.xindex[r, c] for r in (kernels.X_RECV, kernels.X_SRC, kernels.X_LEN))
            x_tail = np.cumsum(self.xtable[c, -2, :hi].astype(float)[::-1])[::-1]  # the bay average row
            self.ring0[a, : hi - 1] += p0[b] * x_tail[1:]

    # -- models and banks
    def _spec(self, s: Scenario, offset: float) -> railfit.RailModelSpec:
        sim = self.sim
        return railfit.RailModelSpec(
            sim.support,
            sim._speed(s),
            sim.fs,
            head_lags=self.k,
            fit_lags=self.fit_lags,
            x_contact_m=sim.x_contact,
            offset_m=offset,
            wheel=s.wheel,
            contact_stiffness_npm=s.contact_stiffness,
        )

    def _pairs(self, s: Scenario, coupled: bool = True) -> list[tuple[int, int]]:
        """The ordered pairs (receiver a, source b) of distinct wheelsets that the rail couples
        (``coupled``), or those that it leaves out (Simulator's coupling and coupling_reach_m)."""
        offsets = [w.offset_m for w in s.wheelsets]
        reach = self.sim.coupling_reach

        def kept(a, b):
            return self.sim.coupling and (reach is None or abs(offsets[b] - offsets[a]) <= reach + 1e-9)

        pairs = [(a, b) for a in range(self.n_w) for b in range(self.n_w) if a != b]
        return [(a, b) for a, b in pairs if kept(a, b) == coupled]

    def _models(self, s: Scenario, progress=None):
        """Rail models: the contact's own and one per distinct separation of two coupled
        wheelsets."""
        offsets = [w.offset_m for w in s.wheelsets]
        seps = sorted({round(offsets[b] - offsets[a], 9) for a, b in self._pairs(s)})
        models = {0.0: railfit.rail_model(s.track, self._spec(s, 0.0), progress, self.sim.use_cache)}
        for sep in seps:
            models[sep] = railfit.rail_model(s.track, self._spec(s, sep), None, self.sim.use_cache)
        return models

    def prepare(self, s: Scenario):
        self._models(s)

    def _load(self, s: Scenario):
        sim = self.sim
        models = self._models(s, sim.progress)
        for m in models.values():
            sim.builds.append(m.info)
        self.n_builds = len(models)
        self.models = models
        own = models[0.0]
        self.rows = own.head.shape[0]
        padded = np.zeros((self.rows + 1, self.k + kernels.GROUP))
        padded[:-1, : self.k] = own.head
        padded[-1, : self.k] = own.head[0]  # periodic wrap row
        self.table = padded
        self.hbar = np.ascontiguousarray(own.head.mean(axis=0))
        d = s.track.spacing_m
        step = 2.0 * np.pi * sim._speed(s) / sim.fs / d  # reference phase advance per sample
        offsets = [w.offset_m for w in s.wheelsets]
        pairs = self._pairs(s)
        self._cross_heads(models, offsets, pairs)
        self._load_faults(s)
        out = self._pairs(s, coupled=False)
        if self._left_out_key != (s.track, out):  # a speed change keeps it: no FD work again
            self._left_out_key, self.left_out = (s.track, out), left_out(s, out, sim.f_max, sim.support)
        cols, groups = [], []
        n = 0
        for a, b in sorted([(a, a) for a in range(self.n_w)] + pairs):
            model = own if a == b else models[round(offsets[b] - offsets[a], 9)]
            if model.n_states == 0:
                continue
            dly = model.tail_lag  # the poles' tail starts at that lag (K, or a coupling's split)
            m = model.harmonic
            col = np.zeros((kernels.N_B, m.size))
            col[kernels.B_L_RE], col[kernels.B_L_IM] = model.pole.real, model.pole.imag
            # the source's phase relative to the reference position (kernels.run_harmonic)
            w = model.weight_residue * np.exp(-2j * np.pi * m * offsets[b] / d)
            col[kernels.B_W_RE], col[kernels.B_W_IM] = w.real, w.imag
            theta = self.theta[(sim._eng_index - dly) % self.hist]  # phase of the next input
            col[kernels.B_PH_RE], col[kernels.B_PH_IM] = np.cos(m * theta), np.sin(m * theta)
            col[kernels.B_RT_RE], col[kernels.B_RT_IM] = np.cos(m * step), np.sin(m * step)
            col[kernels.B_SEL] = m > 0
            col[kernels.B_HARM] = m
            cols.append(col)
            groups.append((n, n + m.size, a, b, dly))
            n += m.size
        self.current = (
            np.concatenate(cols, axis=1) if cols else np.zeros((kernels.N_B, 0)),
            np.array(groups, np.int64).reshape(-1, kernels.N_Q).T.copy(),
        )
        self._assemble()

    def _cross_heads(self, models, offsets, pairs):
        """The heads of the couplings between wheels (kernels.run_harmonic): one table per
        coupled ordered pair, its rows the source phases, a wrap row and the bay average."""
        heads = [models[round(offsets[b] - offsets[a], 9)] for a, b in pairs]
        rows = heads[0].head.shape[0] if heads else 1
        width = max([m.head.shape[1] for m in heads], default=0) + kernels.GROUP
        # float32: half the memory traffic of these long scatters (3.3 instead of 4.1 us per
        # sample for a coach); the ring that sums them stays float64
        self.xtable = np.zeros((len(pairs), rows + 3, width), np.float32)  # + wrap, bay average, zero row
        self.xindex = np.zeros((kernels.N_X, len(pairs)), np.int64)
        for c, ((a, b), m) in enumerate(zip(pairs, heads, strict=True)):
            n = m.head.shape[1]
            self.xtable[c, :rows, :n] = m.head
            self.xtable[c, rows, :n] = m.head[0]
            self.xtable[c, rows + 1, :n] = m.head.mean(axis=0)
            self.xindex[:, c] = (a, b, m.onset, n)
        if hasattr(self, "ring") and self.ring.shape[1] < RING_BLOCK + self._keep():  # a longer head
            grown = np.zeros((self.n_w, RING_BLOCK + self._keep()))
            grown[:, : self.ring.shape[1]] = self.ring
            self.ring = grown

    def _load_faults(self, s: Scenario):
        """The support faults (faultengine.py), their laws' states and rings carried over a
        change of speed or track."""
        old = getattr(self, "faults", None)
        corrected = s.support_faults or s.support_variability
        self.fault_lags = self.sim.n_lags if corrected else 0
        self.faults = None
        if corrected:
            sim = self.sim
            ring_len = self.ring.shape[1] if hasattr(self, "ring") else RING_BLOCK + self._keep()
            self.faults = faultengine.FaultSet(s, sim.fs, sim.n_lags, ring_len, sim.use_cache, sim.fault_form)
            if old is not None:  # neither can change at run time (timedomain.check_change)
                self.faults.carry_from(old)
        self.fault_events = []

    def _keep(self) -> int:
        """Ring samples beyond the block: the longest head or fault response and a group."""
        return max([self.k, *self.xindex[kernels.X_LEN], getattr(self, "fault_lags", 0)]) + kernels.GROUP

    def sources(self, force: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the trackside sensors see: the wheels' forces and positions, and the support
        faults' correction forces at their supports (faultengine.FaultSet.sources)."""
        return (force, x) if self.faults is None else self.faults.sources(force, x)

    def fixed_sources(self) -> np.ndarray:
        """The track positions of the sources that do not move, last in :meth:`sources`: the
        corrected supports' [m]."""
        return np.zeros(0) if self.faults is None else self.faults.x_m

    def take_events(self) -> list:
        """The ground-truth events of the support faults since the last call."""
        out, self.fault_events = self.fault_events, []
        return out

    def static_start(self, p0: np.ndarray):
        """States of the static equilibrium: an infinite past of constant forces P0 feeds the
        m = 0 poles, ``s = P0 / (1 - a)``; the m >= 1 inputs were zero (the ramp's blend)."""
        poles, groups = self.current
        for q in range(groups.shape[1]):
            sl = slice(groups[kernels.Q_LO, q], groups[kernels.Q_HI, q])
            m0 = poles[kernels.B_SEL, sl] == 0
            lam = poles[kernels.B_L_RE, sl] + 1j * poles[kernels.B_L_IM, sl]
            st = np.where(m0, p0[groups[kernels.Q_SRC, q]] / (1.0 - lam), 0.0)
            poles[kernels.B_S_RE, sl], poles[kernels.B_S_IM, sl] = st.real, st.imag
        self.amp[0, : self.n_w] = p0[:, None]
        self._assemble()

    def change(self, s: Scenario):
        """A new speed or track: the running groups keep decaying without input (the memory of
        the past forces at the old speed; fed from the always-zero source row ``n_w`` of
        ``amp``), new groups take the new inputs. The old ones are dropped once their slowest
        pole has decayed by DECAY_DROP, at an index fixed at the change (so that a run does
        not depend on its chunking)."""
        poles, groups = self.poles.copy(), self.groups.copy()
        groups[kernels.Q_SRC] = self.n_w
        groups[kernels.Q_DELAY] = self.k  # no input: run ahead with the wheels' own tails
        radius = np.abs(poles[kernels.B_L_RE] + 1j * poles[kernels.B_L_IM])
        slowest = radius.max() if radius.size else 0.0
        life = int(np.ceil(np.log(DECAY_DROP) / np.log(slowest))) if 0.0 < slowest < 1.0 else 0
        life = kernels.GROUP * -(-life // kernels.GROUP)  # the kernel runs in whole groups
        self.old = (poles, groups, self.sim._eng_index + life)
        self._load(s)
        self._static_ring()

    def _assemble(self):
        """The groups the kernel runs: the current ones, then those still decaying."""
        poles, groups = self.current
        if self.old is not None:
            old_poles, old_groups, _ = self.old
            old_groups = old_groups.copy()
            old_groups[kernels.Q_LO] += poles.shape[1]
            old_groups[kernels.Q_HI] += poles.shape[1]
            poles = np.concatenate([poles, old_poles], axis=1)
            groups = np.concatenate([groups, old_groups], axis=1)
        self.poles, self.groups = poles, groups

    def _drop_old(self):
        n = self.current[0].shape[1]
        self.current = (self.poles[:, :n].copy(), self.current[1])
        self.old = None
        self._assemble()

    def static_rail(self, p0s) -> np.ndarray:
        self.static_start(np.asarray(p0s, float))
        b, k = self.poles, kernels
        tails = np.zeros(self.n_w)
        for q in range(self.groups.shape[1]):
            sl = slice(self.groups[k.Q_LO, q], self.groups[k.Q_HI, q])
            tails[self.groups[k.Q_RECV, q]] += np.sum(
                b[k.B_W_RE, sl] * b[k.B_S_RE, sl] - b[k.B_W_IM, sl] * b[k.B_S_IM, sl]
            )
        return self.ring[:, 0] + self.carry0 + self.hbar[0] * np.asarray(p0s, float) + tails

    def initial_state(self, state):
        state[:, kernels.S_CARRY] = self.carry0

    def restart(self, wheels, state):
        """Put the rail of ``wheels`` (a whole coupling group, inactive so far) into the static
        equilibrium, as at the start, for the next engine sample: the rings, the carries, the
        input history (P0, blend 0), the poles into them (m = 0 at P0 / (1 - a), phasors from
        the phase history; those of an earlier speed at rest), the support faults' tails into
        them at rest."""
        k = kernels
        h, i_next = self.index[0], self.sim._eng_index
        n_cur = self.current[0].shape[1]
        bk, qx = self.poles, self.groups
        for a in wheels:
            self.ring[a] = 0.0
            self.ring[a, h : h + self.ring0.shape[1]] = self.ring0[a]
            self.amp[0, a], self.amp[1, a] = self.p0[a], 0.0
            state[a, k.S_CARRY] = self.carry0[a]
            if self.faults is not None:  # the faults' tails into it, which its ring held in the table form
                self.faults.arrays.wstate[a] = 0.0
        for q in range(qx.shape[1]):
            if qx[k.Q_RECV, q] not in wheels:
                continue
            sl = slice(qx[k.Q_LO, q], qx[k.Q_HI, q])
            lam = bk[k.B_L_RE, sl] + 1j * bk[k.B_L_IM, sl]
            rest = np.where(bk[k.B_SEL, sl] == 0, self.p0[qx[k.Q_SRC, q]] / (1.0 - lam), 0.0)
            if qx[k.Q_LO, q] >= n_cur:  # a group of an earlier speed: nothing to decay
                rest[:] = 0.0
            bk[k.B_S_RE, sl], bk[k.B_S_IM, sl] = rest.real, rest.imag
            theta = self.theta[(i_next - qx[k.Q_DELAY, q]) % self.hist]
            bk[k.B_PH_RE, sl] = np.cos(bk[k.B_HARM, sl] * theta)
            bk[k.B_PH_IM, sl] = np.sin(bk[k.B_HARM, sl] * theta)

    def banks(self) -> Banks:
        return Banks(self.poles, self.groups, self.amp, self.theta)

    def run(self, model, x, phase_rows, rough, blend, wheels, params, state, out, active) -> int:
        """Step the ``active`` wheels (uint8 per wheel) over the samples of ``blend`` (the
        start-up blend per wheel, (n_w, n)) into ``out`` (force, rail, wheel, delta rows; those
        of inactive wheels are left as they are)."""
        sim = self.sim
        pos = phase_rows * self.rows
        np.minimum(pos, np.nextafter(self.rows, 0.0), out=pos)
        theta = 2.0 * np.pi * phase_rows[0]  # phase of the leading wheelset: the reference
        n = blend.shape[1]
        i0 = sim._eng_index
        lost, done, fault_forces = 0, 0, []
        while done < n:  # split at the index where decaying groups are dropped
            stop = n
            if self.old is not None and i0 + done <= self.old[2] < i0 + n:
                stop = self.old[2] - i0
            if stop > done:
                sl = slice(done, stop)
                # every array C-contiguous, so that the kernel has one specialisation: with a
                # second one (strided rows of a train) in memory, numba's dispatcher may run
                # either for the same call, and their last bits differ
                res = [np.empty((o.shape[0], stop - done)) for o in out]
                if self.faults is not None:
                    xs = x[:, sl]
                    self.fault_events += self.faults.events(i0 + done, xs, sim._speed(sim.scenario) / sim.fs)
                lost += kernels.run_harmonic(
                    model,
                    HarmonicInputs(
                        np.ascontiguousarray(pos[:, sl]),
                        np.ascontiguousarray(rough[:, sl]),
                        np.ascontiguousarray(blend[:, sl]),
                        theta[sl],
                        i0 + done,
                        active,
                    ),
                    HarmonicHead(self.table, self.hbar, self.ring, self.index, self.xtable, self.xindex),
                    self.banks(),
                    wheels,
                    params,
                    state,
                    Outputs(*res),
                    faultengine.NO_FAULTS if self.faults is None else self.faults.for_call(xs),
                )
                rows = slice(None) if active.all() else active != 0
                for o, r in zip(out, res, strict=True):
                    o[rows, sl] = r[rows]
                if self.faults is not None:
                    self.faults.check(i0 + done)
                    fault_forces.append(self.faults.forces)
            done = stop
            if self.old is not None and i0 + done >= self.old[2]:
                self._drop_old()
        if len(fault_forces) > 1:  # the piece's forces, for the sensors (sources)
            self.faults.forces = np.concatenate(fault_forces, axis=2)
        return lost

    def describe(self) -> dict:
        own = self.models[0.0]
        return {
            "engine": "harmonic",
            "head_lags": self.k,
            "head_rows": int(self.rows),
            "fit_lags": self.fit_lags,
            "states": int(self.poles.shape[1]),
            "own_states": own.n_states,
            "harmonics": [int(m) for m in own.harmonics],
            "fit_error_db": own.fit_error_db,
            "coupling_reach_m": "all" if self.sim.coupling_reach is None else self.sim.coupling_reach,
            "coupling_left_out": self.left_out,
            "faults": None if self.faults is None else self.faults.describe(),
            "couplings": {  # by the receiver's position relative to the source [m]
                f"{sep:g}": {
                    "onset_lag": m.onset,
                    "head_lags": int(m.head.shape[1]),
                    "states": m.n_states,
                    "fit_error_db": m.fit_error_db,
                    "dropped_compliance_m_per_n": m.dropped,
                }
                for sep, m in self.models.items()
                if sep != 0.0
            },
        }


def ir_truncation_error(
    scenario: Scenario, fs_hz: float, n_lags: int, f_lo: float, f_hi: float
) -> tuple[float, float]:
    """Largest 1/3-octave band error [dB], and its band centre, of the point receptance of the
    (continuously supported) track when its impulse response is cut after ``n_lags`` samples.
    This measures how long the track's response takes to decay."""
    n = 1 << int(np.ceil(np.log2(max(16 * n_lags, 2.0 * fs_hz))))
    f = np.arange(1, n // 2 + 1) * fs_hz / n
    g = track.receptance(scenario.track, f, 0.0, 0.0, support="continuous")
    h = np.fft.irfft(np.concatenate([[g[0].real], g]), n)
    cut = np.abs(np.fft.rfft(h[:n_lags], n)[1:]) ** 2
    full = np.abs(np.fft.rfft(h[: n // 2], n)[1:]) ** 2  # causal part, untruncated
    centres = spectra.third_octave_centres(f_lo, f_hi)
    err = np.abs(10 * np.log10(spectra.band_power(f, cut, centres) / spectra.band_power(f, full, centres)))
    i = int(np.argmax(err))
    return float(err[i]), float(centres[i])
