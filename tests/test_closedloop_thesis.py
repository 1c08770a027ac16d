"""Sections 6.3 and 6.6 on our model: each circuit identified, a QFT design
found automatically for its family, and that design in closed loop at the
thesis's loads. Configuration 2 tracks in both directions, retraction
starting late (the CBVs must crack); configuration 1 degrades while
extending under load (the POCV switching regions)."""
import numpy as np
import pytest

from hydrosize.closedloop import run_closed_loop
from hydrosize.pipeline import run_pipeline
from hydrosize.specs import LoadedCase, parse_yaml_text, CaseSpec

# Identification, an automatic QFT design and the closed loops at the thesis's loads, per circuit:
# a long end-to-end run (make check and CI run it, make test does not).
pytestmark = pytest.mark.long

CASE = """
name: thesis_{configuration}
circuit: {{configuration: {configuration}}}
load: {{attached_mass_kg: 245}}
output: {{directory: {out}}}
identify:
  loads_kg: [0, 368]
  amplitudes_v: [2.68]
  asymmetric: null
  numerator_order: 1
  denominator_order: 2
  band_rad_s: [0.37, 7.5]
qft:
  family_from: unused.h5
  specs:
    robust_stability: {{max: 1.6}}
    sensitivity: {{max: 0.3, frequency_max_rad_s: 3}}
    # The calibrated plants have a slow pole-zero pair below the band (leakage against the
    # arm's load): without this the step creeps the last 2-3 % for seconds.
    output_disturbance: {{max: 0.05, frequency_max_rad_s: 0.2}}
    tracking:
      upper: {{num: [1], den: [0.0333333333333, 0.365, 1]}}
      lower: {{gain: 1, poles_rad_s: [15, 3, 4, 5, 60, 20000]}}
      band_rad_s: [0.37, 7.5]
  design_frequencies_rad_s: [0.05, 0.1, 0.2, 0.37, 0.75, 1.5, 3, 5, 7.5]
  controller: {{mode: auto, integrators: 1, real_zeros: 2, real_poles: 2}}
  prefilter: {{mode: auto, real_zeros: 2, real_poles: 3}}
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
    return {(run.load_kg, run.reference_step_m_s): run for run in loop.runs if run.status == "ok"}


@pytest.fixture(scope="module")
def configuration_2(tmp_path_factory):
    return _closed_loop(2, tmp_path_factory.mktemp("cbv"))


def _start_s(run):
    """When the reference steps, s."""
    return float(run.t[np.argmax(np.abs(run.reference) > 0)])


def test_configuration_2_tracks_in_both_directions_at_every_load(configuration_2):
    assert len(configuration_2) == 10  # 5 loads x 2 directions, none diverged
    for (load, reference), run in configuration_2.items():
        m = run.metrics
        assert abs(m["steady_state_error_m_s"]) < 0.01 * abs(reference), (load, reference)
        assert m["settling_time_s"] < 3.0, (load, reference)  # settled: no sustained oscillation
        assert m["overshoot_pct"] < 5.0, (load, reference)
        # Past its start, every run stays inside the T_L-T_U envelope (how closely it follows T_L in
        # the first few tenths of a second depends on the design the search finds: docs/closed-loop.md).
        after = run.t >= _start_s(run) + 0.6
        lower, upper = np.minimum(run.lower, run.upper), np.maximum(run.lower, run.upper)
        slack = 0.02 * abs(reference)
        assert np.all((run.v[after] >= lower[after] - slack) & (run.v[after] <= upper[after] + slack)), \
            (load, reference)


def test_configuration_2_starts_retracting_late_and_then_stays_inside_the_envelope(configuration_2):
    # Section 6.6: the counterbalance valves' resistance shows at the beginning of motion. Retracting,
    # CBV_A cracks only once the pump has pressurised its line (~4.7 MPa): the piston starts
    # ~0.2 s after the step, behind T_L; past that it is inside the envelope (docs/closed-loop.md).
    for load in (0, 41, 122, 245, 368):
        run = configuration_2[(load, -0.03)]
        assert not run.metrics["inside_envelope"]
        after = run.t >= _start_s(run) + 0.6
        lower, upper = np.minimum(run.lower, run.upper), np.maximum(run.lower, run.upper)
        slack = 0.02 * 0.03
        assert np.all((run.v[after] >= lower[after] - slack) & (run.v[after] <= upper[after] + slack)), load
        extending = configuration_2[(load, 0.03)]
        moved = lambda r: float(r.t[np.argmax(np.abs(r.v) > 0.1 * 0.03)]) - _start_s(r)  # noqa: E731
        assert moved(run) > moved(extending) + 0.05, load


def test_configuration_1_degrades_extending_under_load(tmp_path):
    # Section 6.3, Fig. 6.22: undesirable velocity regions extending under load (the POCVs switching);
    # retraction and the unloaded extension are clean. Our model degrades from 41 kg up, the thesis
    # from 245 kg (docs/closed-loop.md).
    # One line between degraded and clean: an overshoot of 10 % (the loaded runs 26-35 %, the unloaded
    # one 5.3 % with the noise-band design of 2026-12-24, 3.7 % with the high-frequency-gain one).
    degraded_pct = 10.0
    runs = {key: run.metrics for key, run in _closed_loop(1, tmp_path).items()}
    for load in (41, 122, 245, 368):
        extending, retracting = runs[(load, 0.03)], runs[(load, -0.03)]
        assert extending["overshoot_pct"] > degraded_pct and not extending["inside_envelope"], load
        assert retracting["overshoot_pct"] < 5.0 and retracting["inside_envelope"], load
    assert runs[(0, 0.03)]["overshoot_pct"] < degraded_pct and runs[(0, -0.03)]["inside_envelope"]
