"""TrackingBandpass: amplitude and phase of the input recovered through the filter's response."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import freqz_sos

from skate_ros.core.estimation.bandpass import design_bandpass
from skate_ros.core.estimation.tracking_bandpass import (BandpassParams, TrackingBandpass,
                                                         sos_response)


def test_the_response_is_scipys():
    sos = design_bandpass(2.9, 120.0, 0.5)
    for f in (2.5, 2.9, 3.3):
        _, h = freqz_sos(sos, worN=[f], fs=120.0)
        assert sos_response(sos, 2 * math.pi * f / 120.0) == pytest.approx(complex(h[0]),
                                                                          rel=1e-12)


@pytest.mark.parametrize('f_true', [2.7, 2.9, 3.1])
def test_an_off_centre_sinusoid_is_recovered_with_its_phase(f_true):
    """Centred on 2.9 Hz, a sinusoid 0.2 Hz off is shifted by ~20 deg and attenuated by the
    filter: the row undoes both (to round-off of the two-sample quadrature, no noise here)."""
    bp = TrackingBandpass(BandpassParams.from_config())
    fs, f_track = 120.0, 2.9
    A = np.array([0.2, 0.3, 40.0])
    phi = np.array([0.4, -1.0, 0.9])
    for k in range(int(6 * fs)):
        t = k / fs
        w = 2 * math.pi * f_true
        a1, a2, fn = A[0] * math.sin(w * t + phi[0]), -A[1] * math.sin(w * t + phi[1]), \
            A[2] * math.sin(w * t + phi[2])
        bp.step(t, f_track, a1, a2, fn)
    # the filter must be read at the signal's frequency: f from the tracker (here exact)
    ekf_row = np.array([f_true, 0, 0, 0, 0, 0, 1.0, 0.0])
    row, _ = bp.row(t, f_true, ekf_row, np.ones(8))
    assert row[4:7] == pytest.approx(A, rel=1e-3)
    wrap = lambda a: (a + math.pi) % (2 * math.pi) - math.pi
    assert abs(wrap(row[1] - phi[0])) < 1e-3
    assert abs(wrap(row[2] - phi[1])) < 1e-3
    assert abs(wrap(row[3] - phi[2])) < 1e-3
    # uncompensated, the output's own phase is off by the filter's phase at f_true
    h = sos_response(design_bandpass(2.9, fs, 0.5), 2 * math.pi * f_true / fs)
    if f_true != 2.9:
        assert abs(math.degrees(np.angle(h))) > 5.0


def test_nothing_before_the_filters_settle():
    bp = TrackingBandpass(BandpassParams.from_config())
    for k in range(30):          # 0.25 s at 120 Hz: under settle_cycles at 2.9 Hz
        bp.step(k / 120.0, 2.9, 0.1, 0.1, 1.0)
    assert bp.row(0.25, 2.9, np.ones(8), np.ones(8)) is None
