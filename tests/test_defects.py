"""Defects (defects.py, docs/defects.md): geometry, ground truth, one-line errors and the
physics checks of docs/defects.md §3, each asserting a number."""

import json
import math

import numpy as np
import pytest
import scipy.signal
from td_helpers import SMOOTH, W0

import rollnoise_core as rc
from rollnoise_core import cli, contact, defects, freqdomain, scenario_file, track
from rollnoise_core.chunk import Chunk
from rollnoise_core.timedomain import Simulator

R = 0.46


def _smooth(name="stiff-300", **kw):
    return rc.case(name).replace(rail_roughness=SMOOTH, **kw)


# ------------------------------------------------------------------ geometry


def test_new_flat_depth_and_length_are_the_sagitta_of_the_chord():
    length, depth = defects.WheelFlat(0, length_m=0.05).geometry(R)
    assert depth == pytest.approx(R * (1 - math.cos(math.asin(0.05 / (2 * R)))), rel=1e-12)
    assert depth == pytest.approx(0.05**2 / (8 * R), rel=2e-3)  # the small-angle form
    assert 0.6798e-3 < depth < 0.6799e-3
    back, _ = defects.WheelFlat(0, depth_m=depth).geometry(R)
    assert back == pytest.approx(0.05, rel=1e-9)


def test_support_function_trajectory_of_a_new_flat_is_the_pivot_closed_form():
    """The numerical trajectory (support function of the flattened circle, rolled without
    slip) equals the closed form sqrt(R^2 - (L/2 - |u|)^2) - R within 1 um (0.15 % of the
    depth), and it is not the raw profile: mid-way between edge and middle the raw flat lies
    0.19 mm deeper than the wheel centre drops."""
    length = 0.05
    th = math.asin(length / (2 * R))
    phi = np.linspace(-0.1, 0.1, 4001)
    drop = np.where(np.abs(phi) < th, R - R * np.cos(th) / np.cos(phi), 0.0)
    x, z = defects.wheel_trajectory(R, drop, phi)
    x -= x[2000]
    closed = defects.flat_trajectory(R, length, x)
    assert np.abs(z - closed).max() < 1e-6
    depth = R * (1 - np.cos(th))
    assert closed.min() == pytest.approx(-depth, rel=1e-12)
    u = length / 4  # raw flat depth there: R - R cos(th)/cos(u/R) from the circle
    raw = -(R - R * np.cos(th) / np.cos(u / R))
    assert raw - defects.flat_trajectory(R, length, [u])[0] < -1.5e-4


def test_rounded_flat_trajectory_drops_by_the_depth_and_never_below_the_profile():
    flat = defects.WheelFlat(0, length_m=0.1, depth_m=0.5e-3, rounded=True)
    table = defects.DefectInput._flat_table(flat, R)
    u = np.linspace(-0.06, 0.06, 6001)
    z = table(u)
    assert z.min() == pytest.approx(-0.5e-3, abs=2e-8)
    raw = -np.where(np.abs(u) <= 0.05, 0.25e-3 * (1 + np.cos(2 * np.pi * u / 0.1)), 0.0)
    assert np.all(z >= raw - 2e-8)  # the wheel centre never drops below the raw profile
    assert (z - raw).max() > 1e-5  # and it is not the raw profile


def test_dipped_joint_shape_and_the_wheel_bridging_its_kink():
    """Kabo-Nielsen-Ekberg dip: 0 at both ends with zero slope, -d at x_m with slopes +-pi d/l;
    a wheel of radius R bridges the kink: its centre stays R (1/cos(alpha) - 1) above the
    bottom, alpha = pi d / l (within 3 %)."""
    j = defects.RailJoint(x_m=10.0, depth_m=3e-3, length_m=1.0)
    x = np.linspace(9.3, 10.7, 14001)
    y = defects.joint_profile(j, x)
    assert y[0] == 0.0 and y[-1] == 0.0
    assert y.min() == pytest.approx(-3e-3, abs=1e-12)
    slope = np.gradient(y, x)
    alpha = np.pi * 3e-3 / 1.0
    assert np.abs(slope).max() == pytest.approx(alpha, rel=1e-3)
    assert abs(slope[np.argmin(np.abs(x - 9.5001))]) < 1e-4  # zero slope at the start
    z = defects.rail_trajectory(R, x, y)
    assert np.all(z >= y - 1e-15)
    lift = z.min() - y.min()
    assert lift == pytest.approx(R * (1 / np.cos(alpha) - 1), rel=0.03)


# ------------------------------------------------------------------ one-line errors


