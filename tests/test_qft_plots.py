"""The QFT figures draw what the design holds (issue 15 item 6): the loop figure's
panels mark P_0 and C P_0 where they say; the Nichols chart's M-contours, bounds
and nominal loop are the numbers behind them; the |S|, |T| figure is the family's
responses against the specs; ``qft-design --plot`` writes every figure.

Lines are found by their ``gid`` (see :mod:`hydrosize.qft.plots`); the expected
values are computed here from the polynomials, not by the plotting code."""
import numpy as np
import pytest
from matplotlib.colors import to_rgba
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize.cli import app
from hydrosize.qft import design_qft
from hydrosize.qft.plots import NICHOLS_LOOP_POINTS, m_contour, nichols_frequency_rad_s
from hydrosize.specs import CaseSpec, load_case

FIGURE_NAMES = ["templates", "tracking_time", "bounds", "loop", "closed_loop", "nichols", "sensitivity"]


@pytest.fixture(scope="module")
def published():
    """Table 6.2's family with the published C2/F2 (a given controller: a few seconds)."""
    return design_qft(load_case(CONFIGS / "qft_table62_published.yaml"))


def lines_by_gid(ax, prefix):
    """gid -> Line2D for the axes' lines whose gid starts with ``prefix``."""
    return {line.get_gid(): line for line in ax.lines if (line.get_gid() or "").startswith(prefix)}


