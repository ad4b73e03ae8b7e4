"""numerics.filters against scipy.signal 1.17.1, bit for bit (tests are not jobs: they may
import scipy.signal).  Seeded draws and hypothesis (derandomised) over the orders, windows and
signal shapes the config allows: Butterworth orders 1-8 (schema filter_order), Savitzky-Golay
polyorder 1-5 with odd windows from polyorder + 2, multi-row inputs along the last axis,
signals as short as the window, plateaus and equal neighbours for the peaks."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss
from hypothesis import given, settings
from hypothesis import strategies as st

from qrmuscle.analysis import extract_recordings
from qrmuscle.numerics import filters
from qrmuscle.rig.emulator import recording_chain_velocity_m_s

RNG_SEED = 20261217


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# --- Butterworth ----------------------------------------------------------------------------


def _cutoffs(rng, rate):
    return [41.15 * rate / 1000.0, 0.001 * rate, 0.4999 * rate,
            *rng.uniform(1e-4, 0.4999, 6) * rate]


@pytest.mark.parametrize("order", range(1, 9))
def test_butter_bits(order):
    rng = np.random.default_rng(RNG_SEED + order)
    for rate in (1000.0, 1000, 2000.0, 1234.5, 10000.0):
        for fc in _cutoffs(rng, rate):
            b0, a0 = ss.butter(order, fc, fs=rate)
            b1, a1 = filters.butter_lowpass_ba(order, fc, rate)
            assert same_bits(b0, b1) and same_bits(a0, a1), (order, fc, rate)


@pytest.mark.parametrize("order", [1, 2, 5, 8])
def test_butter_is_a_lowpass_with_its_cutoff_at_minus_3_dB(order):
    """Gain 1 at DC, 1/sqrt(2) at the cutoff, 0 at Nyquist (N zeros at z = -1).  Within 1e-8:
    the polynomial (b, a) form's rounding grows with the order (8: 8e-10 at DC, SciPy's too)."""
    rate, fc = 1000.0, 41.15
    b, a = filters.butter_lowpass_ba(order, fc, rate)
    def gain(f_Hz):
        z = np.exp(2j * np.pi * f_Hz / rate)
        return abs(np.polyval(b, z) / np.polyval(a, z))
    assert gain(0.0) == pytest.approx(1.0, abs=1e-8)
    assert gain(fc) == pytest.approx(2 ** -0.5, rel=1e-8)
    assert gain(rate / 2) < 1e-8


@pytest.mark.parametrize("order, cutoff, rate", [(0, 10.0, 1000.0), (2.5, 10.0, 1000.0),
                                                 (2, 500.0, 1000.0), (2, 0.0, 1000.0),
                                                 (2, -1.0, 1000.0)])
def test_butter_refuses_bad_input(order, cutoff, rate):
    with pytest.raises(ValueError, match="Butterworth"):
        filters.butter_lowpass_ba(order, cutoff, rate)


# --- lfilter --------------------------------------------------------------------------------


@pytest.mark.parametrize("order", range(1, 9))
def test_lfilter_butter_bits_multi_row(order):
    rng = np.random.default_rng(RNG_SEED + 10 + order)
    b, a = ss.butter(order, rng.uniform(1.0, 400.0), fs=1000.0)
    for shape in [(1,), (7,), (4, 300), (2, 3, 257)]:
        x = np.cumsum(rng.normal(size=shape), axis=-1) * 10.0 ** rng.uniform(-6, 3)
        assert same_bits(ss.lfilter(b, a, x, axis=-1), filters.lfilter_zero_state(b, a, x))


def test_lfilter_general_coefficients_bits():
    """a[0] not 1, b and a of different lengths (padded), an FIR filter (a of length 1)."""
    rng = np.random.default_rng(RNG_SEED + 20)
    for nb, na in [(1, 1), (4, 1), (1, 3), (2, 5), (6, 2), (4, 4)]:
        for _ in range(5):
            b = rng.normal(size=nb)
            a = np.concatenate(([rng.uniform(0.5, 3.0)], 0.3 * rng.normal(size=na - 1)))
            x = rng.normal(size=(3, 200))
            assert same_bits(ss.lfilter(b, a, x), filters.lfilter_zero_state(b, a, x)), (nb, na)


def test_recording_chain_velocity_bits():
    """The emulated rig's recording chain: backward difference then Butterworth, 500 runs."""
    rng = np.random.default_rng(RNG_SEED + 30)
    y = np.round(np.cumsum(rng.normal(size=(500, 1200)), axis=-1) * 2e-6 / 5e-6) * 5e-6
    for order, fc in [(2, 41.15), (1, 100.0), (4, 20.0), (8, 300.0)]:
        dy = np.diff(y, axis=-1, prepend=y[..., :1]) * 1000.0
        b, a = ss.butter(order, fc, fs=1000.0)
        assert same_bits(ss.lfilter(b, a, dy, axis=-1),
                         recording_chain_velocity_m_s(y, 1000.0, fc, order))


