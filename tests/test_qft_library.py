"""The QFT library from a notebook: the stage on a bare spec and on a loaded
case, families from an identify.h5 (written here), from data and from lists;
controllers in the thesis's forms with complex pairs; C and F as
control.TransferFunction; discretisation; the result written, read back
(the same artefact) and plotted."""
import control
import h5py
import numpy as np
import pytest
import yaml
from matplotlib.figure import Figure

from conftest import CONFIGS
from hydrosize.artefacts import provenance, same_contents
from hydrosize.errors import SpecError, UserError
from hydrosize.lti import Zpk, discretise
from hydrosize.qft import QftResult, design_qft
from hydrosize.qft.design import build_families
from hydrosize.qft.discretise import analyse_sampled
from hydrosize.qft.family import family_from_frd, family_from_list
from hydrosize.qft.requirements import Requirement, Weight
from hydrosize.specs import CaseSpec, LoadedCase
from hydrosize.specs.qft import QftSpec

PLANTS = [([0.2, 0.5], [1.0, 5.0, 10.0]), ([0.3, 1.0], [1.0, 8.0, 30.0]), ([0.15, 0.05], [1.0, 4.0, 1.0])]
GIVEN = {"mode": "given", "gain": 20.0, "zeros_rad_s": [2.0], "poles_rad_s": [200.0], "integrators": 1}


def case_spec(qft: dict) -> CaseSpec:
    """A QFT case: the circuit's defaults and the given ``qft`` section."""
    return CaseSpec.model_validate({"circuit": {"configuration": 1}, "qft": qft})


def write_identify(path, flagged=()):
    """An identification artefact's family/ group as ``hydrosize identify`` writes it."""
    names = [f"case_{i:02d}" for i in range(len(PLANTS))]
    with h5py.File(path, "w") as f:
        f.attrs.update(provenance("identification", "circuit: {configuration: 1}\n"))
        family = f.create_group("family")
        family.attrs["nominal"] = "case_01"
        family.create_dataset("case_names", data=np.array(names, dtype=h5py.string_dtype()))
        family.create_dataset("num", data=[n for n, _ in PLANTS]).attrs["units"] = "m/s/V * s^k"
        family.create_dataset("den", data=[d for _, d in PLANTS]).attrs["units"] = "s^k"
        family.create_dataset("flagged_cases", data=np.array([names[i] for i in flagged], dtype=h5py.string_dtype()))
        family.create_dataset("excluded_cases", data=np.array([], dtype=h5py.string_dtype()))
        for i in flagged:
            f.create_dataset(f"cases/{names[i]}/flags", data=np.array(["coherence"], dtype=h5py.string_dtype()))
    return path


def test_family_from_identify_h5_reads_every_unflagged_case(tmp_path):
    write_identify(tmp_path / "identify.h5", flagged=(2,))
    design, analysis = build_families(QftSpec.model_validate({"family_from": "identify.h5"}), tmp_path)
    for family in (design, analysis):
        assert family.size == 2 and family.nominal_index == 1
        w = np.array([0.5, 3.0])
        expected = np.array([np.polyval(n, 1j * w) / np.polyval(d, 1j * w) for n, d in PLANTS[:2]])
        assert np.allclose(family.response(w), expected)


def test_family_from_wrong_artefact_kind_is_a_user_error(tmp_path):
    path = tmp_path / "sim.h5"
    with h5py.File(path, "w") as f:
        f.attrs.update(provenance("simulation", ""))
    with pytest.raises(UserError, match="expected a 'identification' artefact"):
        build_families(QftSpec.model_validate({"family_from": "sim.h5"}), tmp_path)


def identify_qft(**changes):
    return {"family_from": "identify.h5", "controller": GIVEN, "prefilter": {"mode": "given", "gain": 1.0},
            "analysis": {"points": 200}, **changes}


def closed_loop_stable(plants):
    poles = [np.roots(np.polyadd(np.polymul([1 / 200, 1, 0], d), np.polymul([10.0, 20.0], n))).real.max()
             for n, d in plants]
    return all(p < 0 for p in poles)


def test_qft_design_from_identify_h5_via_family_from(tmp_path):
    write_identify(tmp_path / "identify.h5")
    result = design_qft(LoadedCase(case_spec(identify_qft()), tmp_path / "case.yaml"))
    assert result.analysis.plants == 3
    assert result.analysis.row("closed_loop_stability").met == closed_loop_stable(PLANTS)


