"""Fixed sources of the trackside pole form (fixedsources.py): a support's correction force
seen through rows blended once, against the same force fed as a source at a constant
position, blended every sample."""

import numpy as np
import pytest

from rollnoise_core import fixedsources, trackside
from rollnoise_core.scenario import from_parameters
from rollnoise_core.sensors import TracksideSensor

SENSORS = (TracksideSensor("midspan", 30.2475), TracksideSensor("wild", 33.0, (32.8, 33.1)))


def _model(head, base, res_c, pole, n_lags):
    """A row of the pole form at lags 0 .. n_lags - 1: zero, its head, its tail."""
    out = np.zeros(n_lags)
    hl = head.size
    out[base : base + hl] = head
    k = np.arange(n_lags - base - hl)
    out[base + hl :] = (res_c[None, :] * pole[None, :] ** k[:, None]).real.sum(axis=1)
    return out


def test_a_blended_row_is_the_blend_of_its_two_rows():
    """For sources at seats near a midspan and a crib, every lag of the blended row (its head
    from its own onset, its tail on the shifted residues) against the blend of the two table
    rows evaluated whole: within 1e-6 of the table's largest value; a source beyond the
    reach is off the rows."""
    tr = from_parameters("stiff-300").track
    d = tr.spacing_m
    spec = trackside.SensorTableSpec(round(33.0 % d, 9) % d, 12800.0, 768, 15.0)
    fit = trackside.sensor_poles(tr, spec)[0]
    n_s = fit["lam"].size // 2
    pole = fit["lam"][:n_s] + 1j * fit["lam"][n_s:]
    res_c = fit["res"][:, :n_s].astype(float) + 1j * fit["res"][:, n_s:]
    head = fit["head"].astype(float)
    rel0, step, bay = float(fit["rel"][0]), d / spec.phases, int(np.floor(33.0 / d))
    x = np.array([60, 61, 63, 200]) * d  # three within 15 m of the crib at 33 m, one far
    out = fixedsources.blended_rows(
        head, fit["base"], fit["res"], fit["lam"], rel0, step, [bay * spec.phases], x
    )
    big = np.abs(head).max()
    hf = out["hf"]
    assert hf >= head.shape[1] and out["base"][3, 0] == -1
    for f in range(3):
        r = (x[f] - rel0) / step
        b = int(np.floor(r)) - bay * spec.phases
        w = r - np.floor(r)
        want = sum(
            c * _model(head[rr], fit["base"][rr], res_c[rr], pole, 768) for rr, c in ((b, 1 - w), (b + 1, w))
        )
        s = out["base"][f, 0]
        r_f = out["res"][f, 0, :n_s].astype(float) + 1j * out["res"][f, 0, n_s:]
        got = _model(out["head"][f, 0, 3 : 3 + hf].astype(float), s, r_f, pole, 768)
        assert np.abs(got - want).max() < 1e-6 * big, f


@pytest.mark.kernels  # make test also runs it bounds-checked
def test_fixed_sources_match_the_moving_path_and_keep_their_bits_in_any_chunking():
    """Two wheels passing a midspan and a WILD crib with three correction forces at seats
    among them (resting at first, then active): the stage told that they are fixed against
    the stage that blends their rows every sample, within 1e-6 of the largest value of each
    channel; and the same bits whether pushed whole or in chunks of 1, 37, 4096, 5, 1000."""
    s = from_parameters("stiff-300", speed_kmh=200.0)
    d = s.track.spacing_m
    x_f = np.array([58, 60, 61]) * d
    p0 = np.concatenate([np.full(2, 65e3), np.zeros(3)])
    n = 24000
    rng = np.random.default_rng(1)
    force = np.vstack([65e3 + 2e3 * rng.standard_normal((2, n)), 3e3 * rng.standard_normal((3, n))])
    force[2:, :5000] = 0.0  # the faults rest until the wheels come near
    lead = 2.0 + 200 / 3.6 / 25600.0 * np.arange(n)
    pos = np.vstack([lead[None, :] - np.array([[0.0], [2.5]]), np.repeat(x_f[:, None], n, 1)])

    def run(fixed, chunks):
        st = trackside.TracksideStage(s.track, SENSORS, 25600.0, 2, 0.06, 15.0, p0, fixed_x_m=fixed)
        got, i, k = {}, 0, 0
        while i < n:
            m = min(chunks[k % len(chunks)], n - i)
            for name, c in st.push(i, force[:, i : i + m], pos[:, i : i + m]).items():
                got.setdefault(name, []).append(c.data)
            i, k = i + m, k + 1
        return {name: np.concatenate(v, axis=1) for name, v in got.items()}

    fixed = run(x_f, [24000])
    moving = run((), [24000])
    for name, a in fixed.items():
        b = moving[name]
        scale = np.abs(b).max(axis=1, keepdims=True)
        assert np.all(np.abs(a - b) <= 1e-6 * scale), name
    assert np.abs(fixed["wild"][5]).max() > 4e4  # the wheel load saw the wheels
    cut = run(x_f, [1, 37, 4096, 5, 1000])
    for name, a in fixed.items():
        assert np.array_equal(cut[name], a), name