def response(num, den, frequency_rad_s):
    """num(jw)/den(jw), numpy only."""
    s = 1j * np.asarray(frequency_rad_s, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def nominal_plant(result, frequency_rad_s):
    family = result.analysis_family
    return response(family.num[family.nominal_index], family.den[family.nominal_index], frequency_rad_s)


def controller(result, frequency_rad_s):
    return response(*result.controller.num_den(), frequency_rad_s)


def assert_on_nichols(phase_deg, magnitude_db, expected, atol_db=1e-7):
    """The plotted points (phase in the window, dB) are the complex values ``expected``."""
    phase_deg, magnitude_db = np.asarray(phase_deg, float), np.asarray(magnitude_db, float)
    assert np.all((phase_deg > -360) & (phase_deg <= 0))
    np.testing.assert_allclose(magnitude_db, 20 * np.log10(np.abs(expected)), rtol=0, atol=atol_db)
    # The same angle modulo a turn.
    np.testing.assert_allclose(np.exp(1j * np.radians(phase_deg)), np.exp(1j * np.angle(expected)), rtol=0, atol=1e-7)


def test_the_loop_figure_marks_p0_without_the_controller_and_c_p0_with_it(published):
    # Issue 15: the "without controller" panel put its design-frequency markers on C P_0
    # ("with" in its title chose the panel).
    without, with_controller = published.plot("loop").axes[:2]
    w = published.template.frequency_rad_s
    p0 = nominal_plant(published, w)
    bare = lines_by_gid(without, "design_frequencies:")
    assert list(bare) == ["design_frequencies:without"]
    marks = bare["design_frequencies:without"]
    assert_on_nichols(marks.get_xdata(), marks.get_ydata(), p0)
    shaped = lines_by_gid(with_controller, "design_frequencies:")["design_frequencies:with"]
    assert_on_nichols(shaped.get_xdata(), shaped.get_ydata(), controller(published, w) * p0)
    # The dense line of each panel is the same loop as its markers.
    for ax, loop in ((without, p0), (with_controller, controller(published, w) * p0)):
        line = lines_by_gid(ax, "nominal_loop")["nominal_loop"]
        dense_w = nichols_frequency_rad_s(published)
        expected = nominal_plant(published, dense_w) * (1 if ax is without else controller(published, dense_w))
        y = np.asarray(line.get_ydata(), float)
        np.testing.assert_allclose(y[np.isfinite(y)], 20 * np.log10(np.abs(expected)), rtol=0, atol=1e-7)


@pytest.mark.parametrize("m", [1.6, 10 ** (3 / 20), 0.5])
def test_an_m_contour_is_where_the_closed_loop_magnitude_is_m(m):
    phase, magnitude = m_contour(m)
    finite = np.isfinite(phase)
    loop = 10 ** (magnitude[finite] / 20) * np.exp(1j * np.radians(phase[finite]))
    np.testing.assert_allclose(np.abs(loop / (1 + loop)), m, rtol=1e-9)
    assert np.all((phase[finite] > -360) & (phase[finite] <= 0))


def winding_number(x, y, centre):
    angle = np.unwrap(np.arctan2(y - centre[1], x - centre[0]))
    return (angle[-1] - angle[0]) / (2 * np.pi)


def test_the_nichols_chart_draws_the_robust_stability_m_circle_through_every_point_where_t_is_1_6(published):
    ax = published.plot("nichols").axes[0]
    contours = lines_by_gid(ax, "m_contour:")
    assert "m_contour:1.6" in contours and len(contours) >= 4  # the spec's and the standard ones
    line = contours["m_contour:1.6"]
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    # Every plotted point has |L/(1+L)| = 1.6 ...
    loop = 10 ** (y / 20) * np.exp(1j * np.radians(x))
    np.testing.assert_allclose(np.abs(loop / (1 + loop)), 1.6, rtol=1e-9)
    # ... the curve is closed around the critical point ...
    assert (x[0], y[0]) == pytest.approx((x[-1], y[-1]))
    assert abs(winding_number(x, y, (-180.0, 0.0))) == pytest.approx(1.0)
    # ... and passes through the solutions of |m e^{j phi}| = 1.6 |1 + m e^{j phi}|, i.e.
    # (1 - M^2) m^2 - 2 M^2 cos(phi) m - M^2 = 0, at phases across it.
    for phase_deg in (-215.0, -200.0, -180.0, -160.0, -145.0):
        c = np.cos(np.radians(phase_deg))
        for root in np.roots([1 - 1.6 ** 2, -2 * 1.6 ** 2 * c, -1.6 ** 2]).real:
            assert root > 0
            # The plotted polyline's distance from (phase, dB) of the root, in deg and dB.
            px, py = phase_deg, 20 * np.log10(root)
            ax_, ay_, bx, by = x[:-1], y[:-1], x[1:], y[1:]
            t = np.clip(((px - ax_) * (bx - ax_) + (py - ay_) * (by - ay_))
                        / np.maximum((bx - ax_) ** 2 + (by - ay_) ** 2, 1e-300), 0, 1)
            distance = np.hypot(ax_ + t * (bx - ax_) - px, ay_ + t * (by - ay_) - py).min()
            assert distance < 0.02, (phase_deg, root)
    # The standard contours are |T| = M too.
    for gid, contour in contours.items():
        m = float(gid.split(":")[1])
        cx, cy = np.asarray(contour.get_xdata(), float), np.asarray(contour.get_ydata(), float)
        loop = 10 ** (cy / 20) * np.exp(1j * np.radians(cx))
        np.testing.assert_allclose(np.abs(loop / (1 + loop)), m, rtol=1e-9)


def test_the_nichols_chart_draws_the_nominal_loop_c_p0_on_its_dense_grid(published):
    ax = published.plot("nichols").axes[0]
    assert ax.get_xlim() == (-360.0, 0.0)
    line = lines_by_gid(ax, "nominal_loop")["nominal_loop"]
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    finite = np.isfinite(x)
    assert np.array_equal(finite, np.isfinite(y)) and finite.sum() == NICHOLS_LOOP_POINTS
    w = nichols_frequency_rad_s(published)
    grid = published.analysis.frequency_rad_s
    assert w[0] == grid[0] and w[-1] == pytest.approx(grid[-1])
    assert_on_nichols(x[finite], y[finite], controller(published, w) * nominal_plant(published, w))
    # Broken only where the phase wraps: no segment drawn across the chart.
    for piece in np.split(x, np.flatnonzero(~finite)):
        piece = piece[np.isfinite(piece)]
        assert np.all(np.abs(np.diff(piece)) < 180.0)


def test_the_nichols_chart_marks_l0_at_each_design_frequency_in_its_bound_s_colour(published):
    ax = published.plot("nichols").axes[0]
    w = published.template.frequency_rad_s
    loop = controller(published, w) * nominal_plant(published, w)
    marks = lines_by_gid(ax, "design_frequency:")
    bounds = lines_by_gid(ax, "bound:")
    assert len(marks) == w.size
    for k in range(w.size):
        mark = marks[f"design_frequency:{k}"]
        assert_on_nichols(mark.get_xdata(), mark.get_ydata(), loop[k:k + 1])
        colours = {to_rgba(line.get_color()) for gid, line in bounds.items() if gid.split(":")[1] == str(k)}
        assert colours == {to_rgba(mark.get_color())}, k
    # Every frequency is named once in the legend, with its rad/s.
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert [label for label in labels if label.endswith("rad/s")] == [f"{x:.3g} rad/s" for x in w]


@pytest.mark.parametrize("figure", ["nichols", "bounds"])
def test_the_bound_curves_are_the_bound_set_s_values(published, figure):
    composite = published.bounds.composite
    ax = published.plot(figure).axes[0]
    drawn = lines_by_gid(ax, "bound:")
    expected = set()
    for k in range(composite.frequency_rad_s.size):
        for g in range(composite.low_db.shape[-1]):
            for side, edge in (("low", composite.low_db[k, :, g]), ("high", composite.high_db[k, :, g])):
                if np.isfinite(edge).any():
                    expected.add(f"bound:{k}:{g}:{side}")
                    line = drawn[f"bound:{k}:{g}:{side}"]
                    np.testing.assert_array_equal(line.get_xdata(), composite.phase_deg[k])
                    np.testing.assert_array_equal(line.get_ydata(), np.where(np.isfinite(edge), edge, np.nan))
    assert set(drawn) == expected and expected


def test_the_t_and_s_lines_are_the_analysis_family_s_responses(published):
    fig = published.plot("sensitivity")
    t_ax, s_ax = fig.axes[:2]
    family = published.analysis_family
    w = published.analysis.frequency_rad_s
    c = controller(published, w)
    for ax, prefix, closed in ((t_ax, "T", lambda L: L / (1 + L)), (s_ax, "S", lambda L: 1 / (1 + L))):
        lines = lines_by_gid(ax, f"{prefix}_plant:")
        assert len(lines) == family.size
        for i in range(family.size):
            line = lines[f"{prefix}_plant:{i}"]
            loop = c * response(family.num[i], family.den[i], w)
            np.testing.assert_array_equal(line.get_xdata(), w)
            np.testing.assert_allclose(line.get_ydata(), 20 * np.log10(np.abs(closed(loop))), rtol=0, atol=1e-6)
    # Robust stability |T| <= 1.6 at every frequency: a bold line at 4.08 dB over the whole grid; no |S| spec.
    spec = lines_by_gid(t_ax, "T_spec:")
    assert list(spec) == ["T_spec:0:robust_stability"]
    np.testing.assert_array_equal(spec["T_spec:0:robust_stability"].get_xdata(), w)
    np.testing.assert_allclose(spec["T_spec:0:robust_stability"].get_ydata(), 20 * np.log10(1.6))
    assert lines_by_gid(s_ax, "S_spec:") == {} and "no |S| spec" in s_ax.get_title()


def test_sensitivity_specs_are_drawn_over_the_frequencies_where_each_applies():
    plants = [{"num": [0.2, 0.5], "den": [1.0, 5.0, 10.0]}, {"num": [0.3, 1.0], "den": [1.0, 8.0, 30.0]}]
    result = design_qft(CaseSpec.model_validate({"qft": {
        "family": {"kind": "list", "plants": plants},
        "specs": {"robust_stability": {"max": 1.3},
                  "sensitivity": {"max": 2.0, "frequency_min_rad_s": 0.1, "frequency_max_rad_s": 10.0},
                  "output_disturbance": {"weight": {"num": [1.0, 0.0], "den": [1.0, 1.0]},
                                         "frequency_max_rad_s": 1.0}},
        "controller": {"mode": "given", "gain": 20.0, "zeros_rad_s": [2.0], "poles_rad_s": [200.0],
                       "integrators": 1},
        "prefilter": {"mode": "given", "gain": 1.0}, "analysis": {"points": 200}}}))
    w = result.analysis.frequency_rad_s
    t_ax, s_ax = result.plot("sensitivity").axes[:2]
    assert set(lines_by_gid(t_ax, "T_spec:")) == {"T_spec:0:robust_stability"}
    specs = lines_by_gid(s_ax, "S_spec:")
    assert set(specs) == {"S_spec:1:sensitivity", "S_spec:2:output_disturbance"}
    sensitivity = specs["S_spec:1:sensitivity"]
    band = (w >= 0.1) & (w <= 10.0)
    np.testing.assert_array_equal(sensitivity.get_xdata(), w[band])
    np.testing.assert_allclose(sensitivity.get_ydata(), 20 * np.log10(2.0))
    disturbance = specs["S_spec:2:output_disturbance"]
    below = w <= 1.0
    np.testing.assert_array_equal(disturbance.get_xdata(), w[below])
    np.testing.assert_allclose(disturbance.get_ydata(), 20 * np.log10(np.abs(response([1.0, 0.0], [1.0, 1.0],
                                                                                      w[below]))))


def test_qft_design_plot_writes_every_figure(tmp_path):
    out = tmp_path / "run" / "qft.h5"
    result = CliRunner().invoke(app, ["qft-design", str(CONFIGS / "qft_table62_published.yaml"), "--out", str(out),
                                      "--plot", "--quiet"])
    assert result.exit_code == 0, result.output
    written = sorted(p.name for p in out.parent.glob("*.png"))
    assert written == sorted(f"qft_{name}.png" for name in FIGURE_NAMES)
    for name in written:
        data = (out.parent / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
        assert f"wrote {out.parent / name}" in result.output


def test_the_sensitivity_figure_of_a_sampled_design_draws_the_loop_that_runs():
    # Issue 30: it drew only the continuous |T| under a sampled verdict.
    from hydrosize.qft import design_qft
    from hydrosize.specs import CaseSpec

    qft = {"family": {"kind": "list", "plants": [{"num": [2.0], "den": [1.0, 1.0]}, {"num": [4.0], "den": [1.0, 2.0]}]},
           "specs": {"robust_stability": {"max": 1.3}},
           "controller": {"mode": "given", "gain": 5.0}, "prefilter": {"mode": "given", "gain": 1.0},
           "discretise": {"sample_time_s": 0.05, "method": "tustin"}}
    result = design_qft(CaseSpec.model_validate({"qft": qft}))
    t_axes, s_axes = result.plot("sensitivity").axes[:2]
    line = lines_by_gid(t_axes, "T_sampled")["T_sampled"]
    w, t_db = line.get_xdata(), line.get_ydata()
    assert w.max() < np.pi / 0.05                                     # below Nyquist only
    # Its peak is what the sampled verdict measured: the bound (1.3) less the sampled row's margin.
    margin = next(r for r in result.sampled.rows if r.spec == "robust_stability").worst_margin
    assert np.max(t_db) == pytest.approx(20 * np.log10(1.3) - margin, abs=0.05)
    # Near Nyquist the sampled loop is far from the continuous one (|T| -0.02 dB against about -30 dB).
    continuous = lines_by_gid(t_axes, "T_plant:")
    assert np.max(t_db) > max(np.interp(w[-1], c.get_xdata(), c.get_ydata()) for c in continuous.values()) + 10
    assert "S_sampled" in lines_by_gid(s_axes, "S_sampled")