def test_identify_input_replaces_the_inline_family(tmp_path):
    # The pipeline hands the stage its own identify.h5: that family, not the section's.
    path = write_identify(tmp_path / "elsewhere.h5", flagged=(0,))
    qft = identify_qft(family={"kind": "list", "plants": [{"num": [1.0], "den": [1.0, 1.0]}]})
    qft.pop("family_from")
    result = design_qft(case_spec(qft), inputs={"identify": path})
    assert result.analysis.plants == 2
    assert result.analysis_family.case_names == ["case_01", "case_02"]
    assert result.analysis.row("closed_loop_stability").met == closed_loop_stable(PLANTS[1:])
    assert result.spec.qft.family is not None          # the spec as given; the artefact records the input


def test_the_stage_runs_on_a_bare_spec_and_on_a_loaded_case(tmp_path):
    spec = case_spec(frd_spec(GIVEN))
    calls = []
    bare = design_qft(spec, progress=lambda done, total, detail: calls.append((done, total)))
    loaded = design_qft(LoadedCase(spec, tmp_path / "case.yaml"))
    assert bare.spec == spec and loaded.spec == spec
    assert calls == [(0, 4), (1, 4), (2, 4), (3, 4), (4, 4)]     # announced, then each step
    assert bare.analysis.row("robust_stability").worst_margin == loaded.analysis.row("robust_stability").worst_margin


def test_a_spec_without_a_qft_section_is_a_spec_error_naming_it():
    with pytest.raises(SpecError, match="no qft section; qft-design needs one"):
        design_qft(CaseSpec.model_validate({"circuit": {"configuration": 1}}))


def test_frequency_response_data_family_interpolates_and_skips_poles():
    w = np.geomspace(0.1, 100, 60)
    h = np.array([np.polyval(n, 1j * w) / np.polyval(d, 1j * w) for n, d in PLANTS])
    family = family_from_frd(w, h)
    wq = np.array([0.37, 7.5])
    exact = np.array([np.polyval(n, 1j * wq) / np.polyval(d, 1j * wq) for n, d in PLANTS])
    assert np.allclose(family.response(wq), exact, rtol=2e-3)
    assert not family.is_rational
    with pytest.raises(ValueError, match="outside the measured range"):
        family.response([1000.0])


def test_controller_forms_and_complex_pairs():
    w = np.geomspace(0.1, 1e3, 40)
    s = 1j * w
    g = Zpk(5.0, (2.0,), (50.0,), complex_zeros=((10.0, 0.3),), complex_poles=((80.0, 0.7),), integrators=1)
    expected = 5.0 * (s / 2 + 1) * (s ** 2 / 100 + 0.06 * s + 1) / (s * (s / 50 + 1) * (s ** 2 / 6400 + 1.4 * s / 80 + 1))
    assert np.allclose(g.response(w), expected)
    tf = g.to_tf()
    assert isinstance(tf, control.TransferFunction)
    assert np.allclose(np.squeeze(tf(s)), expected)
    # Relative degree 1: s G -> 5 * 50 * 80^2 / (2 * 10^2).
    assert g.relative_degree == 1
    assert g.hf_gain == pytest.approx(5.0 * 50 * 6400 / (2 * 100))
    roots = Zpk.from_form(0.032019, (128, 51.87), (5.324, 39.93), form="roots")
    direct = 0.032019 * (s + 128) * (s + 51.87) / ((s + 5.324) * (s + 39.93))
    assert np.allclose(roots.response(w), direct)


def small_published(discretise=None):
    """Table 6.2's family with C2/F2, a sparse analysis set; sampled as asked."""
    data = yaml.safe_load((CONFIGS / "qft_table62_published.yaml").read_text())["qft"]
    data["family"].update(analysis_edge_points=1, analysis_grid_points=1)
    data["analysis"] = {"points": 200, "step_points": 101}
    if discretise is None:
        data.pop("discretise")
    else:
        data["discretise"] = discretise
    return data


def test_library_result_exposes_c_and_f_as_transfer_functions():
    result = design_qft(case_spec(small_published()))
    assert isinstance(result.controller_tf, control.TransferFunction)
    assert isinstance(result.prefilter_tf, control.TransferFunction)
    w = np.array([1.0, 10.0])
    assert np.allclose(np.squeeze(result.controller_tf(1j * w)), result.controller.response(w))


