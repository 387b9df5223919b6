"""Could the couplings between wheelsets share their source's poles (docs/engine.md §4.6)?

A MIMO form of the coupling tails would update one set of states per source wheelset and let
every receiver read it with its own residues. That pays only if few poles serve the
contact's own tail and every coupling's. For a coach at 200 km/h (25.6 kHz, the engine's own
rail models), each coupling's tail (from its split lag, every harmonic the fit keeps) is
refitted by weighted least squares on its residues alone, over the poles of one harmonic:

* of the contact's own model (the states a source has anyway);
* of every model of the coach (the union: an upper bound on what a joint fit would need);
* of a joint fit: vector fitting with poles common to the contact's own tail and every
  coupling's (the pole relocation solved over all responses at once), per harmonic the fewest
  of COUNTS whose every response is within the tolerance.

Printed: the fit error in dB as the fit measures it (railfit module docstring: relative to R,
20 Hz to 0.4 fs) against the tolerance, and the state counts. The joint fit is complex for
every harmonic (its m = 0 poles are not held in conjugate pairs): half its m = 0 count is
the states of a real fit, as the models store them.

Then what a shared state would cost: ns per pole of the engine's own pole update
(kernels._group: input, state, readout, phasor) and of one more readout with another
receiver's residues, one core, the least of seven runs.

Run: python benchmarks/check_shared_poles.py [case ...]   (default: stiff-300 soft-300)
"""

from __future__ import annotations

import sys
import time

import numpy as np
from numba import njit, uint64

from rollnoise_core import greens, kernels, railfit, train, vectfit
from rollnoise_core.scenario import from_parameters
from rollnoise_core.timedomain import Simulator

FS = 25600.0
COUNTS = (1, 2, 3, 4, 6, 8, 10, 12, 14, 16, 20, 24, 28, 32, 40, 48, 56, 64, 72, 80, 96, 128, 160)
N_ITER = 10


def residue_fit_db(seq, poles, ref_at, fs) -> float:
    """Fit error [dB] of ``seq`` (a tail's values at i = 1, 2, ...) by ``sum_p r_p a_p^(i-1)``
    over ``poles`` (complex residues, least squares weighted by 1 / R, as railfit fits)."""
    idx, _, z, band = railfit._fit_grid(fs, two_sided=True)
    data = railfit._dtft(seq, 1, idx)
    ref = ref_at(idx)
    phi = 1.0 / (z[:, None] - poles[None, :])
    res = np.linalg.lstsq(phi / ref[:, None], data / ref, rcond=None)[0]
    return float(20 * np.log10(1 + (np.abs(phi @ res - data) / ref)[band].max()))


def relocate_common(z, datas, w, poles):
    """One vector-fitting step for responses ``datas`` sharing their poles: each response's
    residues are projected out (QR), and the scaling function is fitted to all at once."""
    phi = 1.0 / (z[:, None] - poles[None, :])
    n = poles.size
    blocks, rhs = [], []
    for d in datas:
        q, r = np.linalg.qr(np.concatenate([phi, -d[:, None] * phi], axis=1) * w[:, None])
        blocks.append(r[n:, n:])
        rhs.append((q.T.conj() @ (d * w))[n:])
    c = np.linalg.lstsq(np.vstack(blocks), np.concatenate(rhs), rcond=None)[0]
    return vectfit._stabilise(np.linalg.eigvals(np.diag(poles) - np.outer(np.ones(n), c)))


def joint_fit(seqs, ref_at, fs, tol) -> tuple[int, float]:
    """The fewest common poles (of COUNTS) that fit every sequence of ``seqs`` within ``tol``
    dB, and the worst error then; (0, inf) when none does."""
    idx, _, z, band = railfit._fit_grid(fs, two_sided=True)
    ref = ref_at(idx)
    datas = [railfit._dtft(seq, 1, idx) for seq in seqs]
    for n in COUNTS:
        poles = vectfit.starting_poles(n, 2 * np.pi * 5.0 / fs, 2 * np.pi * railfit.FIT_F_HI, False)
        for _ in range(N_ITER):
            poles = relocate_common(z, datas, 1.0 / ref, poles)
        worst = max(residue_fit_db(seq, poles, ref_at, fs) for seq in seqs)
        if worst < tol:
            return n, worst
    return 0, np.inf


def both_signs(poles, m):
    """The m = 0 model stores one pole of each conjugate pair: both, for a complex fit."""
    return np.concatenate([poles, np.conj(poles[np.abs(poles.imag) > 0])]) if m == 0 else poles


