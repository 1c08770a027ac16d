"""The search's least gain against the exact bounds, and the automatic
loop shaping on the toolbox benchmark family with a sensitivity spec."""
import numpy as np
import pytest

from hydrosize.qft.bounds import compute_bounds
from hydrosize.qft.family import family_from_list
from hydrosize.qft.loopshaping import ControllerStructure, auto_design
from hydrosize.qft.requirements import Requirement, Tracking, Weight
from hydrosize.qft.templates import compute_template
from hydrosize.lti import Zpk


def benchmark_family(levels=3):
    k, a, b = np.meshgrid(np.linspace(1, 10, levels), np.linspace(1, 5, levels), np.linspace(20, 30, levels),
                          indexing="ij")
    k, a, b = k.ravel(), a.ravel(), b.ravel()
    order = np.argsort(~((k == 1) & (a == 1) & (b == 30)))
    k, a, b = k[order], a[order], b[order]
    return family_from_list([[x] for x in k], [np.polymul([1, ai], [1, bi]) for ai, bi in zip(a, b)])


SPECS = [Requirement("robust_stability", Weight(1.2)),
         Requirement("sensitivity", Weight(num=(2.0, 0.0), den=(1.0, 0.5)), 0.0, 50.0),
         Requirement("effort", Weight(300.0)),
         Requirement("input_disturbance", Weight(0.05), 0.0, 2.0)]
TRACKING = Tracking((1.0,), (1 / 4.0, 1.0), (1.0,), (1 / 100.0, 2 * 0.8 / 10.0, 1.0), 0.1, 10.0)
assert np.all(TRACKING.spread_db(np.geomspace(0.1, 10.0, 400)) >= 0)  # feasible: T_U above T_L


def test_the_least_gain_clears_the_exact_merged_bounds_and_no_lower_gain_of_its_gap_does():
    from pathlib import Path

    from hydrosize.qft.design import build_families, build_requirements, design_frequencies
    from hydrosize.qft.loopshaping import _GainSearch
    from hydrosize.specs import load_case
    case = load_case(Path(__file__).resolve().parents[1] / "configs" / "qft_table61_auto.yaml")
    qft = case.spec.qft
    requirements, tracking = build_requirements(qft)
    family, _ = build_families(qft, case.base_dir)
    template = compute_template(family, design_frequencies(qft, family))
    structure = ControllerStructure(integrators=1, real_zeros=2, real_poles=2)
    num_p0, den_p0 = np.trim_zeros(family.num[0], "f"), family.den[0]
    margin_db = 0.2
    search = _GainSearch(template, requirements, tracking, structure, num_p0, den_p0, margin_db, 0.15)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(30):
        # Shapes around the Table 6.1 designs' (zeros near 4 rad/s, poles near 0.01 and 70 rad/s).
        corners = np.log10([4.0, 4.0, 0.01, 70.0]) + rng.uniform(-0.5, 0.5, 4)
        log_gain, _ = search.gain(corners)
        if log_gain == search.INFEASIBLE_LOG_GAIN:
            continue                                    # no stable gain in the first gaps
        checked += 1
        for x, below in ((log_gain, False), (log_gain - 0.02, True)):
            g = structure.controller(np.r_[x, corners])
            loop = g.response(template.frequency_rad_s) * template.nominal
            exact = compute_bounds(template, requirements, tracking, phase_deg=np.degrees(np.angle(loop))[:, None],
                                   tracking_slack_fraction=0.15)
            m_db = 20 * np.log10(np.abs(loop))[:, None]
            worst = min(float(b.margin_db(m_db)[:, 0].min()) for b in exact.per_spec.values())
            if not below:
                # Outside every plant's (pair's) forbidden interval, by the clearance asked for.
                assert worst >= margin_db - 1e-6, (corners, x, worst)
            else:
                # Just below: inside the clearance of a bound, or nominally unstable (a later gap).
                num_g, den_g = g.num_den()
                char = np.polyadd(np.convolve(den_g, den_p0), np.convolve(num_g, num_p0))
                assert worst < margin_db + 1e-6 or np.roots(char).real.max() >= 0, (corners, x, worst)
    assert checked >= 15
    # The compiled real-corner path is the general one (loop and polynomials built in Python).
    for _ in range(30):
        corners = np.log10([4.0, 4.0, 0.01, 70.0]) + rng.uniform(-1.0, 1.0, 4)
        compiled = search.gain(corners)
        general = search.gain_of_shape(structure.controller(np.r_[0.0, corners]))
        assert compiled[0] == pytest.approx(general[0], abs=1e-9) and compiled[1] == pytest.approx(general[1], abs=1e-7)


def test_automatic_design_meets_stability_and_sensitivity_on_the_benchmark_family():
    family = benchmark_family()
    dense = benchmark_family(levels=5)
    specs = SPECS[:2]
    w = np.geomspace(0.01, 1e4, 600)
    result = auto_design(family, np.geomspace(0.1, 1000, 16), specs, None,
                         ControllerStructure(integrators=1, real_zeros=1, real_poles=1),
                         check_family=dense, check_frequency_rad_s=w, maxiter=60)
    assert result.converged
    # Independent check on the dense set: |T| <= 1.2 everywhere, |S| <= 2|s/(s+0.5)| up to 50 rad/s,
    # every closed loop stable.
    s = 1j * w
    num_g, den_g = result.controller.num_den()
    G = np.polyval(num_g, s) / np.polyval(den_g, s)
    for num, den in zip(dense.num, dense.den):
        L = G * np.polyval(num, s) / np.polyval(den, s)
        assert np.abs(L / (1 + L)).max() <= 1.2 * (1 + 1e-9)
        band = w <= 50
        assert np.all(np.abs(1 / (1 + L))[band] <= np.abs(2 * s / (s + 0.5))[band] * (1 + 1e-9))
        char = np.polyadd(np.polymul(den_g, den), np.polymul(num_g, num))
        assert np.roots(char).real.max() < 0


def test_the_compiled_hurwitz_check_agrees_with_numpy_roots():
    from hydrosize.qft.loopshaping import _hurwitz

    rng = np.random.default_rng(5)
    for degree in range(1, 8):
        for _ in range(40):
            char = rng.uniform(0.1, 3.0, degree + 1) * rng.choice([1.0, 1.0, 1.0, -1.0], degree + 1)
            assert _hurwitz(char) == bool(np.roots(char).real.max() < 0), char
    assert not _hurwitz(np.array([1.0, 2.0, 0.0]))      # a root at the origin
    assert _hurwitz(np.array([0.0, 1.0, 2.0]))           # leading zeros are not roots