def test_tustin_prewarp_matches_the_continuous_response_at_the_prewarp_frequency():
    g = Zpk(3.0, (4.0,), (40.0, 400.0), integrators=1)
    ts, w0 = 2e-3, 300.0
    d = discretise(g, ts, "tustin", w0)
    assert np.allclose(d.response([w0]), g.response([w0]), rtol=1e-9)
    assert not np.allclose(discretise(g, ts, "tustin").response([w0]), g.response([w0]), rtol=1e-3)
    z = discretise(g, ts, "zoh")
    assert z.method == "zoh" and z.sos.shape[1] == 6
    # At low frequency both approximate C(jw) closely.
    assert np.allclose(z.response([0.5]), g.response([0.5]), rtol=1e-2)


def test_sampled_analysis_finds_instability_from_too_slow_sampling():
    family = family_from_list([n for n, _ in PLANTS], [d for _, d in PLANTS])
    g = Zpk(4e4, (5.0,), (1e4,), integrators=1)          # crossover ~ 1600 rad/s, Nyquist at 5 ms: 628
    reqs = [Requirement("robust_stability", Weight(1.6))]
    w = np.geomspace(0.1, 1e4, 300)
    fast = analyse_sampled(discretise(g, 1e-5, "tustin"), discretise(Zpk(1.0), 1e-5), family, reqs, None, w)
    slow = analyse_sampled(discretise(g, 5e-3, "tustin"), discretise(Zpk(1.0), 5e-3), family, reqs, None, w)
    assert fast.rows[0].met and fast.rows[0].spec == "closed_loop_stability"
    assert not slow.rows[0].met
    # Independently: the discrete closed loop of the first plant has a pole outside the unit circle.
    pd = control.sample_system(control.tf(*PLANTS[0]), 5e-3, method="zoh")
    cd = discretise(g, 5e-3, "tustin").to_tf()
    assert np.abs(control.poles(control.feedback(cd * pd))).max() > 1



def test_a_slow_pi_zero_on_a_plant_with_a_pole_at_the_origin_is_judged_stable_when_sampled():
    # The shipped pocv_pipeline's automatic design on its 122 kg plant: the integrator, the zero at
    # 1e-3 rad/s and the plant's pole at the origin put closed-loop z-poles within 1e-6 of z = 1,
    # where the roots of the characteristic polynomial came out at +0.0016 1/s and refused the design.
    num, den = [0.1472559, 0.00017383], [1.0, 3.49255, 0.0]
    g = Zpk(0.511574, (0.001, 45.26), (0.892, 3142.0), integrators=1)
    ts = 1e-3
    w = np.geomspace(0.01, 1e3, 60)
    sampled = analyse_sampled(discretise(g, ts, "tustin"), discretise(Zpk(1.0), ts), family_from_list([num], [den]),
                              [], None, w)
    row = sampled.rows[0]
    assert row.spec == "closed_loop_stability" and row.met
    # Independently: the eigenvalues of python-control's sampled loop, and the continuous loop's,
    # whose slowest pole a 1 kHz sampling barely moves.
    loop = control.ss(discretise(g, ts, "tustin").to_tf()) * control.ss(control.sample_system(control.tf(num, den), ts))
    sampled_decay = -np.log(np.abs(np.linalg.eigvals(control.feedback(loop, 1).A)).max()) / ts
    continuous = control.feedback(control.ss(g.to_tf()) * control.ss(control.tf(num, den)), 1)
    continuous_decay = -np.linalg.eigvals(continuous.A).real.max()
    assert row.worst_margin == pytest.approx(sampled_decay, rel=1e-6)
    assert row.worst_margin == pytest.approx(continuous_decay, rel=1e-3)
    assert 5e-4 < row.worst_margin < 2e-3


