"""Fixed sources of the trackside sensors' pole form: the correction forces of support faults
and varied supports (docs/engine.md §5.5, §6), which act at fixed track positions.

A moving wheel's row and blend weight change every sample, so the sensor kernel blends two
table rows per sample (tablekernels.scatter_poles). A fixed source's are constant, so for
each source f and point m the blend is done once here:

    g_fm(j) = (1 - w) g_b(j) + w g_{b+1}(j),

b and w the row and weight of the source's position on the point's table (the kernel's own
arithmetic), ``g_r`` row r of the pole model (trackside.fit_poles: zero before its onset
``base[r]``, the exact head for H lags, then ``Re sum_p R_p(r) lam_p^(j - base[r] - H)``). Its
head runs from S = min(base[b], base[b + 1]) for ``HF`` lags, enough to cover both rows'
heads, and its tail from S + HF on the same poles:

    R_fm = (1 - w) R(b) lam^(S + HF - base[b] - H) + w R(b + 1) lam^(S + HF - base[b + 1] - H),

the same model, so only the rounding differs from the per-sample blend. A source off a point's
rows gets ``base`` -1 (it contributes nothing there, as a wheel off the rows)."""

from __future__ import annotations

import numpy as np


def blended_rows(head, base, res, lam, rel0: float, step: float, bay_rows, x_m) -> dict:
    """Every (fixed source, point) pair's row, per the module docstring.

    head (n_rows, H) and res (n_rows, 2 S) as trackside.fit_poles returns them (res: the real
    parts, then the imaginary parts), already tapered; lam (2 S,) likewise; rel0 and step: the
    table's first source position and row spacing [m] relative to a point's bay; bay_rows (P,)
    the points' row offsets; x_m (F,) the sources' track positions [m].

    Returns ``head`` (F, P, HF + 6) float32 (three zero columns, the HF lags, three zero
    columns), ``base`` (F, P) int64 (S, or -1), ``res`` (F, P, 2 S) float32 (as res above) and
    ``hf``. For F = 0 the arrays have a zero first axis (one kernel signature)."""
    head = np.asarray(head, float)
    base = np.asarray(base, np.int64)
    n_rows, hl = head.shape
    n_s = lam.size // 2
    pole = lam[:n_s] + 1j * lam[n_s:]
    r_c = res[:, :n_s] + 1j * res[:, n_s:]
    x_m = np.asarray(x_m, float)
    n_f, n_p = x_m.size, len(bay_rows)
    hf = hl + int(np.abs(np.diff(base)).max(initial=0))
    out_head = np.zeros((n_f, n_p, hf + 6), np.float32)
    out_base = np.full((n_f, n_p), -1, np.int64)
    out_res = np.zeros((n_f, n_p, 2 * n_s), np.float32)
    lags = np.arange(hf)
    for f, x in enumerate(x_m):
        r = (x - rel0) / step  # as tablekernels._group_position
        b0 = np.floor(r)
        w = r - b0
        for m, bay in enumerate(bay_rows):
            b = int(b0) - int(bay)
            if not 0 <= b < n_rows - 1:
                continue
            s = int(min(base[b], base[b + 1]))
            row = np.zeros(hf)
            tail = np.zeros(n_s, complex)
            for rr, c in ((b, 1.0 - w), (b + 1, w)):
                j = s + lags - base[rr]  # lag within the row's head from its onset
                own = (j >= 0) & (j < hl)
                row[own] += c * head[rr, j[own]]
                late = j >= hl
                if late.any():
                    k = j[late] - hl
                    row[late] += c * (r_c[rr][None, :] * pole[None, :] ** k[:, None]).real.sum(axis=1)
                tail += c * r_c[rr] * pole ** (s + hf - base[rr] - hl)
            out_head[f, m, 3 : 3 + hf] = row
            out_base[f, m] = s
            out_res[f, m] = np.concatenate([tail.real, tail.imag])
    return {"head": out_head, "base": out_base, "res": out_res, "hf": hf}
