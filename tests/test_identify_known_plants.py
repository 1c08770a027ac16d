"""Known plants at the corners of Tables 6.1/6.2, simulated linearly under the
thesis chirp with 5 % output noise: the fit reproduces the band, recovers every
coefficient the band determines, and flags those it cannot; the flags and
intervals follow the record's noise."""

import numpy as np
import pytest
import yaml
from scipy import signal as sps

from conftest import THESIS_TABLES
from hydrosize.identify.fit import fit_transfer_function, identify_response, time_domain_check
from hydrosize.identify.frf import estimate_frf, log_grid
from hydrosize.sim.signals import chirp
from hydrosize.specs import IdentifyChirp

TABLES = yaml.safe_load(THESIS_TABLES.read_text())["identified_family"]
# Four of each table's 16 corners: all low, all high, and the two that put a
# slow pole or a fast pole-zero pair outside the band (the hardest to fit).
PICKS = [(0, 0, 0, 0), (1, 1, 1, 1), (0, 1, 1, 0), (1, 0, 0, 1)]
CORNERS = [(table, tuple(TABLES[table][k][i] for k, i in zip(("b1", "b0", "a1", "a0"), pick)))
           for table in ("configuration_1", "configuration_2") for pick in PICKS]
T_S = np.arange(0, 70.0 + 1e-9, 1e-3)  # the model's output rate
U_V = chirp(T_S, IdentifyChirp(amplitude_v=2.68))
OMEGA = log_grid(0.376, 18.85, 100)


def noisy_response(num, den, noise=0.05, seed=1, t=T_S, u=U_V):
    """lsim of num/den under u plus white output noise of ``noise`` times rms(y)."""
    _, y, _ = sps.lsim((num, den), u, t)
    rng = np.random.default_rng(seed)
    return y + noise * np.sqrt(np.mean(y ** 2)) * rng.standard_normal(y.size)


@pytest.mark.parametrize("table,coefficients", CORNERS, ids=[f"{t[-1]}-{'-'.join(f'{c:g}' for c in k)}"
                                                             for t, k in CORNERS])
def test_corner_plants_are_reproduced_and_undetermined_coefficients_flagged(table, coefficients):
    b1, b0, a1, a0 = coefficients
    y = noisy_response([b1, b0], [1, a1, a0])
    _, fit, check = identify_response(T_S, U_V, y, OMEGA)
    # Acceptance asks J < 20 and TIC < 0.1; every corner does far better.
    assert fit.cost < 2.0 and check.tic < 0.05, (fit.cost, check.tic)
    assert fit.n_points >= 60
    true = np.array(coefficients)
    error = np.abs(fit.values / true - 1)
    determined = ~fit.insensitive
    # A determined coefficient's interval is narrow and holds the true value (4 sigma: 1 in 16 000).
    assert np.all(fit.interval_percent[determined] <= 40)
    assert np.all(np.abs(fit.values - true)[determined] <= 4 * fit.standard_error[determined]), \
        dict(zip(fit.names, zip(np.round(100 * error, 1), np.round(fit.interval_percent, 1))))
    # Determined or not, the fitted response matches the true one in the band.
    true_response = np.polyval([b1, b0], 1j * fit.omega_rad_s) / np.polyval([1, a1, a0], 1j * fit.omega_rad_s)
    ratio = fit.response(fit.omega_rad_s) / true_response
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.5
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 2.0
    # A coefficient is flagged exactly when its interval is wide or it sits on the box's edge.
    assert np.array_equal(fit.insensitive, (fit.interval_percent > 40) | fit.on_edge)


def test_slow_pole_and_zero_below_the_band_are_flagged_not_trusted():
    # Table 6.1's low corner: zero at 0.0125 rad/s, poles at 0.105 and 3.45 rad/s.
    b1, b0, a1, a0 = (TABLES["configuration_1"][k][0] for k in ("b1", "b0", "a1", "a0"))
    y = noisy_response([b1, b0], [1, a1, a0])
    _, fit, _ = identify_response(T_S, U_V, y, OMEGA)
    flags = dict(zip(fit.names, fit.insensitive))
    assert flags["b0"] and not flags["b1"] and not flags["a1"]
    assert fit.interval_percent[fit.names.index("b0")] > 40


