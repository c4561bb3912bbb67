"""Band-pass: design, streaming state, re-centring and the phase correction."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.estimation.bandpass import (StreamingBandpass, design_bandpass, filter_causal,
                                     response)
from skate_ros.core.errors import ParameterError

FS = 120.0


def test_unity_gain_zero_phase_at_centre():
    sos = design_bandpass(2.8, FS, 0.5)
    h = response(sos, 2.8, FS)
    # exact by construction (pre-warped geometric band edges); 1e-9 is float round-off
    assert abs(abs(h) - 1.0) < 1e-9 and abs(np.angle(h)) < 1e-9


def test_causal_phase_shift_has_the_paper_sign():
    sos = design_bandpass(2.8, FS, 0.5)
    # below the peak a band-pass leads, above it lags (REFERENCE.md: +24 / -22 deg)
    assert np.angle(response(sos, 2.5, FS)) > 0.0 > np.angle(response(sos, 3.1, FS))


def test_streaming_equals_batch_and_zi_start_has_no_transient():
    rng = np.random.default_rng(3)
    x = 5.0 + rng.normal(0.0, 1.0, 600)
    bp = StreamingBandpass(2.8, FS, 0.5)
    y = np.array([bp.step(v) for v in x])
    # same sections, same initial state: identical up to round-off
    np.testing.assert_allclose(y, filter_causal(x, bp.sos), atol=1e-12)
    flat = StreamingBandpass(2.8, FS, 0.5)
    # a constant input with zi = zi_steady * x0 stays at the steady output (0 for a band-pass)
    assert max(abs(flat.step(7.0)) for _ in range(50)) < 1e-12


def test_phase_correction_recovers_an_off_centre_sinusoid():
    f, amp, phi = 3.1, 0.4, 0.7
    t = np.arange(0, 12.0, 1 / FS)
    bp = StreamingBandpass(2.8, FS, 0.5)
    y = np.array([bp.step(v) for v in amp * np.sin(2 * math.pi * f * t + phi)])
    keep = t > 6.0  # transient decays as exp(-pi B t), B = 1.4 Hz: e^-26 after 6 s
    basis = np.stack([np.sin(2 * math.pi * f * t[keep]), np.cos(2 * math.pi * f * t[keep])], 1)
    (cs, cc), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    a_out, p_out = math.hypot(cs, cc), math.atan2(cc, cs)
    assert abs(p_out - phi) > math.radians(10)  # the uncorrected shift is large...
    a_in, p_in = bp.correct(a_out, p_out, f)
    # ...and undone exactly: only the decayed transient remains (1e-6 relative)
    assert abs(a_in - amp) < 1e-6 and abs(p_in - phi) < 1e-6


def test_retune_keeps_output_continuous():
    t = np.arange(0, 6.0, 1 / FS)
    x = np.sin(2 * math.pi * 3.0 * t)
    bp = StreamingBandpass(2.8, FS, 0.5)
    y = []
    for k, v in enumerate(x):
        if k == 360:
            assert bp.retune(3.0)
        y.append(bp.step(v))
    jump = abs(np.diff(y)[359:362]).max()
    # no restart transient: the sample-to-sample change stays near the signal's own, 2 pi f / fs
    assert jump < 1.5 * 2 * math.pi * 3.0 / FS
    assert not bp.retune(3.001)  # inside the 1 % tolerance nothing changes


@pytest.mark.parametrize('f0, bw', [(0.0, 0.5), (70.0, 0.5), (float('nan'), 0.5), (3.0, 2.5)])
def test_bad_design_raises(f0, bw):
    with pytest.raises(ParameterError, match='band-pass'):
        design_bandpass(f0, FS, bw)


@pytest.mark.parametrize('lo, hi', [(0.03, 0.06), (0.001, 0.002), (0.2, 0.7), (0.45, 0.55)])
def test_the_closed_form_design_is_scipys_butter(lo, hi):
    from scipy.signal import butter
    from skate_ros.core.estimation.bandpass import butter1_bandpass
    np.testing.assert_allclose(butter1_bandpass(lo, hi),
                               butter(1, [lo, hi], btype='bandpass', output='sos'),
                               rtol=1e-10, atol=1e-13)
