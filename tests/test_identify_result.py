"""The identify stage's shape: the run function on a bare spec and on a loaded
case, the missing-section error, the optimised circuit as input, the result
written and read back to the same artefact and plotted, and the family the
QFT stage reads (flagged members skipped, the nominal picked by name)."""
import subprocess
import sys

import h5py
import numpy as np
import pytest
import yaml
from matplotlib.figure import Figure
from scipy import signal as sps

from hydrosize.artefacts import same_contents
from hydrosize.errors import SpecError, UserError
from hydrosize.identify import IdentificationResult, identify_plants, identify_records, read_family
from hydrosize.identify.experiments import ExperimentRecord, write_record_csv
from hydrosize.sim.signals import chirp
from hydrosize.specs import CaseSpec, IdentifyChirp, IdentifySpec, load_case

# A 35 s chirp at 100 Hz: a tenth of a second per case.
DT_S, DURATION_S = 1e-2, 35.0
PLANT = ([0.41138, 1.2564], [1, 14.39, 47.45])
# Output noise as a fraction of rms(y): at 1.0 the fit is still finite but TIC ~ 0.41 > 0.3 flags it.
NOISE = {"rig_b": 0.05, "rig_a": 0.05, "rig_noisy": 1.0}


def write_records(folder):
    t = np.arange(0, DURATION_S + 1e-9, DT_S)
    u = chirp(t, IdentifyChirp(amplitude_v=2.68, duration_s=DURATION_S))
    y = sps.lsim(PLANT, u, t)[1]
    for k, (name, noise) in enumerate(NOISE.items()):
        v = y + noise * np.sqrt(np.mean(y ** 2)) * np.random.default_rng(k).standard_normal(y.size)
        write_record_csv(folder / f"{name}.csv", ExperimentRecord(name, t, u, v))


def spec_text(folder, relative=True, extra=""):
    files = "\n".join(f"      - {{path: {name + '.csv' if relative else folder / (name + '.csv')}}}"
                      for name in NOISE)
    return (f"name: rig\ncircuit: {{configuration: 1}}\nidentify:\n  chirp: {{duration_s: {DURATION_S}}}\n"
            f"{extra}  measured:\n    files:\n{files}\n")


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rig")
    write_records(folder)
    path = folder / "rig.yaml"
    path.write_text(spec_text(folder))
    result = identify_plants(load_case(path))
    artefact = result.write(folder / "identify.h5")
    return folder, result, artefact


def test_a_loaded_case_and_a_bare_spec_give_results_with_their_spec(rig, tmp_path):
    folder, result, _ = rig
    assert isinstance(result, IdentificationResult) and result.spec == load_case(folder / "rig.yaml").spec
    # A bare spec takes relative paths from the working folder: give absolute ones.
    spec = CaseSpec.model_validate(yaml.safe_load(spec_text(folder, relative=False)))
    seen = []
    bare = identify_plants(spec, progress=lambda done, total, detail: seen.append((done, total, detail)))
    assert bare.spec == spec and bare.source == "measured"
    assert seen == [(0, 3, "identifying rig: 3 measured records"), (1, 3, "rig_b"), (2, 3, "rig_a"),
                    (3, 3, "rig_noisy")]
    np.testing.assert_array_equal(bare.family.num, result.family.num)


def test_a_missing_section_is_a_spec_error_naming_it(tmp_path):
    bare = CaseSpec.model_validate({"circuit": {"configuration": 1}})
    with pytest.raises(SpecError, match="no identify section; identify needs one"):
        identify_plants(bare)
    path = tmp_path / "plain.yaml"
    path.write_text("circuit: {configuration: 1}\n")
    with pytest.raises(SpecError, match=r"plain\.yaml: no identify section.*docs/identify\.md"):
        identify_plants(load_case(path))


def test_an_optimize_input_runs_on_the_optimised_circuit(rig, tmp_path):
    from hydrosize.optimize import size_valves

    folder, result, _ = rig
    # Four evaluations of a half-second step: an optimize.h5 whose circuit differs from the rig's (its oil).
    sizing = CaseSpec.model_validate({
        "name": "sizing", "circuit": {"configuration": 1, "fluid": {"bulk_modulus_pa": 1.0e9}},
        "signal": {"kind": "step", "amplitude_v": 2.0, "start_s": 0.05, "duration_s": 0.5},
        "optimize": {"parameters": {"pocv_a.pilot_ratio": [1, 5]}, "max_evals": 4, "workers": 1}})
    sized = size_valves(sizing)
    optimize_h5 = sized.write(tmp_path / "optimize.h5")
    optimised = identify_plants(load_case(folder / "rig.yaml"), inputs={"optimize": optimize_h5})
    assert optimised.spec.circuit == sized.optimised_spec.circuit != result.spec.circuit
    assert optimised.spec.circuit.fluid.bulk_modulus_pa == 1.0e9
    assert optimised.spec.identify == result.spec.identify and optimised.spec.name == "rig"


