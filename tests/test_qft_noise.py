"""The noise-band gain: the controller's peak gain where sensor noise reaches
the pump command, what the automatic search minimises (issue 30, item 2)."""
from pathlib import Path

import numpy as np
import pytest

from hydrosize.lti import Zpk
from hydrosize.lti.discrete import discretise
from hydrosize.qft.analysis import measure_noise_band
from hydrosize.qft.noise import CONTINUOUS_BAND_DECADES, noise_band, noise_band_gain

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

# The shipped automatic designs before the noise-band cost (commit 6c7344a): least high-frequency
# gain (79.0 and 119.6 dB), zeros pushed to the corner range's top.
BEFORE = {"qft_table61_auto": Zpk(47073.37393421906, (57.164495169101016, 1e5),
                                  (1035.4738709342193, 1045.5542022563864), integrators=1),
          "qft_table62_auto": Zpk(11412.66305045101, (12.474826639194399, 15.861124803244554),
                                  (60.877677082547095, 272.19686743268954), integrators=1)}


def _dense_peak_db(response, band, points=200_000):
    w = np.geomspace(band[0], band[1], points)
    return float(20 * np.log10(np.abs(response(w))).max())


@pytest.mark.parametrize("controller, band", [
    (Zpk(50.0, (3.0,), (400.0,), integrators=1), (20.0, 2000.0)),       # PI and a lag pole: peak at the low end
    (Zpk(2.0, (10.0, 10.0), (300.0, 5000.0), integrators=1), (5.0, 1e5)),  # lead: peak inside the band
    (Zpk(2.0, (10.0,), (1e6,)), (1.0, 1e4)),                               # rising to the band's top
])
def test_the_noise_band_gain_is_the_controllers_peak_over_the_band(controller, band):
    found = noise_band_gain(controller.response, band)
    assert found.band_rad_s == band
    assert found.gain_db == pytest.approx(_dense_peak_db(controller.response, band), abs=0.02)
    assert band[0] <= found.frequency_rad_s <= band[1]
    assert 20 * np.log10(abs(controller.response(np.array([found.frequency_rad_s]))[0])) == pytest.approx(
        found.gain_db, abs=0.02)


def test_the_band_runs_from_crossover_to_nyquist_or_two_decades_or_as_stated():
    assert noise_band(30.0, sample_time_s=1e-3) == (30.0, pytest.approx(np.pi * 1e3))
    assert noise_band(30.0) == (30.0, pytest.approx(30.0 * 10 ** CONTINUOUS_BAND_DECADES))
    assert noise_band(30.0, 1e-3, stated_rad_s=(5.0, 500.0)) == (5.0, 500.0)
    # No crossover and no stated band: nothing to measure, said as NaN (not a number that looks real).
    assert np.isnan(measure_noise_band(Zpk(1.0).response, np.nan).gain_db)
    with pytest.raises(ValueError, match="noise band"):
        noise_band_gain(Zpk(1.0).response, (10.0, 1.0))


def _table61_search(cost):
    from hydrosize.qft import loopshaping as ls
    from hydrosize.qft.design import build_families, build_requirements, design_frequencies
    from hydrosize.specs import load_case

    case = load_case(CONFIGS / "qft_table61_auto.yaml")
    qft = case.spec.qft
    requirements, tracking = build_requirements(qft)
    family, _ = build_families(qft, case.base_dir)
    sampling = ls.Sampling(qft.discretise.sample_time_s)
    freqs = design_frequencies(qft, family)
    freqs = freqs[freqs < 0.98 * sampling.nyquist_rad_s]
    structure = ls.ControllerStructure(1, 2, 2)
    nominal = family.nominal_index
    noise = ls.NoiseCost.build(family, freqs, sampling, enabled=cost == "noise_band")
    search = ls._GainSearch(ls._template(family, freqs, sampling), requirements, tracking, structure,
                            np.trim_zeros(family.num[nominal], "f"), family.den[nominal], 0.2, 0.15, sampling, noise)
    return search, structure, sampling, family


def test_a_zero_pushed_to_the_corner_bound_no_longer_lowers_the_cost():
    # Table 6.1's design before this cost: a zero at the top of the corner range (1e5 rad/s) took
    # 20 dB off the high-frequency gain for every decade it moved, with the gain in the band
    # where noise reaches the command unchanged. The noise-band cost follows the band's gain.
    noise_search, structure, sampling, family = _table61_search("noise_band")
    classic_search, *_ = _table61_search("high_frequency_gain")
    nominal = family.take([family.nominal_index])
    costs, classic = [], []
    for zero in (1e3, 1e4, 1e5):
        corners = np.log10([57.16, zero, 1035.5, 1045.6])
        log_gain, cost = noise_search.gain(corners)
        costs.append(cost)
        classic.append(classic_search.gain(corners)[1])
        # The cost is C(z)'s peak from the sampled loop's crossover to Nyquist, measured independently.
        controller = structure.controller(np.r_[log_gain, corners])
        w = np.geomspace(1.0, sampling.nyquist_rad_s, 20_000)
        loop = controller.response(sampling.warped(w)) * sampling.plant_response(nominal, w)[0]
        crossover = w[np.flatnonzero(np.abs(loop) >= 1)[-1]]
        sampled = discretise(controller, sampling.sample_time_s, "tustin", None)
        assert cost == pytest.approx(_dense_peak_db(sampled.response, (crossover, sampling.nyquist_rad_s)), abs=0.05)
    assert classic[0] - classic[2] == pytest.approx(40.0, abs=0.5)     # the classic cost: bought
    assert abs(costs[0] - costs[2]) < 0.5                               # the noise-band cost: not


