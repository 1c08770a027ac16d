"""The worst case over a whole parameter box (issue 15): the exact edge method
against dense grids, the edge theorem, parametric families, default structures."""
import itertools
from pathlib import Path

import numpy as np
import pytest

from hydrosize.lti import ExpressionError, UncertainPlant, Zpk
from hydrosize.qft.certify import certify, mobius_extremes, robust_stability, segment_crossing

def _table61():
    from hydrosize.qft.design import build_requirements
    from hydrosize.specs import load_case
    qft = load_case(Path(__file__).resolve().parents[1] / "configs" / "qft_table61_auto.yaml").spec.qft
    return (qft.family.uncertain_plant(), *build_requirements(qft))


# Table 6.1's family and specs (configs/qft_table61_auto.yaml).
TABLE61, SPECS, TRACKING = _table61()
# The design the seeds once returned and called "all specs met" (issue 15's false verdict).
OLD_C = Zpk(2.35133e+06, (3.823, 4.126), (0.001917, 75.76), (), (), 1)
OLD_F = Zpk(1.0, (1e4,), (3.802, 3.802))


def test_the_extremes_of_a_moebius_function_on_a_segment_are_found_exactly():
    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, 20001)
    for _ in range(50):
        a, b, c, d = rng.normal(size=4) + 1j * rng.normal(size=4)
        c += 3.0                                          # keep the denominator off zero
        value = np.abs(a + b * t) / np.abs(c + d * t)
        hi, t_hi, lo, t_lo = mobius_extremes(a, b, c, d)
        # Exact: never inside the sampled range, and within the sampling's resolution of it.
        assert value.max() * (1 - 1e-12) <= hi <= value.max() * (1 + 1e-4)
        assert value.min() * (1 - 1e-4) <= lo <= value.min() * (1 + 1e-12)
        assert abs(a + b * t_hi) / abs(c + d * t_hi) == pytest.approx(hi)


def test_the_old_design_fails_tracking_at_the_edge_plant_a_dense_grid_confirms():
    w = np.geomspace(0.37, 7.5, 200)
    cert = certify(OLD_C, TABLE61, SPECS, TRACKING, w, prefilter=OLD_F)
    tracking = cert.spec("tracking")
    assert cert.method == "edges (exact)"
    # Issue 15: -0.097 dB at 0.49 rad/s on b1 = 0.11748, a1 = 14.39, a0 = 47.45, b0 about 5 % along its range.
    assert tracking.margin_db_refined == pytest.approx(-0.097, abs=0.003)
    assert 0.45 < tracking.frequency_rad_s_refined < 0.55
    b1, b0, a1, a0 = tracking.parameters_refined
    assert (b1, a1, a0) == pytest.approx((0.11748, 14.39, 47.45)) and 0.03 < b0 < 0.1
    # A 21^4 grid over the box never finds a worse plant (the edges are the worst case) and comes
    # within its resolution of it.
    grid = np.array(list(itertools.product(*(np.linspace(lo, hi, 21) for lo, hi in zip(TABLE61.low, TABLE61.high)))))
    wk = np.array([tracking.frequency_rad_s_refined])
    N, D = TABLE61.polynomials_at(grid, 1j * wk)
    L = OLD_C.response(wk) * N / D
    t_db = 20 * np.log10(np.abs(OLD_F.response(wk) * L / (1 + L)))
    margin = np.minimum(20 * np.log10(np.abs(TRACKING.upper(wk))) - t_db, t_db - 20 * np.log10(np.abs(TRACKING.lower(wk))))
    assert margin.min() >= tracking.margin_db_refined - 1e-9
    assert margin.min() <= tracking.margin_db_refined + 0.02


def test_exact_extremes_over_the_box_bound_every_sampled_plant():
    rng = np.random.default_rng(7)
    w = np.geomspace(0.1, 300, 60)
    cert = certify(OLD_C, TABLE61, SPECS, TRACKING, w)
    q = TABLE61.unit_to_box(rng.uniform(size=(4000, 4)))
    N, D = TABLE61.polynomials_at(q, 1j * w)
    L = OLD_C.response(w) * N / D
    t_db = 20 * np.log10(np.abs(L / (1 + L)))
    assert np.all(t_db.max(axis=0) <= cert.tracking_high_db + 1e-9)
    assert np.all(t_db.min(axis=0) >= cert.tracking_low_db - 1e-9)
    assert np.all(20 * np.log10(1.6) - t_db.max(axis=0) >= cert.spec("robust_stability").margin_db - 1e-9)


def test_a_segment_that_crosses_the_imaginary_axis_is_found():
    # (s + 1)^3 to s^3 + 0.1 s^2 + 3 s + 1: the ends are stable (the second barely not: check),
    # a point between has roots on the axis.
    p0 = np.poly([-1, -1, -1])
    p1 = np.array([1.0, 0.2, 3.0, 1.0])          # a2 a1 = 0.6 < a0 = 1: unstable end
    assert np.roots(p1).real.max() > 0
    hit = segment_crossing(p0, p1)
    assert hit is not None
    t, w = hit
    assert np.abs(np.polyval(p0 + t * (p1 - p0), 1j * w)) < 1e-8
    assert segment_crossing(p0, np.poly([-2, -3, -1])) is None


