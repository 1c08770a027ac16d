"""The composite H1 estimator: coherence as theory says it behaves, H1's bias
under input noise, the random-error formula, and record checks."""
import numpy as np
import pytest
from scipy import signal as sps

from hydrosize.errors import UserError
from hydrosize.identify.frf import estimate_frf, log_grid, random_error, uniform_record
from hydrosize.sim.signals import chirp
from hydrosize.specs import IdentifyChirp

DT = 2e-3
T_S = np.arange(0, 70.0 + 1e-9, DT)
U_V = chirp(T_S, IdentifyChirp(amplitude_v=2.68))
OMEGA = log_grid(0.376, 18.85, 60)
BAND = (OMEGA >= 0.37) & (OMEGA <= 7.5)
PLANT = ([0.41138, 1.2564], [1, 14.39, 47.45])  # a corner of Table 6.1


def response(u, plant=PLANT):
    return sps.lsim(plant, u, T_S)[1]


def true_h(plant=PLANT):
    return np.polyval(plant[0], 1j * OMEGA) / np.polyval(plant[1], 1j * OMEGA)


def white(scale, seed):
    return scale * np.random.default_rng(seed).standard_normal(T_S.size)


def test_noiseless_linear_plant_has_unit_coherence_and_exact_response():
    y = response(U_V)
    frf = estimate_frf(T_S, U_V, y, OMEGA)
    assert frf.coherence[BAND].min() > 0.995
    ratio = frf.H[BAND] / true_h()[BAND]
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.1
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 1.0


def test_coherence_falls_with_output_noise_and_error_grows():
    y = response(U_V)
    rms = np.sqrt(np.mean(y ** 2))
    coherence, errors = [], []
    for level in (0.0, 3.0, 10.0):  # white at 500 Hz: most of it lies above the band
        frf = estimate_frf(T_S, U_V, y + white(level * rms, 3), OMEGA)
        coherence.append(frf.coherence[BAND].mean())
        errors.append(frf.random_error[BAND].mean())
    assert coherence[0] > 0.99 > coherence[1] > coherence[2]
    assert coherence[2] < 0.8
    assert errors[0] < errors[1] < errors[2]


def test_a_dead_zone_lowers_the_coherence():
    dead = 1.0  # V, on a 2.68 V chirp: a strong nonlinearity
    u_seen = np.sign(U_V) * np.maximum(np.abs(U_V) - dead, 0.0)
    linear = estimate_frf(T_S, U_V, response(U_V), OMEGA)
    nonlinear = estimate_frf(T_S, U_V, response(u_seen), OMEGA)
    assert nonlinear.coherence[BAND].mean() < linear.coherence[BAND].mean() - 0.02
    assert nonlinear.coherence[BAND].min() < 0.97
    # The describing-function effect: the dead zone lowers the gain.
    assert np.median(np.abs(nonlinear.H[BAND] / linear.H[BAND])) < 0.9


def test_input_noise_biases_h1_low_as_theory_predicts():
    # The H1 bias is an expectation over averages of stationary signals, so the
    # excitation here is band-limited random noise (a sweep gives each
    # frequency only a few windows' worth of averages).
    sos = sps.butter(2, 18.85 / (2 * np.pi), fs=1 / DT, output="sos")
    u = sps.sosfilt(sos, white(1.0, 5))
    noise = sps.sosfilt(sos, white(1.0, 7)) * 0.7  # on the measured input only
    y = response(u)
    options = dict(include_record=False, window_lengths_s=[10.0])  # H1 proper, many averages
    measured = estimate_frf(T_S, u + noise, y, OMEGA, **options)
    clean_u = estimate_frf(T_S, u, y, OMEGA, **options)
    only_noise = estimate_frf(T_S, noise, y, OMEGA, **options)
    predicted = clean_u.G_uu / (clean_u.G_uu + only_noise.G_uu)  # |H1| = |H| G_uu/(G_uu + G_nn)
    observed = np.abs(measured.H) / np.abs(true_h())
    averaged = (OMEGA >= 3.8) & (OMEGA <= 7.5)  # where a 10 s window holds 6 periods
    assert 0.6 < np.median(predicted[averaged]) < 0.75  # a real bias to detect: about 1/(1 + 0.49)
    np.testing.assert_allclose(np.median(observed[averaged] / predicted[averaged]), 1.0, atol=0.06)
    np.testing.assert_allclose(observed[averaged], predicted[averaged], rtol=0.2)  # ~13 averages
    # Output noise, by contrast, leaves H1 unbiased.
    rms = np.sqrt(np.mean(y ** 2))
    output_noisy = estimate_frf(T_S, u, y + white(0.7 * rms, 9), OMEGA, **options)
    np.testing.assert_allclose(np.median(np.abs(output_noisy.H[averaged]) / np.abs(true_h()[averaged])), 1.0,
                               atol=0.03)


def test_random_error_formula():
    np.testing.assert_allclose(random_error(0.5, 8), np.sqrt(0.5) / (np.sqrt(0.5) * 4))
    assert random_error(1.0, 3) == 0.0


@pytest.mark.parametrize("case,message", [
    ("nan", "NaN"), ("backwards", "not strictly increasing"), ("uneven", "not uniformly sampled"),
    ("short", "at least 16 samples")])
def test_unusable_records_are_rejected(case, message):
    t, u, y = T_S[:100].copy(), U_V[:100].copy(), U_V[:100].copy()
    if case == "nan":
        y[10] = np.nan
    elif case == "backwards":
        t[50] = t[48]
    elif case == "uneven":
        t = t * (1 + 0.1 * (np.arange(100) > 50))
    else:
        t, u, y = t[:5], u[:5], y[:5]
    with pytest.raises(UserError, match=message):
        uniform_record(t, u, y, "rig.csv")