def test_the_population_cost_is_each_members_cost():
    search, *_ = _table61_search("noise_band")
    rng = np.random.default_rng(3)
    corners = np.log10([57.16, 1e4, 1035.5, 1045.6])[:, None] + rng.uniform(-1.5, 1.5, (4, 40))
    together = search.costs(corners)
    one_by_one = [search.cost(corners[:, m]) for m in range(corners.shape[1])]
    np.testing.assert_allclose(together, one_by_one, rtol=0, atol=1e-9)
    assert np.any(together >= 1e3) and np.any(together < 1e3)         # infeasible shapes among them too


@pytest.mark.parametrize("name", ["qft_table61_auto", "qft_table62_auto"])
def test_the_shipped_designs_cost_no_more_noise_than_before_and_report_it(name, tmp_path):
    from hydrosize.qft import QftResult, design_qft
    from hydrosize.specs import load_case

    result = design_qft(load_case(CONFIGS / f"{name}.yaml"))
    assert result.all_specs_met and result.search.converged
    ts = result.controller_discrete.sample_time_s
    # No corner above the sampled controller's Nyquist frequency.
    corners = np.r_[result.controller.zeros_rad_s, result.controller.poles_rad_s]
    assert corners.max() <= np.pi / ts * (1 + 1e-9)
    # The controller that runs: C(z) from its loop's crossover to Nyquist.
    noise = result.noise_band
    assert noise.band_rad_s[1] == pytest.approx(np.pi / ts)
    assert noise.gain_db == pytest.approx(_dense_peak_db(result.controller_discrete.response, noise.band_rad_s),
                                          abs=0.05)
    # At the user's budget (the shipped config), no worse than the design before this cost, on its
    # own measure over the same band.
    before = discretise(BEFORE[name], ts, "tustin", None)
    before_db = _dense_peak_db(before.response, noise.band_rad_s)
    assert noise.gain_db <= before_db + 1e-6, (noise.gain_db, before_db)
    # Printed and stored, and read back the same.
    assert any("noise-band gain" in line for line in result.summary()[:1])
    assert result.metrics()["noise_band_gain_db"] == noise.gain_db
    path = result.write(tmp_path / "qft.h5")
    back = QftResult.read(path)
    assert back.noise_band == noise and back.continuous_noise_band == result.continuous_noise_band


def test_a_stated_noise_band_is_checked_against_nyquist():
    from pydantic import ValidationError

    from hydrosize.specs import CaseSpec
    base = {"family": {"kind": "intervals", "numerator": [[1, 2]], "denominator": [1, [1, 3]]}}
    with pytest.raises(ValidationError, match="above the Nyquist frequency"):
        CaseSpec.model_validate({"qft": {**base, "noise_band_rad_s": [10, 5000],
                                         "discretise": {"sample_time_s": 0.001}}})
    with pytest.raises(ValidationError, match="0 < low < high"):
        CaseSpec.model_validate({"qft": {**base, "noise_band_rad_s": [100, 10]}})


def test_the_prefilter_search_finds_the_known_optimum_of_its_closed_form_score():
    # The prefilter search scores |F| in closed form, a generation at a time. The window is a
    # reachable F from 1 dB below to 1.5 dB above: the best F is it raised by 0.25 dB, 1.25 dB
    # inside everywhere.
    from hydrosize.qft.prefilter import PrefilterWindow, design_prefilter

    w = np.geomspace(0.37, 7.5, 60)
    target = Zpk(1.0, (20.0,), (3.0, 5.0))
    f_db = 20 * np.log10(np.abs(target.response(w)))
    window = PrefilterWindow(w, f_db - 1.0, f_db + 1.5)
    design = design_prefilter(window)
    assert design.worst_margin_db == pytest.approx(1.25, abs=1e-3)
    assert design.prefilter.gain == pytest.approx(10 ** (0.25 / 20), rel=1e-3)
    np.testing.assert_allclose(sorted(design.prefilter.poles_rad_s), [3.0, 5.0], rtol=1e-2)


def test_a_loop_without_a_crossover_says_it_has_no_noise_band_gain():
    # C1 sampled at 1 kHz: its loop is above 0 dB up to Nyquist (crossover 3.8e4 rad/s).
    gain = measure_noise_band(Zpk(1.0).response, np.nan, 1e-3)
    assert "none" in gain.describe() and "nan" not in gain.describe()
