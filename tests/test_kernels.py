"""Every numba kernel run once on small inputs: the fast subset that `make test` also runs with
``NUMBA_BOUNDSCHECK=1`` (marker ``kernels``), so that an out-of-bounds access fails CI."""

import numpy as np
import pytest

import rollnoise_core as rc
from rollnoise_core import greens
from rollnoise_core.railengines import RING_BLOCK
from rollnoise_core.timedomain import Simulator

pytestmark = pytest.mark.kernels


@pytest.mark.parametrize("support", ["discrete", "continuous"])
@pytest.mark.parametrize("speed", [0.0, 83.3])
def test_table_kernels_give_finite_tables(support, speed):
    spec = greens.TableSpec(support, speed, 25600.0, 512, 4)
    h = greens.build_table(rc.case("stiff-300").track, spec)
    assert h.shape == (spec.rows, 512) and np.isfinite(h).all() and np.abs(h).max() > 0


@pytest.mark.parametrize(
    "options",
    [
        {"contact_model": "hertz"},
        {"contact_model": "linear", "support": "continuous"},
        {"contact_model": "hertz", "kinematics": "stationary"},
        {"contact_model": "hertz", "engine": "table"},
        {"contact_model": "linear", "engine": "table", "support": "continuous"},
    ],
)
def test_contact_loop_through_the_ramp_and_a_ring_wrap(options):
    """From the static start, through the 0.1 s ramp and past a shift of the rail ring."""
    kin = options.pop("kinematics", "moving")
    s = rc.case("stiff-300").replace(kinematics=kin, roughness_offset_db=5.0)
    sim = Simulator(s, n_bins=4, ramp_s=0.1, seed=1, **options)  # default engine: harmonic
    first = sim.advance(8).chunk
    assert first["wheelset_0/contact_force"][0] == pytest.approx(s.preload_n, rel=1e-9)
    rest = sim.advance(int(0.1 * sim.fs) + 2 * RING_BLOCK).chunk
    assert np.isfinite(rest.data).all()
    assert (rest["wheelset_0/contact_force"] >= 0).all() and rest["wheelset_0/contact_force"].std() > 100.0


@pytest.mark.slow
def test_harmonic_kernel_with_coupled_wheelsets():
    """Two wheelsets: the coupling recursions (delay 1) beside each wheel's own."""
    from rollnoise_core import train

    s = rc.case("soft-300").replace(train=train.preset("bogie"), roughness_offset_db=5.0)
    sim = Simulator(s, ramp_s=0.1, seed=1)
    c = sim.advance(int(0.1 * sim.fs) + RING_BLOCK + 100).chunk
    assert np.isfinite(c.data).all() and c["wheelset_1/contact_force"].std() > 100.0