def test_the_edge_theorem_verdict_agrees_with_a_dense_grid():
    for gain in (1e2, 1e5, 1e7):
        controller = Zpk(gain, (4.0,), (60.0, 0.01), (), (), 1)
        verdict = robust_stability(controller, TABLE61)
        grid = TABLE61.unit_to_box(np.array(list(itertools.product(np.linspace(0, 1, 7), repeat=4))))
        num_g, den_g = controller.num_den()
        num, den = TABLE61.coefficients(grid)
        worst = max(np.roots(np.polyadd(np.polymul(den_g, d), np.polymul(num_g, n))).real.max()
                    for n, d in zip(num, den))
        assert verdict.proven and verdict.method == "edge theorem (exact)"
        assert verdict.stable == (worst < 0)
        assert -verdict.margin_per_s >= worst - 1e-9


def test_parametric_families_are_written_with_expressions_and_refused_outside_the_grammar():
    plant = UncertainPlant.from_expressions({"k": (1, 10), "a": (1, 10)}, ["k*a"], [1, "a", 0])
    assert not plant.affine and plant.multilinear
    num, den = plant.coefficients(np.array([[2.0, 3.0]]))
    assert num.tolist() == [[6.0]] and den.tolist() == [[1.0, 3.0, 0.0]]
    for bad, message in [("k*b", "unknown parameter 'b'"), ("__import__('os')", "only numbers"),
                         ("k/a", "divide only by a constant"), ("k**a", "integer exponent")]:
        with pytest.raises(ExpressionError, match=message):
            UncertainPlant.from_expressions({"k": (1, 10), "a": (1, 10)}, [bad], [1, "a", 0])


def test_a_parametric_spec_needs_no_circuit_and_names_its_errors():
    from pydantic import ValidationError

    from hydrosize.specs import CaseSpec
    family = {"kind": "parametric", "parameters": {"k": [1, 10], "a": [1, 10]}, "numerator": ["k*a"],
              "denominator": [1, "a", 0]}
    spec = CaseSpec.model_validate({"qft": {"family": family}})
    assert spec.qft.family.uncertain_plant().names == ("k", "a")
    for change, message in [({"numerator": ["k*c"]}, "unknown parameter"),
                            ({"parameters": {"k": [10, 1], "a": [1, 10]}}, "low > high"),
                            ({"denominator": ["a - 5", 1, 0]}, "leading denominator coefficient reaches zero"),
                            ({"nominal": {"k": 20, "a": 1}}, "outside")]:
        with pytest.raises(ValidationError, match=message):
            CaseSpec.model_validate({"qft": {"family": {**family, **change}}})


def test_the_integrator_count_follows_the_plant_type_and_the_tracking_spec():
    from hydrosize.qft.design import build_families, default_integrators
    from hydrosize.specs import CaseSpec
    tracking = {"lower": {"num": [120], "den": [1, 17, 82, 120]}, "upper": {"num": [0.6584, 19.752],
                                                                          "den": [1, 4, 19.752]},
                "band_rad_s": [0.1, 10]}
    type_one = {"kind": "parametric", "parameters": {"k": [1, 10], "a": [1, 10]}, "numerator": ["k*a"],
                "denominator": [1, "a", 0]}
    type_zero = {"kind": "intervals", "numerator": [[1, 2]], "denominator": [1, [1, 3]]}
    for family, expected in [(type_one, 0), (type_zero, 1)]:
        qft = CaseSpec.model_validate({"qft": {"family": family, "specs": {"tracking": tracking}}}).qft
        design, _ = build_families(qft, ".")
        assert default_integrators(qft, design, qft.family.uncertain_plant()) == expected
    qft = CaseSpec.model_validate({"qft": {"family": type_zero}}).qft      # no tracking: no integrator asked for
    assert default_integrators(qft, build_families(qft, ".")[0]) == 0


CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_the_parametric_benchmark_designs_to_the_published_optimum_and_passes_a_dense_check():
    from hydrosize.qft import design_qft
    from hydrosize.specs import load_case
    result = design_qft(load_case(CONFIGS / "qft_benchmark_parametric.yaml"))
    assert result.controller.integrators == 0                  # the plant is type 1 already
    assert result.all_specs_met and result.analysis.over_box
    assert result.controller.hf_gain_db <= 131.0               # the published global optimum: 130.8 dB
    # Independently: a 101 x 101 grid of (k, a) on 2000 frequencies.
    k, a = (g.ravel() for g in np.meshgrid(np.linspace(1, 10, 101), np.linspace(1, 10, 101)))
    w = np.geomspace(0.01, 1e4, 2000)
    s = 1j * w
    L = result.controller.response(w)[None, :] * (k * a)[:, None] / (s[None, :] * (s[None, :] + a[:, None]))
    T = L / (1 + L)
    assert np.abs(T).max() <= 1.2 * (1 + 1e-6)
    band = (w >= 0.1) & (w <= 10)
    ft = 20 * np.log10(np.abs(result.prefilter.response(w)[None, :] * T))[:, band]
    sb = s[band]
    upper = 20 * np.log10(np.abs((0.6584 * sb + 19.752) / (sb ** 2 + 4 * sb + 19.752)))
    lower = 20 * np.log10(np.abs(120 / (sb ** 3 + 17 * sb ** 2 + 82 * sb + 120)))
    assert (upper - ft).min() >= -1e-6 and (ft - lower).min() >= -1e-6