def test_an_integrator_cancelled_by_a_plant_zero_at_the_origin_is_left_out_of_both_stability_checks():
    # An identified plant whose velocity has no DC gain (leakage against the position load: b0 = 0)
    # cancels the controller's integrator: a closed-loop pole at s = 0 that rounding puts at +/-1e-13.
    # Both analyses leave it out and judge the loop on the poles it has, alike.
    from hydrosize.qft.analysis import analyse

    num, den = [0.123077, 0.0], [1.0, 3.17161, 0.02968]
    family = family_from_list([num], [den])
    g = Zpk(588.128, (6.94, 7.013), (2.678, 2591.0), integrators=1)
    ts, w = 1e-3, np.geomspace(0.01, 1e3, 60)
    continuous = analyse(g, Zpk(1.0), family, [], None, w, np.linspace(0, 5, 50)).rows[0]
    sampled = analyse_sampled(discretise(g, ts, "tustin"), discretise(Zpk(1.0), ts), family, [], None, w).rows[0]
    assert continuous.met and sampled.met
    assert continuous.worst_margin > 1e-3
    # The slowest pole left, ~2.5 1/s, which a 1 kHz sampling moves by 0.2 %.
    assert sampled.worst_margin == pytest.approx(continuous.worst_margin, rel=1e-2)

def frd_spec(controller):
    w = list(np.geomspace(0.01, 1e4, 120))
    plants = []
    for num, den in PLANTS:
        h = np.polyval(num, 1j * np.array(w)) / np.polyval(den, 1j * np.array(w))
        plants.append({"magnitude_db": list(20 * np.log10(np.abs(h))), "phase_deg": list(np.degrees(np.angle(h)))})
    return {"family": {"kind": "frd", "frequency_rad_s": w, "plants": plants},
            "specs": {"robust_stability": {"max": 1.6}}, "controller": controller,
            "prefilter": {"mode": "given", "gain": 1.0}, "analysis": {"points": 200}}


def test_frd_family_through_the_spec_matches_the_rational_family():
    from_data = design_qft(case_spec(frd_spec(GIVEN)))
    rational = design_qft(case_spec({
        "family": {"kind": "list", "plants": [{"num": n, "den": d} for n, d in PLANTS]},
        "specs": {"robust_stability": {"max": 1.6}}, "controller": GIVEN,
        "prefilter": {"mode": "given", "gain": 1.0},
        "analysis": {"points": 200, "frequency_min_rad_s": 0.01, "frequency_max_rad_s": 1e4}}))
    a, b = from_data.analysis.row("robust_stability"), rational.analysis.row("robust_stability")
    assert abs(a.worst_margin - b.worst_margin) < 0.05
    assert "closed_loop_stability" not in [r.spec for r in from_data.analysis.rows]


def test_frd_family_refuses_the_pole_based_search():
    with pytest.raises(UserError, match="frd family needs a given controller"):
        design_qft(case_spec(frd_spec({"mode": "auto"})))


def small_search():
    """Table 6.2's family with a short automatic search and an automatic prefilter, sampled by ZOH."""
    data = small_published({"sample_time_s": 0.002, "method": "zoh"})
    data["family"].update(edge_points=0, grid_points=1)
    data["controller"] = {"mode": "auto", "integrators": 1, "real_zeros": 1, "real_poles": 1, "generations": 10,
                          "restarts": 1, "max_rounds": 2}
    data["prefilter"] = {"mode": "auto"}
    return data