@njit(cache=False, fastmath={"contract", "reassoc"})  # as run_harmonic, into which _group inlines
def _updates(bk, n, steps):
    tot = 0.0
    for _ in range(steps):
        tot += kernels._group(bk, 0, n, 1.0, 2.0)
    return tot


@njit(cache=False, fastmath={"contract", "reassoc"})
def _readouts(bk, w, n, steps):
    tot = 0.0
    for _ in range(steps):
        acc = 0.0
        for p in range(uint64(n)):
            acc += w[0, p] * bk[kernels.B_S_RE, p] - w[1, p] * bk[kernels.B_S_IM, p]
        tot += acc
    return tot


def state_costs(n_poles=(30, 52, 81), steps=200_000):
    """ns per pole of an update (with its own readout) and of an extra readout."""
    rng = np.random.default_rng(0)
    for n in n_poles:
        bk = np.zeros((kernels.N_B, n))
        bk[kernels.B_L_RE], bk[kernels.B_RT_RE], bk[kernels.B_SEL] = 0.99, 1.0, 1.0
        bk[kernels.B_W_RE], bk[kernels.B_PH_RE] = rng.standard_normal(n), 1.0
        w = rng.standard_normal((2, n))
        _updates(bk, n, 10), _readouts(bk, w, n, 10)
        best = [np.inf, np.inf]
        for _ in range(7):
            for i, (kernel, args) in enumerate(((_updates, (bk, n, steps)), (_readouts, (bk, w, n, steps)))):
                t0 = time.perf_counter()
                kernel(*args)
                best[i] = min(best[i], (time.perf_counter() - t0) / steps / n * 1e9)
        print(f"  {n} poles: update {best[0]:.3f} ns per pole, an extra readout {best[1]:.3f} ns")


def main(cases):
    for case in cases:
        s = from_parameters(case, speed_kmh=200.0)
        s = s.replace(train=train.preset("coach", s.wheel))
        models = Simulator(s, fs_hz=FS, seed=0)._rail.models
        own = models[0.0]
        fs, tol = own.spec.fs_hz, own.spec.tol_db
        c_own, _, ref_at = railfit.reference(s.track, own.spec)
        harmonics = np.unique(np.concatenate([x.harmonic for x in models.values()]))
        every = {m: np.concatenate([x.pole[x.harmonic == m] for x in models.values()]) for m in harmonics}
        union = sum(v.size for v in every.values())
        print(f"{case}, coach at 200 km/h: the contact's own model {own.n_states} states; the union of "
              f"the {len(models)} models {union}; tolerance {tol:g} dB")  # fmt: skip
        tables = {0.0: c_own}
        for sep, model in sorted(models.items()):
            if sep == 0.0:
                continue
            tab, _ = greens.moving_table(s.track, model.spec.table(model.spec.fit_lags, model.spec.fit_bins))
            c = tables[sep] = railfit._harmonics(tab)
            k = model.tail_lag
            worst_own = worst_all = 0.0
            missing = []  # harmonics the coupling keeps and the contact's own model has no poles for
            for m in np.unique(model.harmonic):
                seq = c[m, k:] if m else c[0, k:].real
                worst_all = max(worst_all, residue_fit_db(seq, both_signs(every[m], m), ref_at, fs))
                own_poles = both_signs(own.pole[own.harmonic == m], m)
                if own_poles.size:
                    worst_own = max(worst_own, residue_fit_db(seq, own_poles, ref_at, fs))
                else:
                    missing.append(int(m))
            none = f" (and none at harmonic {', '.join(map(str, missing))})" if missing else ""
            print(f"  {sep:+6.1f} m (tail from lag {k}, {model.n_states} states of its own): "
                  f"own poles {worst_own:.3f} dB{none}, every model's {worst_all:.3f} dB")  # fmt: skip
        counts, worst = {}, 0.0
        for m in harmonics:
            seqs = []
            for x in models.values():
                if m in x.harmonic:
                    c, k = tables[x.spec.offset_m], x.tail_lag
                    seqs.append(c[m, k:] if m else c[0, k:].real)
            counts[int(m)], err = joint_fit(seqs, ref_at, fs, tol)
            worst = max(worst, err)
        states = sum(counts.values()) - counts.get(0, 0) / 2
        print(f"  joint fit: {states:g} states (complex poles per harmonic {counts}), worst {worst:.3f} dB")


if __name__ == "__main__":
    main(sys.argv[1:] or ["stiff-300", "soft-300"])
    print("The cost of a state, one core:")
    state_costs()