def test_lfilter_of_a_step_settles_at_the_dc_gain():
    b, a = filters.butter_lowpass_ba(3, 41.15, 1000.0)
    y = filters.lfilter_zero_state(b, a, np.ones(2000))
    assert y[0] == pytest.approx(b[0]) and y[-1] == pytest.approx(1.0, abs=1e-12)


# --- Savitzky-Golay -------------------------------------------------------------------------

CASES = [(w, p) for p in range(1, 6) for w in range(p + 2 + (p + 1) % 2, 42, 2)]
DERIVS = [(0, 1.0), (1, 1e-3), (1, 1.0), (1, 0.0371), (2, 1e-3)]  # (deriv, delta)


def _path(w):
    """Which of ndimage's summation paths the correlation-order weights take."""
    h = len(w) // 2
    if all(abs(w[h + j] - w[h - j]) <= np.finfo(float).eps for j in range(1, h + 1)):
        return "symmetric"
    if all(abs(w[h + j] + w[h - j]) <= np.finfo(float).eps for j in range(1, h + 1)):
        return "antisymmetric"
    return "general"


@pytest.mark.parametrize("window, polyorder", CASES)
def test_savgol_bits(window, polyorder):
    rng = np.random.default_rng(RNG_SEED + 100 * window + polyorder)
    for deriv, delta in DERIVS:
        if deriv > polyorder:
            continue
        w = ss.savgol_coeffs(window, polyorder, deriv=deriv, delta=delta)
        assert same_bits(w, filters.savgol_weights_conv(window, polyorder, deriv, delta))
        for shape in [(window,), (window + 1,), (window + 2,), (2 * window + 3,), (3, 500),
                      (2, 2, window + 5)]:
            x = np.cumsum(rng.normal(size=shape), axis=-1) * 10.0 ** rng.uniform(-6, 2)
            ref = ss.savgol_filter(x, window, polyorder, deriv=deriv, delta=delta,
                                   mode="interp")
            assert same_bits(ref, filters.savgol_filter_interp(x, window, polyorder, deriv,
                                                               delta)), (shape, deriv, delta)


def test_savgol_cases_exercise_every_summation_path():
    """ndimage sums symmetric, antisymmetric and general weights differently: the cases of
    test_savgol_bits reach all three."""
    paths = [_path(ss.savgol_coeffs(w, p, deriv=d, delta=dl)[::-1])
             for w, p in CASES for d, dl in DERIVS if d <= p]
    assert {k: paths.count(k) > 0 for k in ("symmetric", "antisymmetric", "general")} == {
        "symmetric": True, "antisymmetric": True, "general": True}, paths


def test_savgol_differentiates_a_cubic_exactly():
    t = np.arange(200) * 1e-3
    y = 0.3 + 2.0 * t - 5.0 * t**2 + 7.0 * t**3
    s, v = (filters.savgol_filter_interp(y, 11, 3, d, 1e-3) for d in (0, 1))
    np.testing.assert_allclose(s, y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, 2.0 - 10.0 * t + 21.0 * t**2, rtol=0, atol=1e-9)


def test_savgol_refuses_bad_input():
    with pytest.raises(ValueError, match="odd"):
        filters.savgol_filter_interp(np.zeros(20), 10, 3)
    with pytest.raises(ValueError, match="longer than the signal"):
        filters.savgol_filter_interp(np.zeros(8), 11, 3)
    with pytest.raises(ValueError, match="polyorder 5 must be below the window 5"):
        filters.savgol_filter_interp(np.zeros(8), 5, 5)
    with pytest.raises(ValueError, match="infs or NaNs"):
        filters.savgol_filter_interp(np.r_[np.nan, np.zeros(20)], 11, 3)


@pytest.mark.parametrize("window_s, polyorder", [(0.011, 3), (0.005, 1), (0.021, 5),
                                                 (0.004, 4)])
