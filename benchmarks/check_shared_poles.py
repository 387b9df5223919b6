"""Could the couplings between wheelsets share their source's poles (docs/engine.md §4.6)?

A MIMO form of the coupling tails would update one set of states per source wheelset and let
every receiver read it with its own residues. That pays only if few poles serve the
contact's own tail and every coupling's. For a coach at 200 km/h (25.6 kHz, the engine's own
rail models), each coupling's tail (from its split lag, every harmonic the fit keeps) is
refitted by weighted least squares on its residues alone, over the poles of one harmonic:

* of the contact's own model (the states a source has anyway);
* of every model of the coach (the union: an upper bound on what a joint fit would need).

Printed: the fit error in dB as the fit measures it (railfit module docstring: relative to R,
20 Hz to 0.4 fs) against the tolerance, and the state counts.

Run: python benchmarks/check_shared_poles.py [case ...]   (default: stiff-300 soft-300)
"""

from __future__ import annotations

import sys

import numpy as np

from rollnoise_core import greens, railfit, train
from rollnoise_core.scenario import from_parameters
from rollnoise_core.timedomain import Simulator

FS = 25600.0


def residue_fit_db(seq, poles, ref_at, fs) -> float:
    """Fit error [dB] of ``seq`` (a tail's values at i = 1, 2, ...) by ``sum_p r_p a_p^(i-1)``
    over ``poles`` (complex residues, least squares weighted by 1 / R, as railfit fits)."""
    idx, _, z, band = railfit._fit_grid(fs, two_sided=True)
    data = railfit._dtft(seq, 1, idx)
    ref = ref_at(idx)
    phi = 1.0 / (z[:, None] - poles[None, :])
    res = np.linalg.lstsq(phi / ref[:, None], data / ref, rcond=None)[0]
    return float(20 * np.log10(1 + (np.abs(phi @ res - data) / ref)[band].max()))


def both_signs(poles, m):
    """The m = 0 model stores one pole of each conjugate pair: both, for a complex fit."""
    return np.concatenate([poles, np.conj(poles[np.abs(poles.imag) > 0])]) if m == 0 else poles


def main(cases):
    for case in cases:
        s = from_parameters(case, speed_kmh=200.0)
        s = s.replace(train=train.preset("coach", s.wheel))
        models = Simulator(s, fs_hz=FS, seed=0)._rail.models
        own = models[0.0]
        fs, tol = own.spec.fs_hz, own.spec.tol_db
        _, _, ref_at = railfit.reference(s.track, own.spec)
        harmonics = np.unique(np.concatenate([x.harmonic for x in models.values()]))
        every = {m: np.concatenate([x.pole[x.harmonic == m] for x in models.values()]) for m in harmonics}
        union = sum(v.size for v in every.values())
        print(f"{case}, coach at 200 km/h: the contact's own model {own.n_states} states; the union of "
              f"the {len(models)} models {union}; tolerance {tol:g} dB")  # fmt: skip
        for sep, model in sorted(models.items()):
            if sep == 0.0:
                continue
            tab, _ = greens.moving_table(s.track, model.spec.table(model.spec.fit_lags, model.spec.fit_bins))
            c = railfit._harmonics(tab)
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


if __name__ == "__main__":
    main(sys.argv[1:] or ["stiff-300", "soft-300"])
