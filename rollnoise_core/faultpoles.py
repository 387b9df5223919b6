"""The pole form of the support faults' transfers (docs/engine.md §6, "The pole form"): each
row of ``w2f`` and ``f2w`` (faultengine.py) is an exact head of ``head_lags(fs)`` lags from
lag 0 and, from there on, a tail on poles shared by every row of both tables,

    table[r, j] ~ Re sum_p R_p(r) lam_p^(j - H),   H <= j < n_lags,

the poles fitted on the tails of ``w2f`` (trackside.fit_poles: a matrix pencil, residues by
weighted least squares), ``f2w``'s residues on the same poles. One delay H for every row: the
rows' onsets (0-117 lags at 25.6 kHz) lie inside the head, so the tails need no per-row delay,
and with one pole set the tails' states carry over a change of speed, which changes only
``f2w``'s residues. The kernel (faultkernels.py) keeps a state per fault and pole fed by the
wheels, and one per wheel and pole fed by the faults, and adds their outputs H samples on.
"""

from __future__ import annotations

import numpy as np

from . import cache, greens, trackside

VERSION = 1
HEAD_S = 0.01  # the exact head [s]: 256 lags at 25.6 kHz (then at most a quarter of the lags)
RANK = 64  # of the pole fit: 32 complex poles


def head_lags(fs_hz: float, n_lags: int) -> int:
    """The head's length in samples at ``fs_hz`` for tables of ``n_lags``."""
    return max(4, min(int(round(HEAD_S * fs_hz)), n_lags // 4))


def fit(tr, spec, rows: np.ndarray, f2w: np.ndarray, speed_mps: float, taper_m: float, use_cache=True):
    """The pole form of the tables ``rows`` (``w2f``) and ``f2w`` of (track, spec) at
    ``speed_mps`` [m/s], tapered over their last ``taper_m`` [m] (faultengine.reach_taper), from
    the disk cache when present: ``lam`` (2 S,) and the residues ``w2f_res``, ``f2w_res``
    (n_rows, 2 S) as trackside.fit_poles gives them, and ``error``: the largest |model - table|
    of each relative to its largest value. The poles and ``w2f``'s residues do not depend on the
    speed and are cached without it, so that every speed on a track has the same poles (and a
    change of speed keeps the tails' states, faultengine.FaultSet.carry_from)."""
    hl = head_lags(spec.fs_hz, rows.shape[1])
    text = (
        f"fault-poles v{VERSION}|{hl}|{RANK}|{tr!r}|{spec!r}|{greens.VERSION}"
        f"|{trackside.VERSION}|{trackside.POLE_VERSION}|{taper_m!r}"
    )
    n_rows = rows.shape[0]

    def build_w2f():
        w = trackside.fit_poles(rows, hl, RANK, -1.0, 1)  # every row's head from lag 0
        return {"lam": w["lam"], "res": w["res"], "error": np.array(float(w["error"]))}

    def check_w2f(a):
        return cache.finite(a) and a["lam"].ndim == 1 and a["res"].shape == (n_rows, a["lam"].size)

    w, _ = cache.load_or_build("faultpoles", text, build_w2f, check_w2f, use_cache)

    def build_f2w():
        f = trackside.fit_poles(f2w, hl, RANK, -1.0, 1, lam=w["lam"])
        return {"res": f["res"], "error": np.array(float(f["error"]))}

    def check_f2w(a):
        return cache.finite(a) and a["res"].shape == w["res"].shape

    f, _ = cache.load_or_build("faultpolesf2w", f"{text}|{speed_mps!r}", build_f2w, check_f2w, use_cache)
    return {
        "lam": w["lam"],
        "w2f_res": w["res"],
        "f2w_res": f["res"],
        "error": np.array([float(w["error"]), float(f["error"])]),
    }


def tails(lam: np.ndarray, res: np.ndarray, n: int) -> np.ndarray:
    """The tails of the pole form from the head's end on, ``Re sum_p R_p(r) lam_p^k`` for
    k = 0 .. n - 1 (rows, n): ``lam`` (2 S,) and ``res`` (rows, 2 S) as :func:`fit` gives them
    (real parts, then imaginary parts)."""
    n_s = lam.size // 2
    z = lam[:n_s] + 1j * lam[n_s:]
    r = res[:, :n_s] + 1j * res[:, n_s:]
    return (r @ (z[:, None] ** np.arange(n)[None, :])).real