def test_the_intervals_and_flags_follow_the_noise():
    # Issue 16: CIFER's bounds were the same at 0.5 %, 5 % and 20 % noise, and a plant whose b0 and a0
    # came back within 1-4 % had both flagged in every realisation.
    num, den = [0.41138, 1.2564], [1, 14.39, 47.45]
    errors, flagged = [], []
    for noise in (0.005, 0.05, 0.2):
        _, fit, _ = identify_response(T_S, U_V, noisy_response(num, den, noise=noise), OMEGA)
        errors.append(fit.standard_error)
        flagged.append(fit.insensitive)
        # Old bounds, for contrast: they do not move with the noise.
    errors = np.array(errors)
    ratio = errors[1:] / errors[:-1]
    # Standard errors scale with the noise (x10 and x4 here), within a factor of 2.
    assert np.all(ratio[0] > 5) and np.all(ratio[0] < 20), ratio
    assert np.all(ratio[1] > 2) and np.all(ratio[1] < 8), ratio
    assert not flagged[0].any() and not flagged[1].any()  # determined at low noise


def test_delay_is_recovered_when_asked_for():
    num, den, delay = [0.41138, 1.2564], [1, 14.39, 47.45], 0.08
    shift = int(round(delay / 1e-3))
    u_late = np.concatenate([np.zeros(shift), U_V[:-shift]])
    y = noisy_response(num, den, u=u_late)
    frf = estimate_frf(T_S, U_V, y, OMEGA)
    without = fit_transfer_function(frf)
    with_delay = fit_transfer_function(frf, fit_delay=True)
    assert abs(with_delay.delay_s - delay) < 0.01
    assert with_delay.cost < without.cost
    np.testing.assert_allclose(with_delay.num, num, rtol=0.05)
    np.testing.assert_allclose(with_delay.den, den, rtol=0.05)


def _delayed(y, delay_s, t=T_S):
    return np.interp(t - delay_s, t, y, left=0.0)


@pytest.mark.parametrize("num, den, delay_s", [([1.0], [1, 3, 2], 0.0), ([1.0], [1, 3, 2], 0.002),
                                                ([0.14, 0.3], [1, 4, 3], 0.0), ([0.14, 0.1], [1, 3.5, 0.2], 0.0)],
                         ids=["b1-zero", "b1-zero-delayed", "lead", "slow-pair"])
def test_a_minimum_phase_fit_is_as_good_as_a_free_one_on_minimum_phase_data(num, den, delay_s):
    # The sign box must not cost a plant whose leading numerator coefficient is ~0 (its linear
    # start may come out either sign), nor one with a small unmodelled delay.
    frf = estimate_frf(T_S, U_V, _delayed(noisy_response(num, den), delay_s), OMEGA)
    held = fit_transfer_function(frf, minimum_phase=True)
    free = fit_transfer_function(frf, minimum_phase=False)
    assert held.cost <= 2 * free.cost + 1.0 and held.cost < 5.0, (held.cost, free.cost)
    assert np.all(held.num >= 0) or np.all(held.num <= 0)
    assert "not minimum phase" not in held.message


def test_data_that_are_not_minimum_phase_keep_the_free_fit_and_say_so():
    # A zero at +10 rad/s: no sign-held numerator fits it.
    frf = estimate_frf(T_S, U_V, noisy_response([-0.1, 1.0], [1, 3, 2]), OMEGA)
    fit = fit_transfer_function(frf, minimum_phase=True)
    assert "not minimum phase" in fit.message and fit.cost < 5.0
    assert np.any(np.real(np.roots(fit.num)) > 0)
