"""The model linearised about steady motion (issue 18): the linear plant moves as the
nonlinear model does under a small command change, its low-frequency gain and pump
pole are the circuit's, a motion that is not steady is refused, and identify fits it."""
import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize.circuits import layout as L
from hydrosize.cli import app
from hydrosize.identify.linearise import linearise, operating_point
from hydrosize.simulation.run import run_kernel
from hydrosize.specs import CaseSpec, load_case

runner = CliRunner()


def _nonlinear_change(spec, point, du_v, duration_s):
    """The velocity's change under ``du_v`` from the operating point, the unperturbed
    motion subtracted (the arm's load makes the speed drift along the stroke)."""
    n = int(round(duration_s / spec.step_s))
    runs = []
    for du in (0.0, du_v):
        u = np.full(n + 1, point.command_v)
        u[int(round(0.1 / spec.step_s)):] += du
        states, _, _ = run_kernel(point.parameters, point.state, u, spec.step_s, n, spec.record_every,
                                  spec.method, spec.rtol or 0.0)
        runs.append(states[:, L.V])
    return runs[1] - runs[0]


@pytest.mark.parametrize("direction", ["extension", "retraction"])
def test_the_linearisation_moves_as_the_nonlinear_model_does_under_a_small_step(direction):
    spec = load_case(CONFIGS / "cbv_high_load.yaml").spec
    point = operating_point(spec, direction, 0.03)
    assert point.steady and point.velocity_m_s == pytest.approx(0.03 if direction == "extension" else -0.03, rel=0.1)
    du_v = 0.02 * np.sign(point.command_v)  # 2 % of the command: small against the motion
    dt_s = 1.0 / spec.solver.output_rate_hz
    nonlinear = _nonlinear_change(spec, point, du_v, 2.0)
    step = np.where(np.arange(nonlinear.size) * dt_s >= 0.1 - 1e-12, du_v, 0.0)
    linear = linearise(point).simulate(dt_s, step)
    # Within 3 % of the step's final change all along: the frozen plant is the circuit's small-signal plant.
    assert np.max(np.abs(linear - nonlinear)) < 0.03 * np.max(np.abs(nonlinear))
    assert np.max(np.abs(nonlinear)) > 0.5 * abs(du_v) * 0.033  # it moved by about k/A per volt


def test_the_pump_lag_and_the_area_ratio_set_the_small_signal_plant():
    spec = load_case(CONFIGS / "cbv_high_load.yaml").spec
    pump, actuator = spec.circuit.pump, spec.circuit.actuator
    plants = {d: linearise(operating_point(spec, d, 0.03)) for d in ("extension", "retraction")}
    for direction, area in (("extension", actuator.cap_area_m2), ("retraction", actuator.rod_side_area_m2)):
        plant = plants[direction]
        assert np.min(np.abs(np.linalg.eigvals(plant.A) + 1 / pump.time_constant_s)) < 1e-6 / pump.time_constant_s
        # Below the pump's pole the piston follows the pump's flow over the area it feeds.
        assert abs(plant.response([0.1])[0]) == pytest.approx(pump.flow_gain_m3_s_per_v / area, rel=0.03)


def test_a_chattering_circuit_has_no_operating_point_and_its_case_is_flagged():
    # Configuration 1 retracting under the arm's load: the POCV chatters at 0.03 m/s.
    from hydrosize.identify import identify_plants

    section = {"loads_kg": [245], "amplitudes_v": [0.5], "asymmetric": None, "linearised": True,
               "direction": "retraction", "mean_speed_m_s": 0.03, "workers": 1}
    spec = CaseSpec.model_validate({"circuit": {"configuration": 1}, "load": {"attached_mass_kg": 245},
                                    "identify": section})
    point = operating_point(spec, "retraction", 0.03)
    assert not point.steady
    result = identify_plants(spec)
    (case,) = result.cases
    assert case.name == "m245kg_retraction_linearised"
    assert case.flags and "no steady operating point" in case.flags[0] and "retraction at" in case.flags[0]


def test_an_unstable_linearisation_gives_no_plant_and_says_why(monkeypatch):
    # A steady motion whose linear model has a growing mode: simulating it would overflow (a
    # co-design's candidate circuit met one); its case is flagged instead.
    from hydrosize.identify import identify_plants
    from hydrosize.identify import linearise as module

    real = module.linearise

    def unstable(point):
        model = real(point)
        model.A = model.A + 0.5 * np.eye(model.A.shape[0])     # every mode grows at 0.5 1/s or faster
        return model

    monkeypatch.setattr(module, "linearise", unstable)
    section = {"loads_kg": [245], "amplitudes_v": [0.5], "asymmetric": None, "linearised": True,
               "direction": "extension", "mean_speed_m_s": 0.03, "workers": 1}
    spec = CaseSpec.model_validate({"circuit": {"configuration": 2}, "load": {"attached_mass_kg": 245},
                                    "identify": section})
    (case,) = identify_plants(spec).cases
    assert case.flags and "is unstable (a mode growing at" in case.flags[0] and "extension at" in case.flags[0]


def test_identify_fits_the_linearised_plants_of_both_directions(tmp_path):
    from hydrosize.identify import identify_plants

    case = load_case(CONFIGS / "cbv_high_load.yaml")
    spec = case.spec.model_copy(deep=True)
    spec.identify = type(spec.identify).model_validate(
        {"loads_kg": [0, 368], "amplitudes_v": [0.5], "asymmetric": None, "linearised": True,
         "mean_speed_m_s": 0.03, "numerator_order": 0, "denominator_order": 1, "workers": 1,
         "chirp": {"duration_s": 30.0}})
    result = identify_plants(spec)
    assert [c.name for c in result.cases] == ["m0kg_extension_linearised", "m0kg_retraction_linearised",
                                             "m368kg_extension_linearised", "m368kg_retraction_linearised"]
    pump, actuator = spec.circuit.pump, spec.circuit.actuator
    for c in result.cases:
        assert not c.flags, c.flags
        b0, a0 = c.fit.values
        area = actuator.cap_area_m2 if "extension" in c.name else actuator.rod_side_area_m2
        # b0/(s + a0): the pump's pole (the oil's compliance adds a little lag in the band) and its
        # flow gain over the area, well determined.
        assert a0 == pytest.approx(1 / pump.time_constant_s, rel=0.05)
        assert b0 / a0 == pytest.approx(pump.flow_gain_m3_s_per_v / area, rel=0.05)
        assert np.all(c.fit.interval_percent < 5)
        assert c.record.source == "linearisation"
    assert result.source == "linearisation" and result.family.size == 4


@pytest.mark.parametrize("extra, message", [
    ("  asymmetric: {amplitude_v: 2.68}\n", "identify.asymmetric: a linearised experiment has no asymmetric chirp"),
    ("  asymmetric: null\n  operating_positions_m: [0.3]\n", "identify.operating_positions_m: 0.3 m must lie inside"),
])
def test_bad_linearised_sections_exit_2(tmp_path, extra, message):
    spec = tmp_path / "linearised.yaml"
    spec.write_text("circuit: {configuration: 2}\nidentify:\n  loads_kg: [0]\n  linearised: true\n"
                    "  mean_speed_m_s: 0.03\n  workers: 1\n" + extra)
    result = runner.invoke(app, ["identify", str(spec), "--out", str(tmp_path / "identify.h5")])
    assert result.exit_code == 2 and message in result.output and "Traceback" not in result.output, result.output
    assert not (tmp_path / "identify.h5").exists()