def test_the_result_reads_back_to_the_same_artefact(rig, tmp_path):
    _, result, artefact = rig
    back = IdentificationResult.read(artefact)
    assert type(back) is IdentificationResult and back.spec == result.spec
    assert same_contents(artefact, back.write(tmp_path / "again.h5")) == []
    assert [c.name for c in back.cases] == list(NOISE)
    assert back.summary() == result.summary() and back.report_lines() == result.report_lines()
    assert back.figure_names() == result.figure_names()
    np.testing.assert_equal(back.metrics(), result.metrics())
    case, original = back.cases[2], result.cases[2]
    np.testing.assert_array_equal(case.frf.G_uy, original.frf.G_uy)
    # v_predicted holds y_hat plus the record's mean: y_hat comes back to rounding.
    scale = np.abs(original.record.v_m_s).max()
    np.testing.assert_allclose(case.check.y_hat, original.check.y_hat, rtol=0, atol=1e-12 * scale)
    assert case.fit.band_rad_s == original.fit.band_rad_s and case.fit.n_points == original.fit.n_points


def test_every_figure_plots_from_the_result_and_from_the_artefact(rig):
    _, result, artefact = rig
    names = result.figure_names()
    assert names == ["bode_rig_b", "bode_rig_a", "bode_rig_noisy", "all_cases", "time_check", "family"]
    for name in names:
        assert isinstance(result.plot(name), Figure), name
    # Read back in a fresh process: plotting imports neither pyplot nor a backend switch.
    script = (f"import sys\nfrom hydrosize.identify import IdentificationResult\n"
              f"r = IdentificationResult.read({str(artefact)!r})\n"
              f"figures = [r.plot(n) for n in r.figure_names()]\n"
              f"print(len(figures), 'matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True).stdout
    assert out.split() == [str(len(names)), "False"]


def test_summary_metrics_and_report_flag_the_noisy_case(rig):
    _, result, _ = rig
    lines = result.summary()
    assert lines[0].startswith("3 cases (measured) in ") and lines[0].endswith("; family of 3 plants")
    assert "FLAGGED: poor time-domain match" in lines[5] and "rig_noisy" in lines[5]
    # Under each case, its coefficients with their 95 % intervals and the band the fit used.
    fit = result.cases[0].fit
    assert np.all(np.isfinite(fit.standard_error)) and np.all(fit.standard_error > 0)
    assert lines[2] == ("    " + ", ".join(f"{n} {v:.4g} +/- {1.959964 * e:.2g}" for n, v, e in
                                           zip(fit.names, fit.values, fit.standard_error))
                        + f" (95 % intervals from the record's noise); coherent band {fit.omega_rad_s.min():.3g}-"
                        f"{fit.omega_rad_s.max():.3g} rad/s")
    assert lines[7].startswith("  b1: ") and len(lines) == 1 + 2 * 3 + 5
    metrics = result.metrics()
    assert metrics["cases"] == 3 and metrics["flagged"] == 1 and 0.3 < metrics["worst_tic"] < 0.6
    assert result.failures() == []
    report = result.report_lines()
    assert report[:2] == ["| case | J | TIC | flagged |", "|---|---|---|---|"]
    assert report[4].startswith("| rig_noisy |") and report[4].endswith("| yes |")
    assert report[-1].startswith("Family ranges: b1 ")


def test_read_family_skips_the_flagged_member(rig):
    _, result, artefact = rig
    assert result.family.case_names == list(NOISE) and list(result.family.flagged) == ["rig_noisy"]
    family = read_family(artefact)
    assert family.case_names == ["rig_b", "rig_a"] and family.excluded == ["rig_noisy"]
    np.testing.assert_array_equal(family.num, result.family.num[:2])
    np.testing.assert_array_equal(family.den, result.family.den[:2])
    assert family.case_names[family.nominal_index] == "rig_a"  # the first in name order
    everything = read_family(artefact, skip_flagged=False)
    assert everything.case_names == list(NOISE) and everything.size == 3


def test_read_family_honours_a_nominal_attribute(rig, tmp_path):
    _, result, _ = rig
    path = result.write(tmp_path / "nominal.h5")
    with h5py.File(path, "a") as f:
        f["family"].attrs["nominal"] = "rig_b"
    family = read_family(path)
    assert family.case_names[family.nominal_index] == "rig_b"
    with h5py.File(path, "a") as f:
        f["family"].attrs["nominal"] = "rig_noisy"
    with pytest.raises(UserError, match=r"nominal\.h5: family/ attribute nominal 'rig_noisy'"):
        read_family(path)


def test_read_family_refuses_a_family_with_no_usable_member(rig, tmp_path):
    folder, _, _ = rig
    path = tmp_path / "strict.yaml"
    path.write_text(spec_text(folder, relative=False, extra="  max_tic: 0.001\n"))
    strict = identify_plants(load_case(path))
    assert len(strict.family.flagged) == 3 and strict.family.size == 3
    artefact = strict.write(tmp_path / "strict.h5")
    with pytest.raises(UserError, match=r"strict\.h5: no usable plant in family/: every member is flagged"):
        read_family(artefact)
    with pytest.raises(UserError, match="expected a 'identification' artefact"):
        with h5py.File(tmp_path / "other.h5", "w") as f:
            f.attrs.update({"kind": "simulation", "schema_version": 1})
        read_family(tmp_path / "other.h5")


def test_an_empty_family_is_a_failure():
    empty = np.zeros(0)
    failed = ExperimentRecord("m368kg_u4.18V", empty, empty, empty, error="simulation diverged at t = 3 s")
    result = identify_records([failed], IdentifySpec())
    assert result.family.size == 0 and result.figure_names() == []
    assert result.failures() == ["identify: none of the 1 cases gave a usable fit; the family is empty "
                                 "(see the flags above)"]
    assert result.summary()[1] == f"  {'m368kg_u4.18V':24s} FLAGGED: experiment failed: simulation diverged at t = 3 s"