def test_differentiate_bits(window_s, polyorder):
    """extract_recordings.differentiate: what it gave with scipy.signal.savgol_filter."""
    rng = np.random.default_rng(RNG_SEED + 7)
    dt = 1e-3
    n = int(round(window_s / dt)) | 1
    n = max(n, polyorder + 2 + (polyorder + 2) % 2 - 1)
    n += n % 2 == 0
    for length in (n, n + 1, 3600):
        x = np.round(np.cumsum(rng.normal(size=length)) * 1e-6 / 5e-6) * 5e-6
        s, v = extract_recordings.differentiate(x, dt, window_s, polyorder)
        assert same_bits(s, ss.savgol_filter(x, n, polyorder, deriv=0, mode="interp"))
        assert same_bits(v, ss.savgol_filter(x, n, polyorder, deriv=1, delta=dt,
                                             mode="interp"))


# --- peaks ----------------------------------------------------------------------------------


def _peaks_ref(x, h, p):
    return ss.find_peaks(x, height=h, prominence=p)[0]


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(st.lists(st.integers(-3, 3), min_size=0, max_size=40),
       st.floats(-4, 4), st.floats(0, 7))
def test_find_peaks_bits_plateaus(values, height, prominence):
    """Small integers: plateaus, equal neighbours, plateaus at the ends, ties of heights."""
    x = np.asarray(values, dtype=float)
    got = filters.find_peaks_height_prominence(x, height, prominence)
    assert got.dtype == np.intp and np.array_equal(got, _peaks_ref(x, height, prominence))


def test_find_peaks_bits_with_nan():
    """NaN samples (unordered: never a peak, they end a plateau and a prominence scan)."""
    rng = np.random.default_rng(RNG_SEED + 45)
    for _ in range(500):
        x = np.round(rng.normal(size=rng.integers(3, 30)), 0)
        x[rng.random(x.size) < 0.15] = np.nan
        h, p = rng.uniform(-2, 1), rng.uniform(0, 2)
        assert np.array_equal(filters.find_peaks_height_prominence(x, h, p), _peaks_ref(x, h, p))


def test_find_peaks_bits_velocity_like():
    """Long smooth signals with quantised noise, as the velocity maxima see them."""
    rng = np.random.default_rng(RNG_SEED + 40)
    t = np.arange(3600) * 1e-3
    for _ in range(30):
        v = np.sin(2 * np.pi * rng.uniform(1, 20) * t) * np.exp(-t * rng.uniform(0, 3))
        v = np.round((v + rng.normal(scale=10.0 ** rng.uniform(-4, -1), size=t.size)) * 200) / 200
        top = float(v.max())
        for rh, rp in [(0.5, 0.1), (0.01, 0.01), (0.9, 0.5), (1.0, 1.0)]:
            got = filters.find_peaks_height_prominence(v, rh * top, rp * top)
            assert np.array_equal(got, _peaks_ref(v, rh * top, rp * top)), (rh, rp)


def test_find_peaks_edges_and_plateaus_known_answer():
    x = np.array([5, 1, 2, 2, 2, 1, 3, 3, 0, 4, 4, 4, 4], dtype=float)
    assert filters.local_maxima(x).tolist() == [3, 6]  # plateau midpoints, rounded down
    np.testing.assert_array_equal(filters.prominences(x, [3, 6]), [1.0, 2.0])  # 3 - max(1, 0)
    assert filters.find_peaks_height_prominence(x, 2.5, 0.0).tolist() == [6]
    assert filters.find_peaks_height_prominence(x, 0.0, 1.5).tolist() == [6]
    assert filters.local_maxima(np.array([1.0, 2.0])).size == 0


def test_velocity_maxima_bits():
    rng = np.random.default_rng(RNG_SEED + 50)
    t = np.round(np.arange(-600, 3000) * 1e-3, 9)
    for _ in range(20):
        v2 = -np.abs(np.sin(2 * np.pi * rng.uniform(2, 15) * t)) * np.exp(-np.abs(t))
        v2 += rng.normal(scale=1e-3, size=t.size)
        after = np.nonzero(t > 0)[0]
        speed = -v2[after]
        top = float(speed.max())
        peaks, i = extract_recordings.velocity_maxima({"t": t, "v2": v2}, 0.1, 0.5)
        assert np.array_equal(peaks, after[_peaks_ref(speed, 0.5 * top, 0.1 * top)])
        assert i == after[int(np.argmax(speed))]