@pytest.mark.parametrize(
    "make,match",
    [
        (lambda: defects.WheelFlat(0, length_m=0.3), r"wheel_flat length_m = 0.3: must be in \(0, 0.25\] m"),
        (lambda: defects.WheelFlat(0, depth_m=-1e-3), r"wheel_flat depth_m = -0.001: must be > 0 m"),
        (lambda: defects.WheelFlat(0, length_m=0.04, depth_m=1e-3), "a new flat takes one of"),
        (lambda: defects.RailJoint(depth_m=-1e-3), r"rail_joint depth_m = -0.001: must be in \[0, 0.02\] m"),
        (lambda: defects.Corrugation(wavelength_m=-0.05), r"corrugation wavelength_m = -0.05: must be in"),
        (lambda: defects.Corrugation(x_start_m=5, x_end_m=4), r"corrugation x_end_m = 4: must be in \(5, "),
        (lambda: defects.OutOfRound(order=0), r"out_of_round order = 0: must be an integer in \[1, 50\]"),
    ],
)
def test_impossible_defects_get_one_line(make, match):
    with pytest.raises(ValueError, match=match) as e:
        make()
    assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    "defect,match",
    [
        (defects.WheelFlat(1, length_m=0.04), r"wheel_flat wheelset = 1: must be an integer in \[0, 0\]"),
        (
            defects.WheelFlat(0, length_m=0.1, depth_m=2e-3, rounded=True),
            r"wheel_flat depth_m = 0.002: must be <",
        ),
        (
            defects.Corrugation(wavelength_m=0.01, amplitude_m=1e-6),
            r"must be > the contact patch length 0.01",
        ),
        (
            defects.OutOfRound(order=10, amplitude_m=5e-3),
            r"out_of_round amplitude_m = 0.005: must be < 0.0046 m",
        ),
    ],
)
def test_defects_that_do_not_fit_the_scenario_get_one_line(defect, match):
    with pytest.raises(ValueError, match=match) as e:
        rc.case("stiff-300").replace(defects=(defect,))
    assert "\n" not in str(e.value)


def test_scenario_file_defects_and_their_errors(tmp_path, capsys):
    text = (
        "case: stiff-300\ntrain: bogie\ndefects:\n"
        "  - {type: wheel_flat, wheelset: 1, length_m: 0.04}\n"
        "  - {type: corrugation, x_start_m: 5, x_end_m: 9, wavelength_m: 0.06, amplitude_m: 1.0e-5,"
        " harmonics: [1, 0.5]}\n"
    )
    s = scenario_file.parse(__import__("yaml").safe_load(text), "f.yaml")
    assert s.defects == (
        defects.WheelFlat(1, length_m=0.04),
        defects.Corrugation(5, 9, 0.06, 1e-5, (1.0, 0.5)),
    )
    assert rc.Scenario.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    bad = tmp_path / "bad.yaml"
    bad.write_text("case: stiff-300\ndefects:\n  - {type: rail_joint, x_m: 3, depth_m: -0.002}\n")
    code = cli.main(
        ["simulate", "--scenario", str(bad), "--seconds", "0.1", "--out", str(tmp_path / "o.npz")]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.endswith("defects[0]: rail_joint depth_m = -0.002: must be in [0, 0.02] m")
    assert len(err.splitlines()) == 1
    for body, match in (
        ("  - {type: squat}\n", "type = 'squat': must be one of wheel_flat, rail_joint"),
        ("  - {type: wheel_flat, size: 3}\n", "key 'size' not allowed"),
    ):
        with pytest.raises(scenario_file.ScenarioFileError, match=match):
            scenario_file.parse(__import__("yaml").safe_load("defects:\n" + body), "f.yaml")


# ------------------------------------------------------------------ ground truth and timing


@pytest.mark.slow
def test_each_flat_impact_at_its_ground_truth_sample():
    """10 km/h (contact kept: the wheel follows the pivot), 50 mm flat on a smooth rail: the
    wheel-centre input is lowest, and the force's slope jumps (the largest second difference),
    at the event's sample within +-1, for every impact; one event per revolution 2 pi R."""
    s = _smooth(speed_mps=10 / 3.6, defects=(defects.WheelFlat(0, length_m=0.05, angle_rad=2.0),))
    sim = Simulator(s, ramp_s=0.05)
    span = sim.advance(int(2.2 * sim.fs))
    c, ev = span.chunk, list(span.events)
    assert sim.lost_contact_samples == 0
    assert [e.type for e in ev] == ["flat_impact"] * 2
    assert np.allclose(np.diff([e.x_m for e in ev]), 2 * np.pi * R, atol=s.speed_mps / sim.fs)
    r, f = c[W0 + "roughness"], c[W0 + "contact_force"]
    d2 = np.abs(np.diff(f, 2))
    for e in ev:
        k = e.sample_index
        assert abs(int(np.argmin(r[k - 200 : k + 200])) - 200) <= 1
        assert abs(int(np.argmax(d2[k - 201 : k + 199])) + 1 - 201) <= 1
        assert e.stamp_s == k / sim.fs
        assert e.x_m == pytest.approx(c[W0 + "contact_position"][k], abs=1e-9)


@pytest.mark.validate  # long: make validate (README, Validation)
def test_joint_and_corrugation_events_of_each_wheelset():
    """A bogie over a joint and a corrugated span: one joint_passage per wheelset, at the
    sample where that wheelset's input is lowest (+-1); the corrugation input starts and ends
    at the entry and exit samples (+-1)."""
    joint = defects.RailJoint(x_m=6.0, depth_m=1e-3, length_m=0.5)
    corr = defects.Corrugation(8.0, 9.0, 0.05, 1e-6, taper_m=0.0)
    s = _smooth(speed_mps=100 / 3.6, train=rc.train.preset("bogie"), defects=(joint, corr))
    sim = Simulator(s, ramp_s=0.05)
    span = sim.advance(int(0.5 * sim.fs))
    c, ev = span.chunk, list(span.events)
    kinds = [(e.type, e.wheelset) for e in ev]
    assert kinds == [("joint_passage", 0), ("corrugation_entry", 0), ("joint_passage", 1),
                     ("corrugation_exit", 0), ("corrugation_entry", 1), ("corrugation_exit", 1)]  # fmt: skip
    for e in ev:
        r = c[f"wheelset_{e.wheelset}/roughness"]
        k = e.sample_index
        if e.type == "joint_passage":
            assert abs(int(np.argmin(r[k - 100 : k + 100])) - 100) <= 1
        else:
            on = np.flatnonzero(np.abs(r[k - 50 : k + 50]) > 0)
            edge = on[0] if e.type == "corrugation_entry" else on[-1] + 1
            assert abs(edge - 50) <= 1
        assert e.parameters["type"] in ("rail_joint", "corrugation")


@pytest.mark.slow
def test_defects_keep_chunk_invariance_and_determinism():
    s = rc.case("stiff-300").replace(
        speed_mps=100 / 3.6,  # the joint test's speed: the same rail models
        train=rc.train.preset("bogie"),
        defects=(
            defects.WheelFlat(1, length_m=0.03, angle_rad=0.5),
            defects.RailJoint(x_m=3.0, depth_m=1e-3, length_m=0.6, gap_m=0.004),
            defects.OutOfRound(0, 2, 2e-5, 1.0),
        ),
    )
    n = 20000
    runs = []
    for sizes in ([n], [1021, 4093, 3, 1, 2, 14880]):
        sim = Simulator(s, seed=5, ramp_s=0.1)
        chunks, ev = [], []
        for m in sizes:
            span = sim.advance(m)
            chunks.append(span.chunk)
            ev += span.events
        runs.append((Chunk.concatenate(chunks).data, ev))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1] and len(runs[0][1]) > 0


