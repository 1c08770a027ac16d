"""hydrosize.sim.filters: Butterworth sections and zero-phase filtering held to
scipy.signal's (which it replaces on the start-up path), the jitted and the
plain Python filter alike, and the properties a jerk filter needs."""
import numpy as np
import pytest
from scipy import signal

from hydrosize.sim.filters import butterworth_sos, sosfilt, sosfilt_python, sosfilt_zi, sosfiltfilt

SETTINGS = [(order, kind, cutoff_hz, rate_hz) for order in range(1, 9) for kind in ("low", "high")
            for cutoff_hz, rate_hz in ((50, 1000), (5, 200), (49, 100), (0.1, 1000))]


@pytest.mark.parametrize("order, kind, cutoff_hz, rate_hz", SETTINGS)
def test_the_design_and_the_zero_phase_filter_are_scipys(order, kind, cutoff_hz, rate_hz):
    ours = butterworth_sos(order, cutoff_hz, rate_hz, kind)
    theirs = signal.butter(order, cutoff_hz, btype=kind, fs=rate_hz, output="sos")
    assert ours.shape == theirs.shape and np.allclose(ours, theirs, rtol=1e-13, atol=1e-15 * np.abs(theirs).max())
    assert np.allclose(sosfilt_zi(ours), signal.sosfilt_zi(theirs), rtol=1e-9, atol=1e-12)
    x = np.random.default_rng(order).standard_normal(3000).cumsum()
    expected = signal.sosfiltfilt(theirs, x)
    assert np.allclose(sosfiltfilt(ours, x), expected, rtol=0, atol=1e-8 * np.abs(expected).max())


@pytest.mark.parametrize("path", [sosfilt, sosfilt_python], ids=["jitted", "python"])
def test_the_jitted_and_the_python_filter_give_scipys_output_and_final_states(path):
    sos = butterworth_sos(5, 30.0, 500.0)
    x = np.random.default_rng(0).standard_normal(1000)
    zi = np.random.default_rng(1).standard_normal((sos.shape[0], 2))
    expected, final = signal.sosfilt(sos, x, zi=zi.copy())
    states = zi.copy()
    assert np.allclose(path(sos, x, states), expected, rtol=1e-13, atol=1e-13)
    assert np.allclose(states, final, rtol=1e-13, atol=1e-13)


def test_zero_phase_keeps_dc_and_a_slow_sine_in_place_and_removes_a_fast_one():
    rate_hz, t = 1000.0, np.arange(0, 2, 1e-3)
    sos = butterworth_sos(2, 50.0, rate_hz)
    slow, fast = np.sin(2 * np.pi * 2 * t), np.sin(2 * np.pi * 400 * t)
    assert np.allclose(sosfiltfilt(sos, np.full(t.size, 3.0)), 3.0, rtol=1e-12)
    filtered = sosfiltfilt(sos, slow + fast)
    inner = slice(200, -200)
    assert np.max(np.abs(filtered[inner] - slow[inner])) < 1e-3  # no lag, no loss at 2 Hz
    assert np.max(np.abs(sosfiltfilt(sos, fast)[inner])) < 1e-3  # 400 Hz gone (|H|^2 ~ 2e-4)


@pytest.mark.parametrize("args, message", [
    ((0, 10.0, 100.0), "order >= 1"), ((2, 50.0, 100.0), "cutoff 50 Hz at 100 Hz"),
    ((2, 10.0, 100.0, "band"), "kind 'band'"),
])
def test_a_filter_that_cannot_be_made_says_what_it_needs(args, message):
    with pytest.raises(ValueError, match=message):
        butterworth_sos(*args)


def test_a_record_shorter_than_the_extension_is_refused():
    with pytest.raises(ValueError, match="more than 9 samples"):
        sosfiltfilt(butterworth_sos(2, 10.0, 100.0), np.ones(9))