@pytest.fixture(scope="module", params=["given_tustin", "search_zoh", "frd", "identified"])
def designed(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(request.param)
    if request.param == "identified":
        return design_qft(case_spec(small_published()), inputs={"identify": write_identify(folder / "identify.h5")})
    qft = {"given_tustin": lambda: small_published({"sample_time_s": 0.001, "method": "tustin"}),
           "search_zoh": small_search, "frd": lambda: frd_spec(GIVEN)}[request.param]()
    return design_qft(case_spec(qft))


def test_read_back_is_the_same_result_and_writes_the_same_artefact(designed, tmp_path):
    first = designed.write(tmp_path / "first.h5")
    back = QftResult.read(first)
    assert type(back) is QftResult and back.spec == designed.spec
    assert same_contents(first, back.write(tmp_path / "second.h5")) == []
    assert back.summary() == designed.summary()
    assert back.metrics() == pytest.approx(designed.metrics(), rel=0, abs=0, nan_ok=True)
    assert back.report_lines() == designed.report_lines()
    assert back.controller == designed.controller and back.prefilter == designed.prefilter
    assert (back.search is None) == (designed.search is None)
    assert [r.spec for r in back.analysis.rows] == [r.spec for r in designed.analysis.rows]
    if designed.controller_discrete is not None:
        w = np.geomspace(0.1, 1000, 7)
        for stored, made in ((back.controller_discrete, designed.controller_discrete),
                             (back.prefilter_discrete, designed.prefilter_discrete)):
            assert stored.method == made.method and stored.sample_time_s == made.sample_time_s
            assert np.array_equal(stored.response(w), made.response(w))
        assert back.sampled.broken == designed.sampled.broken


def test_every_figure_draws_in_memory_and_after_reading_back(designed, tmp_path):
    back = QftResult.read(designed.write(tmp_path / "qft.h5"))
    assert designed.figure_names() == ["templates", "tracking_time", "bounds", "loop", "closed_loop", "nichols",
                                       "sensitivity"]
    for result in (designed, back):
        for name in result.figure_names():
            assert isinstance(result.plot(name), Figure), name


def test_the_templates_figure_draws_each_template_whole_with_its_nominal_in_the_nichols_window(designed):
    # Issue 15: a stored template a turn away was drawn 360 deg off, detached from the others.
    import copy
    shifted = copy.deepcopy(designed)
    shifted.template.phase_deg[:] = shifted.template.phase_deg - 360.0  # the same templates, a turn away
    figure = shifted.plot("templates")
    ax = figure.axes[0]
    points = [line for line in ax.lines if line.get_marker() == "."]
    nominals = [line for line in ax.lines if line.get_marker() == "+"]
    assert points and len(points) == len(nominals)
    for cloud, nominal in zip(points, nominals):
        phase = np.asarray(cloud.get_xdata())
        assert -360 < float(np.asarray(nominal.get_xdata())[0]) <= 0
        assert np.ptp(phase) < 360  # one template, in one piece


def test_an_unstable_loop_meets_no_frequency_domain_spec():
    # Issue 15: an unstable given loop showed robust stability (and tracking) as met.
    from hydrosize.qft import design_qft
    from hydrosize.specs import CaseSpec

    # 1/(s+1)^3 under a gain of 10 (its gain margin is 8): the closed loop is unstable, while |T| stays
    # below the loose robust-stability bound of 100 at every frequency.
    spec = CaseSpec.model_validate({"qft": {
        "family": {"kind": "list", "plants": [{"num": [1.0], "den": [1.0, 3.0, 3.0, 1.0]}]},
        "specs": {"robust_stability": {"max": 100.0}},
        "controller": {"mode": "given", "gain": 10.0}, "prefilter": {"mode": "given", "gain": 1.0}}})
    analysis = design_qft(spec).analysis
    assert not analysis.row("closed_loop_stability").met
    rs = analysis.row("robust_stability")
    assert rs.worst_margin > 0 and not rs.met and not analysis.all_specs_met
    assert "is unstable: no frequency-domain spec holds" in analysis.table()


def test_the_headline_is_the_verdict_on_the_controller_that_runs():
    # Issue 15: "all specs met" was the continuous design's while the sampled one asked for broke a spec.
    from hydrosize.qft import design_qft
    from hydrosize.specs import CaseSpec

    qft = {"family": {"kind": "list", "plants": [{"num": [2.0], "den": [1.0, 1.0]}, {"num": [4.0], "den": [1.0, 2.0]}]},
           "specs": {"robust_stability": {"max": 1.3}},
           "controller": {"mode": "given", "gain": 5.0}, "prefilter": {"mode": "given", "gain": 1.0}}
    continuous = design_qft(CaseSpec.model_validate({"qft": qft}))
    assert continuous.all_specs_met and continuous.summary()[0].startswith(
        "all specs met: True (on the 2 plants of the family, not a parameter box); ")
    # Sampled far too slowly for a 10-20 rad/s loop: the sampled loop breaks what the continuous one meets.
    sampled = design_qft(CaseSpec.model_validate({"qft": {**qft, "discretise": {"sample_time_s": 0.2,
                                                                               "method": "tustin"}}}))
    assert sampled.analysis.all_specs_met and not sampled.sampled.all_specs_met
    assert not sampled.all_specs_met and sampled.metrics()["all_specs_met"] == 0.0
    assert sampled.summary()[0].startswith("all specs met: False (the controller that runs, sampled every 0.2 s: "
                                           "sampling breaks ")
    assert "; continuous: True, on the 2 plants of the family" in sampled.summary()[0]
    # The table under the headline is the sampled controller's, with its margins; the continuous one follows.
    lines = sampled.summary()
    first = lines.index("the controller that runs, sampled every 0.2 s:")
    then = lines.index("the continuous design:")
    assert first < then
    sampled_row = next(line for line in lines[first:then] if line.startswith("robust_stability"))
    continuous_row = next(line for line in lines[then:] if line.startswith("robust_stability"))
    assert sampled_row.split()[1] == "NO" and continuous_row.split()[1] == "yes"
    margin = next(r for r in sampled.sampled.rows if r.spec == "robust_stability").worst_margin
    assert float(sampled_row.split()[2]) == pytest.approx(margin, rel=1e-3)


def test_an_unstable_sampled_loop_meets_no_frequency_domain_spec_either():
    from hydrosize.qft import design_qft
    from hydrosize.specs import CaseSpec

    # 2/(s+1) under a gain of 5, sampled every 0.5 s: the ZOH loop's pole is at z = -3.3.
    spec = CaseSpec.model_validate({"qft": {
        "family": {"kind": "list", "plants": [{"num": [2.0], "den": [1.0, 1.0]}]},
        "specs": {"robust_stability": {"max": 100.0}},
        "controller": {"mode": "given", "gain": 5.0}, "prefilter": {"mode": "given", "gain": 1.0},
        "discretise": {"sample_time_s": 0.5, "method": "tustin"}}})
    result = design_qft(spec)
    assert result.analysis.all_specs_met
    rows = {r.spec: r for r in result.sampled.rows}
    assert not rows["closed_loop_stability"].met and not rows["robust_stability"].met
    assert set(result.sampled.broken) == {"closed_loop_stability", "robust_stability"}


def test_the_automatic_prefilter_holds_the_bounds_dc_gain_and_searches_it_otherwise():
    from hydrosize.qft.prefilter import PrefilterWindow, design_prefilter

    # A window centred 0.5 dB above unity: a free gain goes there; a held one stays at 1 and says
    # how far outside it is.
    w = np.geomspace(0.37, 7.5, 40)
    window = PrefilterWindow(w, np.full(w.size, 0.4), np.full(w.size, 0.6))
    free = design_prefilter(window, 0, 0)
    assert 20 * np.log10(free.prefilter.gain) == pytest.approx(0.5, abs=1e-3) and free.worst_margin_db > 0
    held = design_prefilter(window, 0, 0, dc_gain=1.0)
    assert held.prefilter.gain == 1.0 and held.worst_margin_db == pytest.approx(-0.4)
    # A lead pair lifts the band while F(0) stays 1.
    lifted = design_prefilter(window, 1, 1, dc_gain=1.0, corner_range_rad_s=(1e-3, 1e3))
    assert lifted.prefilter.gain == 1.0 and lifted.worst_margin_db > 0


def test_an_automatic_design_tracks_with_unit_dc_gain_under_the_thesis_bounds(tmp_path):
    # The thesis's T_L and T_U are both 1 at DC: an integrating controller then needs F(0) = 1,
    # or every step settles off its reference.
    spec = {"qft": {"family": {"kind": "list", "plants": [{"num": [0.14, 0.1], "den": [1, 4, 3]},
                                                           {"num": [0.14, 0.3], "den": [1, 5, 8]}]},
                    "specs": {"robust_stability": {"max": 1.6},
                              "tracking": {"upper": {"num": [1], "den": [0.0333333333333, 0.365, 1]},
                                           "lower": {"gain": 1, "poles_rad_s": [15, 3, 4, 5, 60, 20000]}}},
                    "controller": {"mode": "given", "gain": 100, "zeros_rad_s": [1.0], "poles_rad_s": [20, 20],
                                   "integrators": 1},
                    "prefilter": {"mode": "auto", "real_zeros": 2, "real_poles": 3},
                    "analysis": {"points": 200, "step_points": 201}}}
    result = design_qft(CaseSpec.model_validate(spec))
    # The step's final value F(0) T_i(0), from the responses at a vanishing frequency: 1 for every plant.
    w = np.array([1e-9])
    loops = result.controller.response(w)[None, :] * result.analysis_family.response(w)
    final = result.prefilter.response(w)[0] * loops[:, 0] / (1 + loops[:, 0])
    assert np.allclose(np.abs(final), 1.0, atol=1e-6), final
