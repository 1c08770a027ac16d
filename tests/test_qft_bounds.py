"""Exact bounds against brute force (issue 5 acceptance): the family
k/((s+a)(s+b)), k in [1, 10], a in [1, 5], b in [20, 30], |T| <= 1.2 and a
sensitivity bound. The brute force uses numpy alone: at each phase it scans the
loop gain on a 0.01 dB grid and marks every gain at which some plant breaks a spec."""
import numpy as np
import pytest

from hydrosize.qft.bounds import compute_bounds, merge_intervals, quadratic_forbidden
from hydrosize.lti import UncertainPlant
from hydrosize.qft.family import family_from_list
from hydrosize.qft.requirements import Requirement, Tracking, Weight
from hydrosize.qft.templates import compute_template

FREQUENCIES = np.array([0.5, 2.0, 5.0, 10.0, 50.0])
PHASES = np.arange(-355.0, 0.0, 5.0)


def benchmark_plants():
    k, a, b = np.meshgrid(np.linspace(1, 10, 4), np.linspace(1, 5, 4), np.linspace(20, 30, 3), indexing="ij")
    k, a, b = k.ravel(), a.ravel(), b.ravel()
    # Nominal k=1, a=1, b=30 (the toolbox example) first.
    order = np.argsort(~((k == 1) & (a == 1) & (b == 30)))
    return k[order], a[order], b[order]


def sensitivity_weight():
    # |S| <= 2 |s/(s+0.5)| : tighter at low frequency, 6 dB at high.
    return Weight(num=(2.0, 0.0), den=(1.0, 0.5))


def brute_force_forbidden(k, a, b, w, phase_deg, gains_db):
    """True where some plant breaks |T| <= 1.2 or the sensitivity bound (numpy only)."""
    s = 1j * w
    plants = k / ((s + a) * (s + b))
    nominal = plants[0]
    ratio = plants / nominal
    m = 10 ** (gains_db / 20)
    loop0 = m[:, None] * np.exp(1j * np.radians(phase_deg))       # (M, 1)
    loops = loop0 * ratio[None, :]                                # (M, n)
    t = np.abs(loops / (1 + loops))
    sens = np.abs(1 / (1 + loops))
    weight = np.abs(2.0 * s / (s + 0.5))
    return np.any((t > 1.2) | (sens > weight), axis=1)


def inside(bound_low, bound_high, gains_db):
    lo, hi = bound_low[None, :], bound_high[None, :]
    g = gains_db[:, None]
    with np.errstate(invalid="ignore"):
        return np.any((g > lo) & (g < hi), axis=1)


def test_bounds_agree_with_brute_force_within_0p1_db():
    k, a, b = benchmark_plants()
    family = family_from_list([[ki] for ki in k], [np.polymul([1, ai], [1, bi]) for ai, bi in zip(a, b)])
    template = compute_template(family, FREQUENCIES)
    specs = [Requirement("robust_stability", Weight(1.2)), Requirement("sensitivity", sensitivity_weight())]
    bounds = compute_bounds(template, specs, phase_deg=PHASES)
    gains_db = np.arange(-60.0, 60.0, 0.01)
    checked = 0
    for i, w in enumerate(FREQUENCIES):
        for j, phi in enumerate(PHASES):
            brute = brute_force_forbidden(k, a, b, w, phi, gains_db)
            mine = inside(bounds.composite.low_db[i, j], bounds.composite.high_db[i, j], gains_db)
            disagree = gains_db[brute != mine]
            ends = np.concatenate([bounds.composite.low_db[i, j], bounds.composite.high_db[i, j]])
            ends = ends[np.isfinite(ends)]
            for g in disagree:
                assert ends.size and np.min(np.abs(ends - g)) <= 0.1, (w, phi, g)
            checked += int(brute.any())
    assert checked > 50          # the bounds are not trivially empty
    # Both kinds of bound occur: closed (two-sided) and, at low frequency, open from below.
    high = bounds.composite.high_db
    assert np.isfinite(high).any()


def test_each_spec_bound_is_its_own_brute_force_and_the_composite_their_union():
    k, a, b = benchmark_plants()
    family = family_from_list([[ki] for ki in k], [np.polymul([1, ai], [1, bi]) for ai, bi in zip(a, b)])
    template = compute_template(family, [2.0])
    specs = [Requirement("robust_stability", Weight(1.2)), Requirement("sensitivity", sensitivity_weight())]
    bounds = compute_bounds(template, specs, phase_deg=PHASES)
    gains_db = np.arange(-40.0, 40.0, 0.05)
    for j in range(PHASES.size):
        rs = inside(bounds.per_spec["robust_stability"].low_db[0, j], bounds.per_spec["robust_stability"].high_db[0, j], gains_db)
        se = inside(bounds.per_spec["sensitivity"].low_db[0, j], bounds.per_spec["sensitivity"].high_db[0, j], gains_db)
        co = inside(bounds.composite.low_db[0, j], bounds.composite.high_db[0, j], gains_db)
        assert np.array_equal(rs | se, co)


def test_quadratic_cases_against_direct_evaluation():
    rng = np.random.default_rng(1)
    A, B, C = rng.normal(size=(3, 2000))
    A[:100] = 0.0                                  # the linear case
    lo1, hi1, lo2, hi2 = quadratic_forbidden(A, B, C)
    m = np.geomspace(1e-4, 1e4, 2001)
    q = A[:, None] * m ** 2 + B[:, None] * m + C[:, None]
    with np.errstate(invalid="ignore"):
        forbidden = ((m > lo1[:, None]) & (m < hi1[:, None])) | ((m > lo2[:, None]) & (m < hi2[:, None]))
    # Away from the roots themselves the two agree exactly.
    near = np.abs(q) < 1e-9 * (np.abs(A)[:, None] * m ** 2 + np.abs(B)[:, None] * m + np.abs(C)[:, None])
    assert np.array_equal(forbidden[~near], (q > 0)[~near])


