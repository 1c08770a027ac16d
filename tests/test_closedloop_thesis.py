"""Sections 6.3 and 6.6 on our model: each circuit identified, a QFT design
found automatically for its family, and that design in closed loop at the
thesis's loads. Configuration 2 tracks in both directions and retraction
settles faster than extension; configuration 1 degrades while extending
under load (the POCV switching regions)."""
import pytest

from hydrosize.closedloop import run_closed_loop
from hydrosize.pipeline import run_pipeline
from hydrosize.specs import LoadedCase, parse_yaml_text, CaseSpec

CASE = """
name: thesis_{configuration}
circuit: {{configuration: {configuration}}}
load: {{attached_mass_kg: 245}}
output: {{directory: {out}}}
identify:
  loads_kg: [0, 368]
  amplitudes_v: [2.68]
  asymmetric: null
  numerator_order: 0
  denominator_order: 1
  band_rad_s: [0.37, 18]
qft:
  family_from: unused.h5
  specs:
    robust_stability: {{max: 1.6}}
    sensitivity: {{max: 0.3, frequency_max_rad_s: 3}}
    tracking:
      upper: {{num: [1], den: [0.0333333333333, 0.365, 1]}}
      lower: {{gain: 1, poles_rad_s: [15, 3, 4, 5, 60, 20000]}}
      band_rad_s: [0.37, 7.5]
  controller: {{mode: auto, integrators: 1, real_zeros: 2, real_poles: 2}}
  prefilter: {{mode: auto, real_zeros: 1, real_poles: 2}}
closed_loop:
  references_m_s: [0.03, -0.03]
  duration_s: 6
"""


def _closed_loop(configuration, tmp_path):
    spec = CaseSpec.model_validate(parse_yaml_text(CASE.format(configuration=configuration, out=tmp_path), "case"))
    case = LoadedCase(spec, tmp_path / f"thesis_{configuration}.yaml")
    result = run_pipeline(case, ["identify", "qft-design"])
    assert result.ran == ["identify", "qft-design"]
    loop = run_closed_loop(case, workers=2, inputs={"qft-design": tmp_path / "qft.h5"})
    return {(run.load_kg, run.reference_step_m_s): run.metrics for run in loop.runs if run.status == "ok"}


@pytest.fixture(scope="module")
def configuration_2(tmp_path_factory):
    return _closed_loop(2, tmp_path_factory.mktemp("cbv"))


def test_configuration_2_tracks_in_both_directions_at_every_load(configuration_2):
    assert len(configuration_2) == 10  # 5 loads x 2 directions, none diverged
    for (load, reference), m in configuration_2.items():
        assert abs(m["steady_state_error_m_s"]) < 0.01 * abs(reference), (load, reference)
        assert m["settling_time_s"] < 3.0, (load, reference)  # settled: no sustained oscillation
        assert m["overshoot_pct"] < 5.0 and m["inside_envelope"], (load, reference)


def test_configuration_2_retracts_faster_than_it_extends(configuration_2):
    for load in (0, 41, 122, 245, 368):
        assert configuration_2[(load, -0.03)]["settling_time_s"] < configuration_2[(load, 0.03)]["settling_time_s"]


def test_configuration_1_degrades_extending_at_245_and_368_kg(tmp_path):
    runs = _closed_loop(1, tmp_path)
    for load in (245, 368):
        extending, retracting = runs[(load, 0.03)], runs[(load, -0.03)]
        assert extending["overshoot_pct"] > 5.0 and not extending["inside_envelope"], load
        assert retracting["overshoot_pct"] < 5.0 and retracting["inside_envelope"], load
    clean = runs[(0, 0.03)]
    assert clean["overshoot_pct"] < 5.0 and clean["inside_envelope"]
