"""The LTI floor: the thesis's two transfer-function forms, factoring
polynomials, conversions to python-control, and the one discretiser against
scipy and the continuous response."""
import numpy as np
import pytest
from scipy import signal

from hydrosize.lti import DiscreteFilter, Zpk, discretise

C2 = {"gain": 50528, "zeros_rad_s": [23.66, 8.6], "poles_rad_s": [1944, 44.72]}
PI = {"gain": 300, "zeros_rad_s": [10], "integrators": 1}


def test_thesis_forms_give_the_published_gains():
    c2 = Zpk.from_form(**C2)
    assert abs(c2.response([1e-6])[0]) == pytest.approx(50528, rel=1e-6)  # (s/z+1) form: k at DC
    assert 20 * np.log10(abs(c2.response([1e7])[0])) == pytest.approx(146.68, abs=0.01)  # 147 dB (issue 5)
    f2 = Zpk.from_form(0.047594, [44.66, 47.82], [7.495, 13.56], form="roots")
    assert abs(f2.response([0.0])[0]) == pytest.approx(0.047594 * 44.66 * 47.82 / (7.495 * 13.56))
    pair = Zpk.from_form(1.0, complex_poles=[(5.0, 0.2)])
    assert np.allclose(np.abs(pair.roots()[1]), [5.0, 5.0]) and abs(pair.response([0.0])[0]) == pytest.approx(1)
    pair_zpk = Zpk.from_form(25.0, complex_poles=[(5.0, 0.2)], form="roots")  # 25/(s² + 2 s + 25)
    assert np.allclose(pair_zpk.response([3.0]), 25.0 / (-9 + 6j + 25))
    pi = Zpk.from_form(**PI)
    assert abs(pi.response([1e3])[0]) == pytest.approx(30.0, rel=1e-3)  # 300 (s/10 + 1)/s -> 30 at high frequency


def test_tustin_matches_the_continuous_response_well_below_nyquist():
    system = Zpk.from_form(**C2)
    sample_s = 1e-4
    sos = discretise(system, sample_s, "tustin").sos
    omega = np.array([0.5, 5.0, 50.0])
    _, h = signal.sosfreqz(sos, worN=omega * sample_s)
    assert np.allclose(h, system.response(omega), rtol=1e-3)


def test_zoh_is_step_invariant():
    system = Zpk.from_form(**C2)
    sample_s = 1e-3
    sos = discretise(system, sample_s, "zoh").sos
    t = np.arange(200) * sample_s
    _, continuous = signal.step(signal.ZerosPolesGain(*system.roots_and_gain()), T=t)
    discrete = signal.sosfilt(sos, np.ones(t.size))
    # The ZOH equivalent reproduces the step response at the samples, one sample late.
    assert np.allclose(discrete[1:], continuous[1:], rtol=1e-6, atol=1e-6 * abs(continuous).max())


def test_prewarped_tustin_is_exact_at_the_match_frequency():
    system = Zpk.from_form(**C2)
    sos = discretise(system, 1e-3, "tustin", prewarp_frequency_rad_s=300.0).sos
    _, h = signal.sosfreqz(sos, worN=[300.0 * 1e-3])
    assert h[0] == pytest.approx(system.response([300.0])[0], rel=1e-9)


def test_zoh_of_a_strictly_proper_filter_keeps_its_sample_of_delay():
    system = Zpk.from_form(2.0, poles_rad_s=[10.0, 40.0])
    sos = discretise(system, 1e-3, "zoh").sos
    t = np.arange(300) * 1e-3
    _, continuous = signal.step(signal.ZerosPolesGain(*system.roots_and_gain()), T=t)
    discrete = signal.sosfilt(sos, np.ones(t.size))
    assert discrete[0] == 0.0  # no feedthrough: the held input reaches the output a sample later
    assert np.allclose(discrete, continuous, atol=1e-9)


def test_polynomials_factor_back_to_the_same_transfer_function():
    original = Zpk(3.0, (2.0, -5.0), (0.5, 40.0), complex_zeros=((10.0, 0.3),), complex_poles=((80.0, 0.7),),
                   integrators=1)
    rebuilt = Zpk.from_polynomials(*original.num_den())
    w = np.geomspace(1e-2, 1e4, 50)
    assert rebuilt.integrators == 1 and len(rebuilt.complex_poles) == 1 and len(rebuilt.zeros_rad_s) == 2
    assert np.allclose(rebuilt.response(w), original.response(w), rtol=1e-9)
    via_control = Zpk.from_tf(original.to_tf())
    assert np.allclose(via_control.response(w), original.response(w), rtol=1e-9)
    with pytest.raises(ValueError, match="origin"):
        Zpk.from_polynomials([1.0, 0.0], [1.0, 1.0])


def test_control_and_sos_conversions_agree_with_the_factored_response():
    g = Zpk.from_form(**C2)
    w = np.array([0.3, 3.0, 30.0, 300.0])
    assert np.allclose(g.to_tf()(1j * w), g.response(w), rtol=1e-9)
    s = 1j * w
    h = np.prod([np.polyval(row[:3], s) / np.polyval(row[3:], s) for row in g.to_sos()], axis=0)
    assert np.allclose(h, g.response(w), rtol=1e-9)


def test_discrete_filter_rebuilt_from_its_sections_is_the_same_filter():
    d = discretise(Zpk.from_form(**C2), 1e-3, "tustin", 300.0)
    again = DiscreteFilter.from_sos(d.sos, d.sample_time_s, d.method, d.prewarp_frequency_rad_s)
    w = np.geomspace(0.1, 3000, 30)
    assert np.allclose(again.response(w), d.response(w), rtol=1e-12)
    ct = d.to_tf()
    assert ct.dt == 1e-3 and np.allclose(ct(np.exp(1j * w * 1e-3)), d.response(w), rtol=1e-9)


def test_tustin_without_prewarp_is_the_plain_bilinear_map():
    g = Zpk.from_form(**PI)
    num, den = signal.bilinear(*g.num_den(), fs=1e3)
    assert np.allclose(discretise(g, 1e-3).response([1.0, 100.0]),
                       np.polyval(num, np.exp(1j * np.array([1.0, 100.0]) * 1e-3))
                       / np.polyval(den, np.exp(1j * np.array([1.0, 100.0]) * 1e-3)), rtol=1e-9)
    with pytest.raises(ValueError, match="tustin or zoh"):
        discretise(g, 1e-3, "matched")


def test_an_overdamped_pair_is_two_real_roots():
    # zeta > 1: s^2 + 2*2*10 s + 100 has roots -10(2 -+ sqrt 3), not a double root.
    g = Zpk(1.0, complex_poles=((10.0, 2.0),))
    _, poles, k = g.roots_and_gain()
    assert np.allclose(np.sort(poles), np.sort(np.roots([1.0, 40.0, 100.0]))) and k == pytest.approx(100.0)
    d = discretise(g, 1e-3)
    assert abs(d.response([1e-4])[0]) == pytest.approx(1.0, rel=1e-6)
    t = np.linspace(0, 5, 200)
    assert g.step(t)[-1] == pytest.approx(1.0, rel=1e-3)


def test_a_prewarp_at_or_above_nyquist_is_refused():
    with pytest.raises(ValueError, match="not below Nyquist"):
        discretise(Zpk.from_form(**PI), 1e-3, "tustin", 3200.0)