# ------------------------------------------------------------------ physics


@pytest.mark.validate  # long: make validate (README, Validation)
def test_flat_impact_force_rises_to_a_maximum_then_contact_is_lost():
    """50 mm new flat, 0.46 m / 600 kg wheel at 65 kN on stiff-pad track, smooth rail: the peak
    force rises from 10 to 30 km/h, then falls (at 120 km/h) as the wheel loses contact over the
    flat; no loss of contact at 10 km/h (docs/defects.md §3 has the numbers)."""
    peaks, lost = [], []
    for v in (10, 30, 120):
        s = _smooth(speed_mps=v / 3.6, defects=(defects.WheelFlat(0, length_m=0.05, angle_rad=1.0),))
        sim = Simulator(s, ramp_s=0.05)
        n = int((0.1 + 4 * 2 * np.pi * R / s.speed_mps) * sim.fs)
        span = sim.advance(n)
        f = span.chunk[W0 + "contact_force"]
        ks = [e.sample_index for e in span.events if e.sample_index + 400 < n]
        peaks.append(np.mean([f[k : k + 400].max() for k in ks]))
        lost.append(sim.lost_contact_samples)
    assert lost[0] == 0 and min(lost[1:]) > 0
    assert peaks[1] > 1.4 * peaks[0]
    assert peaks[1] > 1.2 * peaks[2]
    assert 100e3 < peaks[0] < 200e3 and 200e3 < peaks[1] < 320e3  # 151 / 260 / 178 kN measured


def _lowpass(x, fs, fc=120.0):
    sos = scipy.signal.butter(4, fc, fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, x)


