"""The published designs C1/F1 (Table 6.1 family) and C2/F2 (Table 6.2):
the analysis says which specs each meets, and an independent brute-force
check (numpy only: its own plant grid, its own closed-loop formulas and
characteristic polynomials) agrees at every frequency."""
import numpy as np
import pytest

from conftest import CONFIGS
from hydrosize.qft.analysis import analyse
from hydrosize.qft import design_qft
from hydrosize.qft.design import analysis_grid, build_requirements
from hydrosize.qft.family import family_from_list
from hydrosize.specs import LoadedCase, load_case

CASES = {"qft_table61_published": "configuration_1", "qft_table62_published": "configuration_2"}


def brute_force_plants(qft, levels=4):
    """Every combination of `levels` values per uncertain coefficient (corners included)."""
    coeffs = list(qft.family.numerator) + list(qft.family.denominator)
    axes = [np.linspace(c[0], c[1], levels) if isinstance(c, tuple) else np.array([c]) for c in coeffs]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T
    n = len(qft.family.numerator)
    return grid[:, :n], grid[:, n:]


def tf_response(num, den, w):
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


def brute_force(qft, num, den, w):
    """Per-frequency worst margins of robust stability and tracking, and the largest pole real part."""
    c_num, c_den = qft.controller.to_zpk().num_den()
    f_num, f_den = qft.prefilter.to_zpk().num_den()
    C, F = tf_response(c_num, c_den, w), tf_response(f_num, f_den, w)
    P = np.array([tf_response(a, b, w) for a, b in zip(num, den)])
    L = C * P
    T = np.abs(L / (1 + L))
    rs = 20 * np.log10(1.6) - 20 * np.log10(T).max(axis=0)
    tr = qft.specs.tracking
    lo = np.abs(tf_response(*tr.lower.polynomials(), w))
    hi = np.abs(tf_response(*tr.upper.polynomials(), w))
    ft = 20 * np.log10(np.abs(F) * T)
    track = np.minimum(20 * np.log10(hi) - ft, ft - 20 * np.log10(lo)).min(axis=0)
    band = (w >= tr.band_rad_s[0]) & (w <= tr.band_rad_s[1])
    poles = [np.roots(np.polyadd(np.polymul(c_den, b), np.polymul(c_num, a))).real.max() for a, b in zip(num, den)]
    return rs, np.where(band, track, np.nan), np.array(poles)


@pytest.fixture(scope="module", params=sorted(CASES))
def published(request):
    case = load_case(CONFIGS / f"{request.param}.yaml")
    qft = case.spec.qft.model_copy(update={"discretise": None})    # the CLI tests cover sampling
    spec = case.spec.model_copy(update={"qft": qft})
    return request.param, qft, design_qft(LoadedCase(spec, case.path))


def test_given_designs_are_the_thesis_equations(published):
    from hydrosize.lti import Zpk
    import yaml
    from conftest import THESIS_TABLES
    name, qft, result = published
    table = yaml.safe_load(THESIS_TABLES.read_text())["qft_designs"][CASES[name]]
    c, f = table["controller"], table["prefilter"]
    w = np.geomspace(0.01, 1e4, 50)
    expected_c = Zpk(c["gain"], tuple(c["zeros_rad_s"]), tuple(c["poles_rad_s"]))
    expected_f = f["gain"] * np.prod([1j * w + z for z in f["zeros_rad_s"]], axis=0) / np.prod(
        [1j * w + p for p in f["poles_rad_s"]], axis=0)
    assert np.allclose(result.controller.response(w), expected_c.response(w), rtol=1e-12)
    assert np.allclose(result.prefilter.response(w), expected_f, rtol=1e-12)


def test_analysis_agrees_with_brute_force_at_every_frequency(published):
    name, qft, result = published
    num, den = brute_force_plants(qft)
    family = family_from_list(list(num), list(den))
    w = analysis_grid(qft, family)
    requirements, tracking = build_requirements(qft)
    mine = analyse(result.controller, result.prefilter, family, requirements, tracking, w, np.linspace(0, 1, 51))
    rs, track, poles = brute_force(qft, num, den, w)
    by_name = {m.name: m for m in mine.margins}
    assert np.allclose(by_name["robust_stability"].margin_db, rs, atol=1e-6)
    assert np.array_equal(np.isnan(by_name["tracking"].margin_db), np.isnan(track))
    band = ~np.isnan(track)
    assert np.allclose(by_name["tracking"].margin_db[band], track[band], atol=1e-6)
    # Pass/fail per frequency and per spec agree.
    assert np.array_equal(by_name["tracking"].margin_db[band] >= 0, track[band] >= 0)
    assert mine.row("closed_loop_stability").met == bool(np.all(poles < 0))
    assert mine.row("robust_stability").met == bool(np.all(rs >= 0))
    assert mine.row("tracking").met == bool(np.all(track[band] >= 0))


def test_default_analysis_set_reaches_the_same_verdicts_as_the_brute_force_grid(published):
    # The analysis's own (sampled-box) plant set and the brute-force grid are
    # different plants: their verdicts per spec must still agree.
    name, qft, result = published
    num, den = brute_force_plants(qft, levels=3)
    rs, track, poles = brute_force(qft, num, den, result.analysis.frequency_rad_s)
    a = result.analysis
    assert a.row("closed_loop_stability").met == bool(np.all(poles < 0))
    assert a.row("robust_stability").met == bool(np.all(rs >= 0))
    assert a.row("tracking").met == bool(np.nanmin(track) >= 0)
    assert a.all_specs_met == (a.row("closed_loop_stability").met and a.row("robust_stability").met
                               and a.row("tracking").met)


def test_docs_state_what_the_analysis_finds(published):
    from conftest import ROOT
    name, qft, result = published
    text = (ROOT / "docs" / "qft.md").read_text()
    label = "C1/F1" if "61" in name else "C2/F2"
    line = next(l for l in text.splitlines() if l.startswith(f"| {label} "))
    cells = [c.strip() for c in line.strip("|").split("|")]
    header = next(l for l in text.splitlines() if l.startswith("| design "))
    columns = [c.strip() for c in header.strip("|").split("|")]
    for spec in ("closed_loop_stability", "robust_stability", "tracking"):
        stated = cells[columns.index(spec)]
        assert stated.startswith("yes" if result.analysis.row(spec).met else "no"), (label, spec, stated)