@pytest.mark.parametrize("name, ceiling_db", [("qft_table61_auto", 75.0), ("qft_table62_auto", 105.0)])
def test_the_continuous_table_designs_are_certified_below_their_targets(name, ceiling_db):
    # Issue 15's targets are for the continuous loop (sampled at 1 kHz the same box costs more: the
    # shipped configs' sampled designs, docs/qft.md), on the classic high-frequency gain.
    import yaml

    from hydrosize.qft import design_qft
    from hydrosize.specs import CaseSpec
    data = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
    data["qft"].pop("discretise")
    data["qft"]["controller"]["cost"] = "high_frequency_gain"
    result = design_qft(CaseSpec.model_validate(data))
    assert result.all_specs_met and result.analysis.over_box and result.search.converged
    assert result.controller.hf_gain_db <= ceiling_db
    assert {r.method for r in result.analysis.rows if r.worst_parameters} == {"edges (exact)", "edge theorem (exact)"}


def test_the_artefact_stores_the_worst_plant_of_every_spec_at_every_frequency(tmp_path):
    from hydrosize.qft import QftResult, design_qft
    from hydrosize.specs import load_case
    result = design_qft(load_case(CONFIGS / "qft_table61_published.yaml"))
    result.write(tmp_path / "qft.h5")
    again = QftResult.read(tmp_path / "qft.h5")
    assert again.analysis.parameter_names == ("b1", "b0", "a1", "a0")
    margin = next(m for m in again.analysis.margins if m.name == "robust_stability")
    w = margin.frequency_rad_s
    rows = np.flatnonzero(np.isfinite(margin.margin_db))[::40]
    N, D = TABLE61.polynomials_at(margin.worst_parameters[rows], 1j * w[rows])
    L = again.controller.response(w[rows]) * np.diag(N) / np.diag(D)
    # Each stored plant reaches the stored margin at its frequency.
    assert np.allclose(20 * np.log10(1.6) - 20 * np.log10(np.abs(L / (1 + L))), margin.margin_db[rows], atol=1e-9)
    row = again.analysis.row("tracking")
    assert not row.met and row.method == "edges (exact)" and len(row.worst_parameters) == 4
    assert "worst: tracking -4.385 dB at 7.5 rad/s with b1=0.11748" in again.verdict()


def test_review_cases_a_family_that_is_not_multilinear_is_never_proven_stable_and_zeros_on_an_edge_are_exact():
    # (a - 2)^2 - 2 is not multilinear: the vertex hull says nothing, and at a = 2 the loop
    # s^2 + s - 1 is unstable (the hull once called it proven stable).
    plant = UncertainPlant.from_expressions({"a": [0, 4]}, [1], [1, 1, "(a-2)**2 - 2"])
    verdict = robust_stability(Zpk(1.0), plant)
    assert not verdict.stable and not verdict.proven and verdict.worst_parameters[0] == pytest.approx(2.0, abs=1e-3)
    # An edge where D(jw) = 0 (no damping at a1 = 0): S and C S pass through zero there, and the
    # exact extremes agree with a 101^2 grid (they once came out -inf).
    from hydrosize.qft.requirements import Requirement, Weight
    plant = UncertainPlant.from_intervals([1.0], [1, [0, 1], [1, 4]])
    reqs = [Requirement("sensitivity", Weight(2.0)), Requirement("effort", Weight(100.0))]
    controller = Zpk(2.0, (1.0,), (20.0,), (), (), 0)
    w = np.geomspace(0.1, 100, 300)
    cert = certify(controller, plant, reqs, None, w)
    q = plant.unit_to_box(np.array(np.meshgrid(np.linspace(0, 1, 101), np.linspace(0, 1, 101))).reshape(2, -1).T)
    N, D = plant.polynomials_at(q, 1j * w)
    C = controller.response(w)
    grid = {"sensitivity": 20 * np.log10(2) - 20 * np.log10(np.abs(D / (D + C * N))).max(),
            "effort": 40 - 20 * np.log10(np.abs(C * D / (D + C * N))).max()}
    for spec in cert.specs:
        assert np.isfinite(spec.margin_db_refined) and spec.margin_db_refined <= grid[spec.name] + 1e-9
        assert spec.margin_db_refined >= grid[spec.name] - 0.01


@pytest.mark.parametrize("text, message", [("1/0", "ZeroDivisionError"), ("((9**8)**8)**8", "OverflowError"),
                                           ("k+" * 300 + "k", "longer than 400 characters")])
def test_expressions_that_cannot_be_evaluated_are_refused_by_name(text, message):
    with pytest.raises(ExpressionError, match=message):
        UncertainPlant.from_expressions({"k": (1, 2)}, [text], [1, 1])
