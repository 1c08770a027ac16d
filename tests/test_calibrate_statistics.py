"""calibrate's statistics on problems whose answer is known: the block-robust covariance on residuals
correlated in blocks (a Monte Carlo of a straight-line fit), the profile check on a cost flatter than
its quadratic model on one side, the global pass's starts, and the limit-cycle detector on a cycle of
known span."""
import numpy as np
import pytest

from hydrosize.calibrate.cycles import cycle_windows, merge_windows
from hydrosize.calibrate.fit import FitSpace, distinct_starts, profile_intervals, sobol_points, statistics

LINEAR = FitSpace(("a", "b"), np.array([-10.0, -10.0]), np.array([10.0, 10.0]), np.array([False, False]))


def _line_fit(rng, block_noise: bool):
    """A straight line y = 1 + 2 t fitted by least squares in the unit box of LINEAR; noise white, or
    white plus a random level per block of 20 samples (a valve's switching shows for a while)."""
    t = np.linspace(0.0, 1.0, 400)
    blocks = np.arange(t.size) // 20
    noise = rng.standard_normal(t.size)
    if block_noise:
        noise = 0.5 * noise + rng.standard_normal(blocks.max() + 1)[blocks]
    y = 1.0 + 2.0 * t + 0.1 * noise
    # Residual r(z) = (model - y) / 0.1 is linear in z: its Jacobian is exact.
    span = LINEAR.upper - LINEAR.lower
    J = np.column_stack([np.ones_like(t), t]) * span / 0.1
    A = np.column_stack([np.ones_like(t), t])
    ab = np.linalg.lstsq(A, y, rcond=None)[0]
    z = LINEAR.to_unit(ab)
    r = (A @ ab - y) / 0.1
    return J, r, z, blocks


@pytest.mark.parametrize("block_noise", [False, True])
def test_the_block_robust_intervals_cover_where_the_classic_ones_do_not(block_noise):
    rng = np.random.default_rng(4)
    covered_classic, covered_robust, ratios = [], [], []
    for _ in range(300):
        J, r, z, blocks = _line_fit(rng, block_noise)
        classic = statistics(J, r, z, LINEAR)
        robust = statistics(J, r, z, LINEAR, blocks=blocks)
        covered_classic.append(classic.interval_low[1] <= 2.0 <= classic.interval_high[1])
        covered_robust.append(robust.interval_low[1] <= 2.0 <= robust.interval_high[1])
        ratios.append(robust.robust_ratio[1])
        # The correlations are the classic ones; only the spreads widen.
        np.testing.assert_allclose(robust.correlation, classic.correlation, atol=1e-12)
    if block_noise:
        assert np.mean(covered_classic) < 0.6 and np.mean(covered_robust) >= 0.9
        assert np.median(ratios) > 2
    else:   # white residuals: the classic interval holds and the robust one is no wider than it needs be
        assert np.mean(covered_classic) >= 0.93 and np.mean(covered_robust) >= 0.93
        assert np.median(ratios) < 1.2


def test_the_profile_widens_a_side_where_the_cost_is_flatter_than_its_quadratic_model():
    # One parameter, its cost quadratic of curvature 1/sigma^2 above the estimate and 16 times flatter
    # below it: the profile's lower end is where that flatter cost reaches the quadratic threshold.
    space = FitSpace(("k",), np.array([0.0]), np.array([1.0]), np.array([False]))
    sigma, z0, n = 0.01, 0.5, 1000
    J = np.full((n, 1), 1.0 / (sigma * np.sqrt(n)))
    r = np.random.default_rng(0).standard_normal(n)
    r *= np.sqrt((n - 1) / (r @ r))              # s^2 exactly 1
    stats = statistics(J, r, np.array([z0]), space)

    def cost_many(points):
        d = np.asarray(points)[:, 0] - z0
        curvature = np.where(d < 0, 1.0 / (4 * sigma) ** 2, 1.0 / sigma ** 2)
        return 0.5 * float(r @ r) + 0.5 * curvature * d ** 2

    profile = profile_intervals(cost_many, np.array([z0]), 0.5 * float(r @ r), stats, space)
    t = stats.t_quantile
    assert profile.method == ("profile",)
    assert profile.interval_high[0] == pytest.approx(z0 + t * sigma)           # quadratic: the Jacobian's
    assert profile.interval_low[0] == pytest.approx(z0 - 4 * t * sigma, rel=0.01)
    np.testing.assert_allclose(profile.rise_ratio[0], [1 / 16, 1.0], rtol=1e-9)


def test_a_quadratic_cost_keeps_the_jacobians_intervals():
    space = FitSpace(("k",), np.array([0.0]), np.array([1.0]), np.array([False]))
    J = np.full((100, 1), 10.0)
    r = np.random.default_rng(1).standard_normal(100)
    stats = statistics(J, r, np.array([0.5]), space)
    cost0 = 0.5 * float(r @ r)
    profile = profile_intervals(lambda p: cost0 + 0.5 * (100 * 100.0) * (np.asarray(p)[:, 0] - 0.5) ** 2 / stats.s2
                                * stats.s2, np.array([0.5]), cost0, stats, space)
    assert profile.method == ("jacobian",) and profile.evaluations == 2
    assert profile.interval_low[0] == stats.interval_low[0] and profile.interval_high[0] == stats.interval_high[0]


def test_the_global_pass_is_balanced_and_its_starts_distinct():
    points = sobol_points(80, 5, seed=0)
    assert points.shape == (128, 5) and points.min() >= 0 and points.max() <= 1
    # Every coordinate's halves hold half the points (a Sobol sample is balanced at powers of two).
    assert np.all((points < 0.5).sum(axis=0) == 64)
    np.testing.assert_array_equal(points, sobol_points(80, 5, seed=0))
    starts = distinct_starts(np.full(5, 0.5), points, 4)
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(starts) for b in starts[:i]]
    assert starts.shape == (4, 5) and min(gaps) >= 0.1


def test_the_detector_finds_a_cycle_of_known_span_and_not_a_transient():
    t = np.arange(0.0, 6.0, 0.005)
    rng = np.random.default_rng(2)
    v = 1e-3 * rng.standard_normal(t.size)
    cycle = (t > 2.0) & (t < 3.5)
    v += np.where(cycle, 0.01 * np.sin(2 * np.pi * 45 * t), 0.0)
    v += np.where((t > 5.0) & (t < 5.1), 0.05 * np.sin(2 * np.pi * 30 * t), 0.0)   # a 0.1 s ring: a transient
    (window,) = cycle_windows(t, {"v": v}, band_hz=20.0)
    # The cycle's span, give or take the moving RMS's (0.25 s): at most half of it outside, a little inside.
    assert 2.0 - 0.125 <= window[0] <= 2.0 + 0.05 and 3.5 - 0.05 <= window[1] <= 3.5 + 0.125, window
    # Against a floor ten times higher (a noisier sensor) the same cycle is no cycle.
    assert cycle_windows(t, {"v": v}, band_hz=20.0, floors={"v": 10 * np.sqrt(0.6) * 1e-3}) == []
    assert merge_windows([(1, 2), (2.1, 3)], gap_s=0.25) == [(1.0, 3.0)]
