"""The moving-point Green's function table of the track."""

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import greens, track


@pytest.mark.parametrize("support", ["continuous", "discrete"])
def test_moving_table_tends_to_the_stationary_impulse_response(support):
    tr = rc.case("soft-300").track
    stat = greens.build_table(tr, greens.TableSpec(support, 0.0, 25600.0, 1024, 1, x_contact_m=0.0))
    slow = greens.build_table(tr, greens.TableSpec(support, 1e-6, 25600.0, 1024, 4))
    assert np.abs(slow[0] - stat[0]).max() < 1e-8 * np.abs(stat[0]).max()


def test_table_is_the_inverse_dft_of_the_receptance_made_causal():
    """Stationary row = irfft of the closed-form receptance from lag CAUSAL_TAPS on; the first
    taps take over its negative-time part, so that the causal row reproduces the receptance in
    the band better than the plainly truncated response does."""
    tr = rc.case("stiff-300").track
    spec = greens.TableSpec("discrete", 0.0, 25600.0, 2048, 1, x_contact_m=0.1, n_fft=4096)
    f, taper = greens.frequency_grid(spec)
    g = track.receptance(tr, f, 0.1, 0.1, "discrete")
    h = np.fft.irfft(g * taper, 4096)  # the untruncated response (both signs of time)
    row = greens.build_table(tr, spec)[0]
    k = greens.CAUSAL_TAPS
    assert np.array_equal(row[k:], h[k:2048])
    for lo, hi in ((100, 2000), (2000, 5000), (5000, 0.4 * 25600)):
        band = (f > lo) & (f < hi)

        def worst_db(r, band=band):
            return np.abs(20 * np.log10(np.abs(np.fft.rfft(r, 4096)[band] / g[band]))).max()

        assert worst_db(row) < 0.5 * worst_db(h[:2048])  # truncated: 0.56, 0.82, 3.5 dB
        assert worst_db(row) < (0.25 if hi <= 5000 else 0.75)


def test_moving_table_depends_on_source_phase_only_for_discrete_support():
    tr = rc.case("stiff-300").track
    disc = greens.build_table(tr, greens.TableSpec("discrete", 83.3, 25600.0, 512, 8))
    assert disc.shape == (8, 512)
    assert np.abs(disc[4] - disc[0]).max() > 0.01 * np.abs(disc[0]).max()  # midspan vs sleeper
    cont = greens.build_table(tr, greens.TableSpec("continuous", 83.3, 25600.0, 512, 8))
    assert cont.shape == (1, 512)


def test_cache_round_trip_and_key(tmp_path, monkeypatch):
    monkeypatch.setenv("ROLLNOISE_CACHE", str(tmp_path))
    tr = rc.case("soft-200").track
    spec = greens.TableSpec("discrete", 55.6, 25600.0, 256, 4)
    h1, i1 = greens.moving_table(tr, spec)
    h2, i2 = greens.moving_table(tr, spec)
    assert not i1.from_cache and i2.from_cache and np.array_equal(h1, h2)
    assert len(list(tmp_path.glob("table-*.npz"))) == 1
    other = greens.table_key(tr.replace(pad=track.Pad(200e6)), spec)
    assert (
        other != i1.key
        and greens.table_key(tr, greens.TableSpec("discrete", 55.7, 25600.0, 256, 4)) != i1.key
    )
    (tmp_path / f"table-{i1.key}.npz").write_bytes(b"garbage")  # a corrupt entry is rebuilt
    h3, i3 = greens.moving_table(tr, spec)
    assert not i3.from_cache and np.array_equal(h1, h3)


def test_progress_is_reported_while_building():
    seen = []
    greens.build_table(
        rc.case("soft-200").track, greens.TableSpec("discrete", 55.6, 25600.0, 128, 4), progress=seen.append
    )
    assert seen == [0.25, 0.5, 0.75, 1.0]


def test_continuous_moving_table_equals_its_definition():
    """h[j] = sum_k w_k Re(g(v j dt, w_k) exp(i w_k j dt)), g the closed-form receptance of the
    continuously supported rail, evaluated here with numpy at every lag, negative lags too;
    the first taps then take over the negative-time part (greens.causal_correction)."""
    s = rc.case("stiff-300")
    spec = greens.TableSpec("continuous", s.speed_mps, 25600.0, 1024, 32)
    h = greens.build_table(s.track, spec)
    assert h.shape == (1, 1024) and np.isfinite(h).all()
    f, taper = greens.frequency_grid(spec)
    w = np.full(f.size, 2.0 / spec.n_fft) * taper
    w[[0, -1]] *= 0.5
    lags = np.arange(-greens.NEGATIVE_LAGS, spec.n_lags)
    x = s.speed_mps * lags / spec.fs_hz
    g = track.beam_waves(s.track, f, track.foundation_stiffness(s.track, f)).green(x)  # (L, nf)
    full = (w * (g * np.exp(2j * np.pi * np.outer(lags / spec.fs_hz, f))).real).sum(axis=1)
    ref = full[greens.NEGATIVE_LAGS :].copy()
    ref[: greens.CAUSAL_TAPS] += greens.causal_correction(spec.fs_hz) @ full[greens.NEGATIVE_LAGS - 1 :: -1]
    assert np.abs(h[0] - ref).max() <= 1e-6 * np.abs(ref).max()


def test_cache_never_stores_or_loads_a_non_finite_table(tmp_path, monkeypatch):
    monkeypatch.setenv("ROLLNOISE_CACHE", str(tmp_path))
    tr = rc.case("soft-200").track
    spec = greens.TableSpec("discrete", 55.6, 25600.0, 256, 4)
    good = greens.build_table(tr, spec)
    key = greens.table_key(tr, spec)
    bad = good.copy()
    bad[1, 7] = np.nan
    np.savez(tmp_path / f"table-{key}.npz", h=bad)  # a damaged entry is not used: rebuilt
    h, info = greens.moving_table(tr, spec)
    assert not info.from_cache and np.array_equal(h, good)
    monkeypatch.setattr(greens, "build_table", lambda *a, **k: bad)
    (tmp_path / f"table-{key}.npz").unlink()
    with pytest.raises(RuntimeError, match="non-finite"):
        greens.moving_table(tr, spec)
    assert not list(tmp_path.glob("table-*"))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["soft-300", "stiff-300"])
def test_discrete_table_rows_sum_to_the_static_receptance(name):
    """A constant force: every row of a slow (1 mm/s), fully decayed discrete table sums to the
    static point receptance at its source position within 1e-3 (the DC bin probed at 6e-3 Hz
    gave 1.4-3.9 % here; docs/engine.md §3.2)."""
    s = rc.case(name)
    h = greens.build_table(s.track, greens.TableSpec("discrete", 1e-3, 25600.0, 8192, 4, n_fft=32768))
    assert np.abs(h[:, -100:]).max() < 1e-5 * np.abs(h).max()  # decayed
    xi = np.arange(4) * s.track.spacing_m / 4
    static = np.array([track.receptance(s.track, np.array([0.02]), x, x, "discrete")[0].real for x in xi])
    assert np.abs(h.sum(axis=1) / static - 1).max() < 1e-3