@pytest.mark.slow
def test_dipped_joint_p2_against_the_linearised_model_and_jenkins():
    """2 mm x 1 m dip at 100 km/h (soft pads, smooth rail): the low-passed (120 Hz) dynamic force
    of the TD model against the model's own linearisation (wheel mass + contact spring on the
    continuous track, the same input) within 5 %, and against the Jenkins et al. (1974) P2 formula
    with the track's lumped mass, stiffness and damping fitted to the same receptance, within a
    factor 1.5 (a sanity check: the formula is for a sudden angle, the dip is smooth)."""
    v = 100 / 3.6
    dip = defects.RailJoint(x_m=20.0, depth_m=2e-3, length_m=1.0)
    base = _smooth("soft-300", speed_mps=v)
    runs = []
    for ds in ((), (dip,)):
        sim = Simulator(base.replace(defects=ds), ramp_s=0.2, x_start_m=0.0)
        runs.append(sim.advance(int(1.2 * sim.fs)).chunk)
    fs = sim.fs
    df = runs[1][W0 + "contact_force"] - runs[0][W0 + "contact_force"]
    r = runs[1][W0 + "roughness"] - runs[0][W0 + "roughness"]
    n = 1 << 17
    f = np.fft.rfftfreq(n, 1 / fs)
    f[0] = 1e-3
    a_r = track.receptance(base.track, f, 0.0, 0.0, support="continuous")
    a_w = rc.wheel.receptance(base.wheel, f, rigid_mass=True)
    k_h = base.contact_stiffness
    lin = np.fft.irfft(np.fft.rfft(r, n) * k_h / (1 + k_h * (a_r + a_w)), n)[: r.size]
    p2_td, p2_lin = _lowpass(df, fs).max(), _lowpass(lin, fs).max()
    assert abs(p2_td / p2_lin - 1) < 0.05, (p2_td, p2_lin)
    # Jenkins: P2 - P0 = 2 alpha V sqrt(Mu/(Mu+Mt)) [1 - Ct pi / (4 sqrt(Kt (Mu+Mt)))] sqrt(Kt Mu)
    band = (f > 20) & (f < 80)  # Re(1/alpha_r) = Kt - w^2 Mt around the P2 frequency
    w = 2 * np.pi * f[band]
    design = np.column_stack([np.ones_like(w), -(w**2)])
    kt, mt = np.linalg.lstsq(design, (1 / a_r[band]).real, rcond=None)[0]
    mu = base.wheel.mass_kg
    f_p2 = math.sqrt(kt / (mu + mt)) / (2 * math.pi)
    ct = float((1 / track.receptance(base.track, [f_p2], 0.0, 0.0, support="continuous")[0]).imag) / (
        2 * math.pi * f_p2
    )
    two_alpha = 2 * np.pi * dip.depth_m / dip.length_m
    p2_j = two_alpha * v * math.sqrt(mu / (mu + mt)) * (1 - ct * math.pi / (4 * math.sqrt(kt * (mu + mt))))
    p2_j *= math.sqrt(kt * mu)
    assert 1 / 1.5 < p2_td / p2_j < 1.5, (p2_td, p2_j, kt, mt, ct)
    print(f"P2 - P0: TD {p2_td / 1e3:.1f} kN, linearised {p2_lin / 1e3:.1f} kN, Jenkins {p2_j / 1e3:.1f} kN "
          f"(Kt {kt / 1e6:.1f} MN/m, Mt {mt:.0f} kg, Ct {ct / 1e3:.0f} kN s/m at {f_p2:.0f} Hz)")  # fmt: skip


def test_corrugation_force_line_matches_the_frequency_domain_model():
    """1 um of 50 mm corrugation at 300 km/h (1667 Hz) in the FD model's own setting
    (stationary contact point, continuous support, linear contact, no rotation, smooth rail):
    the TD force line equals A |H(2 pi / lambda)| |F/r| of freqdomain.py (with the wheel's rigid
    mass) within 0.5 dB."""
    lam, amp = 0.05, 1e-6
    corr = defects.Corrugation(-1e3, 1e3, lam, amp, taper_m=0.0)
    s = _smooth(kinematics="stationary", rotation=False, defects=(corr,))
    sim = Simulator(s, ramp_s=0.1, support="continuous", contact_model="linear")
    sim.advance(int(0.3 * sim.fs))
    f0 = s.speed_mps / lam
    n = int(round(round(0.5 * f0) * sim.fs / f0))  # close to an integer number of periods
    x = sim.advance(n).chunk[W0 + "contact_force"]
    t = np.arange(n) / sim.fs
    win = np.hanning(n)
    line = 2 * abs(np.sum((x - x.mean()) * win * np.exp(-2j * np.pi * f0 * t))) / win.sum()
    res = freqdomain.predict(s, [f0], rigid_mass=True)
    h = contact.filter_amplitude(np.array([2 * np.pi / lam]), s.patch.rolling_semi_axis_m, s.contact_filter)[
        0
    ]
    expect = amp * h * abs(res.force_per_roughness[0])
    assert abs(20 * np.log10(line / expect)) < 0.5, (line, expect)
