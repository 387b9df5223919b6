"""Shared helpers of the time-domain tests."""

import itertools

import numpy as np

import rollnoise_core as rc
from rollnoise_core import spectra
from rollnoise_core.chunk import Chunk
from rollnoise_core.roughness import RoughnessSpectrum
from rollnoise_core.timedomain import Simulator

SMOOTH = RoughnessSpectrum((1.0, 10.0), (-np.inf, -np.inf), "smooth")
W0 = "wheelset_0/"  # channel prefix of the (only or leading) wheelset


def run(scenario, seconds, skip_s=0.6, chunk=25600, **kw) -> tuple[Simulator, Chunk]:
    """Simulate, drop the first ``skip_s`` (start-up ramp), return the rest as one chunk."""
    sim = Simulator(scenario, **kw)
    skip = int(round(skip_s * sim.fs))
    if skip:
        sim.advance(skip)
    n = int(round(seconds * sim.fs))
    chunks = [sim.advance(min(chunk, n - i)).chunk for i in range(0, n, chunk)]
    return sim, Chunk.concatenate(chunks)


def smooth(name):
    return rc.case(name).replace(rail_roughness=SMOOTH)


def band_levels(c: Chunk, fs: float, prefix: str = W0, f_lo=50.0, f_hi=5000.0, nperseg=8192) -> dict:
    """1/3-octave levels of force, rail and wheel acceleration (the force without its mean)."""
    centres = spectra.third_octave_centres(f_lo, f_hi)
    out = {}
    for ch, quantity in (("contact_force", "force"), ("rail_acceleration", "acceleration"),
                         ("wheel_acceleration", "acceleration")):  # fmt: skip
        x = c[prefix + ch]
        x = x - x.mean() if ch == "contact_force" else x
        f, p = spectra.welch(x, fs, nperseg)
        out[ch] = spectra.band_levels(f, p, centres, quantity)
    return out


def two_chunkings(a, b, n):
    """Two like simulators over about ``n`` samples (a whole number of 1024): ``a`` in chunks
    of 1024, ``b`` in uneven ones; both concatenated, and ``b``'s events."""
    n -= n % 1024
    ca = Chunk.concatenate([a.advance(1024).chunk for _ in range(n // 1024)])
    cb, done, events = [], 0, []
    for size in itertools.cycle((333, 4096, 1000, 7777)):
        if done == n:
            break
        sp = b.advance(min(size, n - done))
        cb.append(sp.chunk)
        events += sp.events
        done += sp.n_samples
    return ca, Chunk.concatenate(cb), events
