"""Support faults (supportfaults.py) in the harmonic engine: the tables, laws and states that
faultkernels.py runs, and the ground truth (docs/engine.md §6).

The periodic track's displacement response at a faulted support is a trackside sensor table
(trackside.sensor_table) at the engine rate, over FAULT_REACH_M on each side and the engine
tables' impulse-response length: ``w2f``; ``f2w`` is the same read along a moving receiver's
path (reciprocity, :func:`along_path`), ``ff`` its rows at the other faults. Ground truth:
one event per wheelset passing each fault, at the engine sample nearest to the wheelset's
centre being over the support (``GroundTruthEvent.defect``: the index in
``Scenario.support_faults``). A varied support (variability.py) and each support of a stiffness
step are run as faults whose faulted law is the support with its factors: linear correction
points (a step's events are at its x_m, none for variability).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from . import faultkernels as fk
from . import faultpoles, supportloop, trackside, validate
from . import supports as sp
from .defects import GroundTruthEvent
from .supportfaults import (
    FAULT_REACH_M,
    StiffnessStep,
    VoidedSleeper,
    correction_supports,
    positions,
    support_factors,
)

REST_S = 0.25  # the faults rest once no wheel has been within their reach for this long [s]
DIVERGED_LOADS = 10.0  # a correction force above this many times the train's weight diverged
TAPER_M = 2.0  # the last metres of the reach over which the transfers taper to zero [m]
FORMS = ("poles", "table")  # of the wheels' transfers to and from the faults (FaultSet)
DEFAULT_FORM = "poles"


def reach_taper(rel_m: np.ndarray) -> np.ndarray:
    """1 within FAULT_REACH_M - TAPER_M of the fault, falling as cos^2 to 0 at FAULT_REACH_M
    (and beyond): a wheel comes into a fault's reach and leaves it without a step in what it
    feeds and feels (the rows at the reach hold up to 0.1 of the peak, the far waves)."""
    return trackside.reach_taper(rel_m, FAULT_REACH_M, TAPER_M)


def support_law(tr, dt: float, kind: int = sp.NORMAL, gap_m: float = 0.0, factors=(1.0, 1.0, 1.0)):
    """Parameters (supports.N_LW,), pad arms and ballast arms (2, n each) of one support of
    the track ``tr`` for step dt [s] (supports.py); ``factors`` scale its pad stiffness, its
    ballast stiffness and its sleeper mass (variability.py: the whole K(f) of each)."""
    f_pad, f_bal, f_mass = factors
    kp0, kp, fp = tr.pad.arms(tr.damping)
    slab = tr.form == "slab"
    kb0, kb, fb = (0.0, np.zeros(0), np.zeros(0)) if slab else tr.ballast.arms(tr.damping)
    law = np.zeros(sp.N_LW)
    law[sp.LW_MASS] = 0.0 if slab else tr.sleeper.mass_kg * f_mass
    law[sp.LW_KP0], law[sp.LW_KB0] = kp0 * f_pad, kb0 * f_bal
    law[sp.LW_GAP], law[sp.LW_KIND] = gap_m, kind
    return law, sp.element_arms(kp * f_pad, fp, dt), sp.element_arms(kb * f_bal, fb, dt)


def _parameters(fault, x_m: float) -> dict:
    return {"type": fault.type, **asdict(fault), "x_m": float(x_m)}


def _laws(s, supports, factors, dt):
    """Per corrected support, rows (healthy, faulted or varied: ``factors``, as
    supportfaults.support_factors) of supports.support_law, arms padded to one length."""
    tr = s.track
    faults = {int(f.support): f for f in s.support_faults if not isinstance(f, StiffnessStep)}
    rows = []
    for n in supports:
        f = faults.get(n)
        kind = sp.NORMAL if f is None else sp.ONE_SIDED if isinstance(f, VoidedSleeper) else sp.NONE
        law = support_law(tr, dt, kind, getattr(f, "gap_m", 0.0), factors.get(n, (1.0, 1.0, 1.0)))
        rows.append((support_law(tr, dt), law))
    n_p = max(r[i][1].shape[1] for r in rows for i in range(2))
    n_b = max(r[i][2].shape[1] for r in rows for i in range(2))
    law = np.array([[r[i][0] for i in range(2)] for r in rows])
    pad = np.zeros((len(rows), 2, 2, n_p))
    bal = np.zeros((len(rows), 2, 2, n_b))
    state = np.zeros((len(rows), 2, sp.N_ST + n_p + n_b))
    for k, r in enumerate(rows):
        for i in range(2):
            pad[k, i, :, : r[i][1].shape[1]] = r[i][1]
            bal[k, i, :, : r[i][2].shape[1]] = r[i][2]
            state[k, i] = sp.rest_state(n_p, n_b, int(law[k, i, sp.LW_KIND]))
    return law, pad, bal, state


def along_path(rows: np.ndarray, step_m: float, speed_mps: float, fs_hz: float) -> np.ndarray:
    """``out[r, j] = rows(x_r + v j / fs, j)``: the response j samples on at the position a
    receiver starting at row r reaches (linear in the row position; 0 beyond the last row)."""
    n_rows, n_lags = rows.shape
    out = np.zeros_like(rows)
    pos = np.arange(n_rows)[:, None] + (speed_mps / fs_hz / step_m) * np.arange(n_lags)[None, :]
    b = np.floor(pos).astype(np.int64)
    w = pos - b
    inside = b < n_rows - 1
    lags = np.broadcast_to(np.arange(n_lags), pos.shape)
    bi = np.where(inside, b, 0)
    out[inside] = ((1.0 - w) * rows[bi, lags] + w * rows[np.minimum(bi + 1, n_rows - 1), lags])[inside]
    return out


NO_FAULTS = fk.FaultArrays(
    *(np.zeros((0, 1, 1)),) * 3,
    np.zeros(0),
    np.ones(1),
    np.zeros((0, 2, sp.N_LW)),
    *(np.zeros((0, 2, 2, 1)),) * 2,
    np.zeros((0, 2, sp.N_ST + 2)),
    np.zeros((0, 1)),
    np.zeros(0),
    np.zeros((0, fk.N_C)),
    np.zeros((3, 0, 0, fk.GROUP), np.int64),
    np.zeros((5, 0, 0, fk.GROUP)),
    np.array([1.0, -np.inf, 0.0]),
    np.zeros((0, 0)),
    np.zeros((2, 0, 0)),
    1.0,
    np.zeros((0, 0), np.bool_),
    np.zeros((0, 1)),
    np.zeros((0, fk.GROUP + 1)),
    np.zeros((2, 0, 0)),
    np.zeros((2, 0, 0)),
    np.zeros((0, fk.GROUP)),
    np.zeros(0),
    *(np.zeros((0, 0)),) * 4,
    *(np.zeros((0, fk.GROUP, 0)),) * 2,
    np.zeros((0, 0, 0)),
    *(np.zeros((0, 0)),) * 2,
    np.zeros((0, fk.GROUP, 0)),
)  # the kernel's argument without faults


def separation_rows(rows: np.ndarray, rel: np.ndarray, step_m: float, spacing_m: float, n_sep: int):
    """The periodic track's displacement response at a seat after an impulse at the seat s
    supports away, for s = 0 .. n_sep - 1 (n_sep, n_lags): the table's rows at +-s spacings,
    averaged (they agree to the build's rounding, 1e-10 of the largest: the track is
    symmetric about a seat); zero beyond the table."""
    out = np.zeros((n_sep, rows.shape[1]))
    for s in range(n_sep):
        picked = []
        for x in (s * spacing_m, -s * spacing_m):
            r = int(round((x - rel[0]) / step_m))
            if 0 <= r < rel.size:
                picked.append(rows[r])
        if picked:
            out[s] = sum(picked) / len(picked)
    return out


def spatial_form(sep: np.ndarray, index: np.ndarray):
    """The spatial form of the faults' effect on each other (faultkernels.py, module
    docstring): supports at the integer positions ``index`` (from 0), the symmetric Toeplitz
    matrix of ``sep`` (separation_rows; separations beyond its rows are zero) embedded in a
    circulant of N = span + s_max supports (s_max the farthest separation with a non-zero
    row), which makes the product with any force vector the Toeplitz one exactly; its real
    eigenvalues per lag ``chat`` (n_b, n_lags), ``n_b = N // 2 + 1``, the forward DFT ``fwd``
    (2, n_b, n_f: cos, -sin) and the inverse ``inv`` (2, n_f, n_b: c_k cos / N, -c_k sin / N,
    c_k = 2 but for k = 0 and N / 2)."""
    span = int(index.max()) + 1
    nonzero = np.flatnonzero(np.abs(sep[:span]).max(axis=1) > 0.0)  # rows beyond sep: zero
    s_max = int(nonzero.max()) if nonzero.size else 0
    n = span + s_max
    k = np.arange(n // 2 + 1)
    theta = 2.0 * np.pi / n
    s = np.arange(s_max + 1)
    weight = np.where(s == 0, 1.0, 2.0)
    chat = (np.cos(theta * np.outer(k, s)) * weight) @ sep[: s_max + 1]
    arg = theta * np.outer(k, index)
    fwd = np.stack([np.cos(arg), -np.sin(arg)])
    c = np.where((k == 0) | (2 * k == n), 1.0, 2.0) / n
    inv = np.stack([(np.cos(arg) * c[:, None]).T, (-np.sin(arg) * c[:, None]).T])
    return chat, fwd, np.ascontiguousarray(inv)  # stacked transposes: not C-ordered


def ff_form(n_bins: int, n_near: int) -> str:
    """``spatial`` where it is cheaper than the direct pairs, else ``direct``. A bin costs 2
    multiply-adds per lag against a pair's 1, and the forces' transform and its inverse each
    sample: three voided sleepers in a row (3 bins, 9 pairs) ran 3 % slower spatial, 20 varied
    supports (20 bins, 400 pairs) 34 % faster (docs/engine.md §6)."""
    return "spatial" if 3 * n_bins < n_near else "direct"


class FaultSet:
    """The support faults of a scenario, as the harmonic engine runs them (module docstring).

    ``ring_len``: the length of the wheels' rings, which the faults' rings share. The faults'
    effect on each other goes the cheaper way (:func:`ff_form`; the two agree to rounding:
    tests/test_faultengine.py). ``form``: the wheels' transfers to and from the faults,
    ``poles`` (exact heads and a pole tail, faultpoles.py) or ``table`` (the whole tables, the
    reference); None: DEFAULT_FORM."""

    def __init__(
        self,
        scenario,
        fs_hz: float,
        n_lags: int,
        ring_len: int,
        use_cache: bool = True,
        form: str | None = None,
    ):
        s = scenario
        self.faults, self.fs = s.support_faults, fs_hz
        tr = s.track
        d = tr.spacing_m
        self.supports = correction_supports(s)  # the faulted ones first, then stepped and varied
        self.x_m = np.array(self.supports, float) * d
        self.fault_x_m = positions(self.faults, d)  # where each fault's events are
        self.force_bound_n = DIVERGED_LOADS * sum(w.preload_n for w in s.wheelsets)
        factors = support_factors(s)
        self.max_factor = max((max(f) for f in factors.values()), default=1.0)
        spec = trackside.SensorTableSpec(0.0, fs_hz, n_lags, FAULT_REACH_M)
        table, self.cache_info = trackside.sensor_table(tr, spec, use_cache=use_cache)
        rows, rel = table["rows"], table["rel"]
        weight = reach_taper(rel)
        self.truncation = trackside.truncation(rows, weight)  # where the taper starts
        rows = rows * weight[:, None]
        step = d / spec.phases
        speed = s.speed_mps if s.kinematics == "moving" else 0.0
        n_f = len(self.supports)
        f2w = along_path(rows, step, speed, fs_hz)
        index = np.array(self.supports) - min(self.supports)
        n_sep = min(int(index.max()) + 1, int(max(-rel[0], rel[-1]) / d) + 2)  # then zero rows
        sep = np.vstack([separation_rows(rows, rel, step, d, n_sep), np.zeros((1, n_lags))])
        n_rows, n_w = rows.shape[0], len(s.wheelsets)
        self.form = DEFAULT_FORM if form is None else validate.choice("fault_form", form, FORMS)
        heads, lam, res, sres = n_lags, np.zeros(0), np.zeros((2, n_rows + 2, 0)), np.zeros((n_sep + 1, 0))
        self.pole_error = None
        if self.form == "poles":
            fit = faultpoles.fit(tr, spec, rows, f2w, speed, TAPER_M, use_cache)
            heads = faultpoles.head_lags(fs_hz, n_lags)
            lam = trackside.four_lanes(np.asarray(fit["lam"], float))
            res = np.zeros((2, n_rows + 2, lam.size))  # + zero rows
            res[0, :n_rows] = trackside.four_lanes(np.asarray(fit["w2f_res"], float))
            res[1, :n_rows] = trackside.four_lanes(np.asarray(fit["f2w_res"], float))
            self.pole_error = tuple(float(e) for e in fit["error"])
            # the faults on each other: the separation rows' heads, and their tails on the same
            # poles, the residues averaged as the rows are; ``sep`` becomes the model that runs
            sres = separation_rows(np.asarray(fit["w2f_res"], float), rel, step, d, n_sep)
            sres = np.vstack([sres, np.zeros((1, sres.shape[1]))])
            sep[:, heads:] = faultpoles.tails(np.asarray(fit["lam"], float), sres, n_lags - heads)
            sres = trackside.four_lanes(sres)
        apart = np.minimum(np.abs(index[:, None] - index[None, :]), n_sep)  # separations, then zero rows
        ff = sep[apart]  # at x_g after x_a
        near = np.abs(ff).max(axis=2) > 0.0  # pairs within the reach (the others: zero rows)
        chat, fwd, inv = spatial_form(np.hstack([sep[:, :heads], sres]), index)
        chat, cres = chat[:, :heads], chat[:, heads:]  # the bins' heads, and their tails' residues
        self.ff_form = ff_form(chat.shape[0], int(near.sum()))
        if self.ff_form == "direct":
            chat, fwd, inv, cres = chat[:0], fwd[:, :0], inv[:, :, :0], cres[:0]
        else:
            near = np.zeros_like(near)
        law, pad, bal, state = _laws(s, self.supports, factors, 1.0 / fs_hz)
        self.unstable_poles = supportloop.unstable_poles(ff, law, pad, bal, 1.0 / fs_hz)
        if self.unstable_poles:
            raise ValueError(
                f"support corrections: {n_f} corrected supports with stiffness factors up to "
                f"{self.max_factor:.3g} make the engine's correction loop unstable on this track "
                f"({self.unstable_poles} pole(s) outside the unit circle; docs/engine.md §6, "
                "Stability); use smaller factors, or a higher fs_hz (51200 Hz raises the limit)"
            )
        # every support sits at bay phase 0, so all share one w2f and one f2w table (the
        # kernels read row 0 of their first axis)
        tables = np.zeros((2, 1, n_rows + 2, heads + fk.GROUP))  # + zero rows and lags
        tables[0, 0, :n_rows, :heads] = rows[:, :heads]
        tables[1, 0, :n_rows, :heads] = f2w[:, :heads]
        # + zero rows and lags; the spatial form reads only lag 0 (each support's own response)
        kept = heads if self.ff_form == "direct" else 1
        ff_padded = np.zeros((n_f, n_f + 2, kept + fk.GROUP))
        ff_padded[:, :n_f, :kept] = ff[:, :, :kept]
        ff_res = np.zeros((n_f, n_f + 2, lam.size))  # the direct pairs' tails (pole form)
        ff_res[:, :n_f] = sres[apart] * near[..., None]
        rec_rows = np.zeros((3, n_f, max(n_w, n_f), fk.GROUP), np.int64)
        rec_wts = np.zeros((5, n_f, max(n_w, n_f), fk.GROUP))
        fk.reset(rec_rows, rec_wts, n_rows, n_f)
        self.arrays = fk.FaultArrays(
            tables[0],
            tables[1],
            ff_padded,
            self.x_m + rel[0],
            np.array([step]),
            law,
            pad,
            bal,
            state,
            np.zeros((n_f, ring_len)),
            np.zeros(n_f),
            np.zeros((n_f, fk.N_C)),
            rec_rows,
            rec_wts,
            np.array([1.0, -np.inf, round(REST_S * fs_hz)]),
            np.zeros((0, 0)),
            np.zeros((2, n_f, 0)),
            1.0 / fs_hz,
            near,
            np.zeros((2 * chat.shape[0], ring_len)),
            np.pad(chat, ((0, 0), (0, fk.GROUP))),
            fwd,
            inv,
            np.zeros((2 * chat.shape[0], fk.GROUP)),
            lam,
            res[0],
            res[1],
            np.zeros((n_f, lam.size)),
            np.zeros((n_w, lam.size)),
            np.zeros((n_f, fk.GROUP, lam.size)),
            np.zeros((n_w, fk.GROUP, lam.size)),
            ff_res,
            np.ascontiguousarray(cres),
            np.zeros((2 * chat.shape[0], lam.size)),
            np.zeros((2 * chat.shape[0], fk.GROUP, lam.size)),
        )
        off = [abs(ff[a, g, 0]) / abs(ff[a, a, 0]) for a in range(n_f) for g in range(n_f) if g != a]
        self.cross_lag0 = max(off, default=0.0)  # left out of the same-sample solve (faultkernels)
        # of the last piece the engine ran [N]: the correction forces Phi on the rail, the faulted
        # supports' forces R_f
        self.forces = np.zeros((2, n_f, 0))

    def __len__(self) -> int:
        return len(self.supports)

    def carry_from(self, old: FaultSet) -> None:
        """Keep the supports' states, the rings, the tails' states (the same poles: a change of
        speed changes only ``f2w``'s residues) and the rest mode of ``old`` (a change of speed)."""
        rings = {}
        for name in ("ring", "sring"):  # the same form: it depends on the supports and the reach
            rings[name] = np.zeros_like(getattr(self.arrays, name))
            kept = getattr(old.arrays, name)
            n = min(rings[name].shape[1], kept.shape[1])
            rings[name][:, :n] = kept[:, :n]
        if np.array_equal(self.arrays.lam, old.arrays.lam):
            rings |= {"fstate": old.arrays.fstate, "wstate": old.arrays.wstate, "bstate": old.arrays.bstate}
        self.arrays = self.arrays._replace(**rings, state=old.arrays.state, mode=old.arrays.mode)

    def for_call(self, x: np.ndarray) -> fk.FaultArrays:
        """The arrays for one kernel call over wheel positions ``x`` (n_w, n) [m]."""
        self.forces = np.zeros((2, len(self), x.shape[1]))
        return self.arrays._replace(x=np.ascontiguousarray(x), out=self.forces)

    def check(self, i0: int) -> None:
        """A one-line error if the last call's correction forces (from sample ``i0``) diverged:
        non-finite, or above DIVERGED_LOADS times the train's weight on one support. Many
        strongly stiffened supports can make the discrete correction loop unstable
        (docs/engine.md §6, "Stability"); no output is written from a diverged run."""
        phi = self.forces[0]
        bad = ~(np.abs(phi) <= self.force_bound_n)
        if bad.any():
            f, j = np.unravel_index(np.argmax(bad), bad.shape)
            raise ValueError(
                f"support corrections diverged at sample {i0 + j} (support {self.supports[f]}): "
                f"{len(self.supports)} corrected supports with stiffness factors up to "
                f"{self.max_factor:.3g} are beyond what the engine keeps stable on this track "
                "(docs/engine.md §6, Stability); use smaller factors or fewer supports"
            )

    def sources(self, force: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The wheels' forces and positions (n_w, n) with the faults' correction forces at
        their supports below: what the trackside sensors see."""
        n = force.shape[1]
        return np.vstack([force, self.forces[0]]), np.vstack([x, np.repeat(self.x_m[:, None], n, 1)])

    def events(self, i0: int, x: np.ndarray, step_m: float) -> list[GroundTruthEvent]:
        """A wheelset over a fault within engine samples i0 .. i0 + n - 1 (x: (n_w, n)
        positions [m]; step_m the distance per sample): one event per passage."""
        out = []
        half = 0.5 * abs(step_m)
        for k, (f, xf) in enumerate(zip(self.faults, self.fault_x_m, strict=True)):
            hit = (x >= xf - half) & (x < xf + half)
            for a, j in zip(*np.nonzero(hit), strict=True):
                n = i0 + int(j)
                params = _parameters(f, xf)
                out.append(
                    GroundTruthEvent(f.type, int(a), n, n / self.fs, float(x[a, j]), k, params, self.fs)
                )
        return sorted(out, key=lambda e: (e.sample_index, e.wheelset))

    def describe(self) -> dict:
        return {
            "support_faults": [_parameters(f, x) for f, x in zip(self.faults, self.fault_x_m, strict=True)],
            "corrected_supports": len(self.supports),
            "fault_reach_m": FAULT_REACH_M,
            "fault_truncation": self.truncation,
            "fault_cross_lag0": self.cross_lag0,
            "faults_on_each_other": self.ff_form,
            "wheels_to_faults": self.form,
            "pole_fit_error": self.pole_error,
        }