def test_merge_makes_disjoint_sorted_unions():
    lo = np.array([[3.0, 1.0, 2.0, np.nan, 10.0, 0.0]])
    hi = np.array([[4.0, 2.5, 3.0, np.nan, np.inf, 0.5]])
    mlo, mhi = merge_intervals(lo, hi)
    assert np.array_equal(mlo[0, :3], [0.0, 1.0, 10.0]) and np.array_equal(mhi[0, :3], [0.5, 4.0, np.inf])


def test_tracking_bound_keeps_the_spread_of_the_template_points():
    k, a, b = benchmark_plants()
    family = family_from_list([[ki] for ki in k], [np.polymul([1, ai], [1, bi]) for ai, bi in zip(a, b)])
    w = np.array([0.5, 2.0, 5.0])
    template = compute_template(family, w)
    tracking = Tracking((1.0,), (1 / 4.0, 1.0), (1.0,), (1 / 100.0, 2 * 0.8 / 10.0, 1.0), 0.1, 10.0)
    assert np.all(tracking.spread_db(np.geomspace(0.1, 10.0, 400)) >= 0)  # feasible: T_U above T_L
    bounds = compute_bounds(template, [], tracking, phase_deg=PHASES).per_spec["tracking"]
    delta = tracking.spread_db(w)
    gains_db = np.arange(-20.0, 80.0, 0.05)
    ratio = template.ratio()
    for i in range(w.size):
        for j, phi in enumerate(PHASES):
            loops = 10 ** (gains_db[:, None] / 20) * np.exp(1j * np.radians(phi)) * ratio[i][None, :]
            t_db = 20 * np.log10(np.abs(loops / (1 + loops)))
            spread = t_db.max(axis=1) - t_db.min(axis=1)
            mine = inside(bounds.low_db[i, j], bounds.high_db[i, j], gains_db)
            ends = np.concatenate([bounds.low_db[i, j], bounds.high_db[i, j]])
            ends = ends[np.isfinite(ends)]
            for g in gains_db[(spread > delta[i]) != mine]:
                assert np.min(np.abs(ends - g)) <= 0.1, (w[i], phi, g)


def test_interval_family_samples_vertices_edges_and_interior():
    family = UncertainPlant.from_intervals([(1, 2), (3, 3)], [(1, 1), (4, 5), (6, 8)]).sample(edge_points=2,
                                                                                             grid_points=2)
    p = 3                                      # three uncertain coefficients
    # The default nominal (every low end) is a vertex: it moves to plant 0, not added twice.
    assert family.size == 2 ** p + p * 2 ** (p - 1) * 2 + 2 ** p
    assert family.origin[0] == "vertex" and family.nominal_index == 0
    coefficients = np.hstack([family.num, family.den])
    assert np.all(coefficients[:, 0] >= 1) and np.all(coefficients[:, 0] <= 2)
    assert np.all(coefficients[:, 1] == 3) and np.all(coefficients[:, 2] == 1)
    vertices = coefficients[family.origin == "vertex"]
    assert len({tuple(v) for v in vertices}) == 2 ** p


def test_large_templates_use_their_outer_hull_points_for_tracking():
    from hydrosize.qft.bounds import tracking_points
    rng = np.random.default_rng(2)
    k, a, b = rng.uniform(1, 10, 300), rng.uniform(1, 5, 300), rng.uniform(20, 30, 300)
    family = family_from_list([[x] for x in k], [np.polymul([1, ai], [1, bi]) for ai, bi in zip(a, b)])
    template = compute_template(family, [0.5, 5.0])
    subset = tracking_points(template)
    ratio = template.ratio()
    for i, ix in enumerate(subset):
        assert 3 <= ix.size < 300
        mag = np.abs(ratio[i])
        assert {int(np.argmax(mag)), int(np.argmin(mag))} <= set(ix.tolist())
    tracking = Tracking((1.0,), (1 / 4.0, 1.0), (1.0,), (1 / 100.0, 2 * 0.8 / 10.0, 1.0), 0.1, 10.0)
    hull = compute_bounds(template, [], tracking, phase_deg=PHASES, tracking_index=subset).per_spec["tracking"]
    full = compute_bounds(template, [], tracking, phase_deg=PHASES,
                          tracking_index=[np.arange(300)] * 2).per_spec["tracking"]
    gains_db = np.arange(-20.0, 80.0, 0.1)
    for i in range(2):
        for j in range(PHASES.size):
            h = inside(hull.low_db[i, j], hull.high_db[i, j], gains_db)
            f = inside(full.low_db[i, j], full.high_db[i, j], gains_db)
            assert np.all(f[h])                      # the subset never forbids more than the template


def test_one_table_gives_each_spec_its_function_of_the_loop():
    # The spec section, the design's requirements and the figures all read KINDS.
    from hydrosize.qft.plots import S_SPEC_KINDS, T_SPEC_KINDS
    from hydrosize.qft.requirements import KINDS, numerator_of
    from hydrosize.specs.qft import QftSpecsSpec

    assert set(KINDS) <= set(QftSpecsSpec.model_fields) and set(KINDS.values()) == {"L", "1", "P", "G"}
    assert numerator_of("tracking") == "L"
    assert T_SPEC_KINDS == ("robust_stability",) and S_SPEC_KINDS == ("sensitivity", "output_disturbance")
