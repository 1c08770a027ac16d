"""The search's compiled penalty against the exact bounds, and the automatic
loop shaping on the toolbox benchmark family with a sensitivity spec."""
import numpy as np

from hydrosize.qft.bounds import MarginEvaluator, compute_bounds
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


def test_compiled_penalty_agrees_with_the_exact_merged_bounds():
    template = compute_template(benchmark_family(), np.geomspace(0.1, 200, 12))
    evaluator = MarginEvaluator(template, SPECS, TRACKING)
    rng = np.random.default_rng(3)
    for _ in range(40):
        g = Zpk(10 ** rng.uniform(0, 4), (10 ** rng.uniform(-1, 2),), (10 ** rng.uniform(0, 3),),
                integrators=int(rng.integers(0, 2)))
        loop = g.response(template.frequency_rad_s) * template.nominal
        fast = evaluator.fast_margins(loop)
        slow = evaluator.margins(loop)
        # The exact bound at the loop's own phase, merged over plants.
        phase = np.degrees(np.angle(loop))[:, None]
        exact = compute_bounds(template, SPECS, phase_deg=phase)
        m_db = 20 * np.log10(np.abs(loop))[:, None]
        for name in slow:
            assert np.allclose(fast[name], slow[name], rtol=1e-7, atol=1e-7), name
            if name == "tracking":
                continue
            merged = exact.per_spec[name].margin_db(m_db)[:, 0]
            # Same side of the bound; outside, the same distance.
            assert np.array_equal(fast[name] >= 0, merged >= 0), name
            out = merged > 0
            assert np.allclose(fast[name][out], merged[out], rtol=1e-7), name
        # Tracking: the sign is the spread test over every template point.
        loops = loop[:, None] * template.ratio()
        t_db = 20 * np.log10(np.abs(loops / (1 + loops)))
        ok = (t_db.max(axis=1) - t_db.min(axis=1)) <= TRACKING.spread_db(template.frequency_rad_s)
        on = TRACKING.applies(template.frequency_rad_s)
        assert np.array_equal((fast["tracking"] >= 0)[on], ok[on])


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
