"""The closed loop: filters and their discretisation against scipy, the
controller step's saturation and anti-windup, step metrics on known
responses, the loop on the circuit, the sampled controller a qft.h5 stores
and the optimised circuit an optimize.h5 gives, the result's artefact,
figure and reports, and the CLI."""
import dataclasses

import h5py
import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy import signal
from typer.testing import CliRunner

from hydrosize.artefacts import same_contents
from hydrosize.cli import app
from hydrosize.closedloop import ClosedLoopResult, run_closed_loop
from hydrosize.closedloop.kernel import controller_step, sos_step
from hydrosize.closedloop.metrics import step_metrics
from hydrosize.errors import SpecError, UserError
from hydrosize.lti import Zpk, discretise
from hydrosize.specs import CaseSpec, LoadedCase

runner = CliRunner()
C2 = {"gain": 50528, "zeros_rad_s": [23.66, 8.6], "poles_rad_s": [1944, 44.72]}
PI = {"gain": 300, "zeros_rad_s": [10], "integrators": 1}


@pytest.mark.parametrize("compiled", [True, False], ids=["jit", "python"])
def test_sos_step_is_scipy_sosfilt(compiled):
    rng = np.random.default_rng(1)
    sos = signal.butter(4, 0.1, output="sos")
    x = rng.standard_normal(300)
    step = sos_step if compiled else sos_step.py_func
    state = np.zeros((sos.shape[0], 2))
    y = np.array([step(sos, state, value) for value in x])
    assert np.allclose(y, signal.sosfilt(sos, x), atol=1e-12)


def test_anti_windup_keeps_the_state_where_the_limit_is():
    sos = discretise(Zpk.from_form(**PI), 1e-3).sos
    feedthrough = float(np.prod(sos[:, 0]))
    results = {}
    for anti_windup in (True, False):
        state, scratch = np.zeros((sos.shape[0], 2)), np.zeros((sos.shape[0], 2))
        for _ in range(2000):  # 2 s of a constant error the limit cannot remove
            command, saturated = controller_step(sos, state, scratch, 0.01, feedthrough, 1.0, 0.0, anti_windup)
        assert command == 1.0 and saturated
        # What the controller would now output with the error gone.
        results[anti_windup] = controller_step(sos, state.copy(), scratch, 0.0, feedthrough, 1e9, 0.0, False)[0]
    assert results[True] == pytest.approx(1.0, rel=1e-6)  # the state holds the limit, not beyond
    assert results[False] > 5.0  # the integrator wound up: 300 * 0.01 * 2 s = 6 V


def test_dead_band_compensation_and_saturation():
    sos = np.array([[2.0, 0, 0, 1.0, 0, 0]])  # a pure gain of 2
    state, scratch = np.zeros((1, 2)), np.zeros((1, 2))
    assert controller_step(sos, state, scratch, 0.5, 2.0, 10.0, 1.82, True) == (pytest.approx(2.82), False)
    assert controller_step(sos, state, scratch, -0.5, 2.0, 10.0, 1.82, True) == (pytest.approx(-2.82), False)
    assert controller_step(sos, state, scratch, 0.0, 2.0, 10.0, 1.82, True) == (0.0, False)
    assert controller_step(sos, state, scratch, 9.0, 2.0, 10.0, 1.82, True) == (10.0, True)


def test_step_metrics_of_a_first_order_response():
    tau, step_time = 0.1, 0.2
    t = np.arange(0, 3, 1e-3)
    v = np.where(t >= step_time, 0.03 * (1 - np.exp(-(t - step_time) / tau)), 0.0)
    reference = np.where(t >= step_time, 0.03, 0.0)
    m = step_metrics(t, reference, v, np.zeros_like(t), np.zeros(t.size, bool), np.zeros_like(t), step_time,
                     envelope=(0.95 * reference, 1.05 * reference + 1e-3))
    assert m["rise_time_s"] == pytest.approx(tau * np.log(9), abs=2e-3)
    assert m["settling_time_s"] == pytest.approx(tau * np.log(50), abs=2e-3)
    assert m["overshoot_pct"] == 0 and abs(m["steady_state_error_m_s"]) < 1e-9
    assert not m["inside_envelope"]  # it starts below 95 % of the step
    m = step_metrics(t, -reference, -v, np.zeros_like(t), np.zeros(t.size, bool), np.zeros_like(t), step_time,
                     envelope=(-v * 0.98, -v * 1.02))
    assert m["inside_envelope"] and m["settling_time_s"] == pytest.approx(tau * np.log(50), abs=2e-3)


def _case(**section):
    return CaseSpec.model_validate({"circuit": {"configuration": 2},
                                    "closed_loop": {"controller": PI, "workers": 1, "duration_s": 3.0, **section}})


def test_a_pi_loop_on_configuration_2_tracks_the_reference_in_both_directions():
    result = run_closed_loop(_case(loads_kg=[0], references_m_s=[0.03, -0.03]))
    for run in result.runs:
        assert run.status == "ok"
        assert abs(run.metrics["steady_state_error_m_s"]) < 0.02 * 0.03
        assert run.metrics["saturation_time_s"] == 0
        # Velocity is the derivative of position: the loop's x and v agree.
        assert np.allclose(np.gradient(run.x, run.t)[10:-10], run.v[10:-10], atol=2e-3)


def test_the_published_c2_at_1_khz_is_reported_not_hidden():
    # 147 dB of high-frequency gain at 1 kHz sampling: the command saturates
    # nearly all the time; the tool reports it in the metrics.
    result = run_closed_loop(_case(controller=C2, loads_kg=[245], references_m_s=[0.03], duration_s=1.0))
    run = result.runs[0]
    assert run.status in ("ok", "diverged")
    if run.status == "ok":
        assert run.metrics["saturation_time_s"] > 0.5 and not run.metrics["inside_envelope"]


def test_closed_loop_cli_writes_the_artefact_and_figure(tmp_path):
    spec = tmp_path / "cl.yaml"
    spec.write_text("circuit: {configuration: 2}\nclosed_loop:\n"
                    "  controller: {gain: 300, zeros_rad_s: [10], integrators: 1}\n"
                    "  loads_kg: [0, 245]\n  references_m_s: [0.03, -0.03]\n  duration_s: 1.5\n  workers: 2\n")
    out = tmp_path / "closed_loop.h5"
    result = runner.invoke(app, ["closed-loop", str(spec), "--out", str(out), "--plot"])
    assert result.exit_code == 0, result.output
    assert out.with_suffix(".png").stat().st_size > 10_000
    with h5py.File(out) as f:
        assert f.attrs["kind"] == "closed_loop"
        assert set(f["runs"]) == {"0kg_+0.03m_s", "0kg_-0.03m_s", "245kg_+0.03m_s", "245kg_-0.03m_s"}
        run = f["runs/0kg_-0.03m_s"]
        for name in ("reference", "v", "error", "command", "x", "p_A", "p_B"):
            assert "units" in run[name].attrs, name
        assert run.attrs["direction"] == "retraction" and "settling_time_s" in run.attrs
        assert f["metrics/settling_time_s"].shape == (4,)
        assert f["controller/discrete/sos"].shape[1] == 6


@pytest.mark.parametrize("section, message", [
    ("loads_kg: [0]", "closed_loop: no controller; give closed_loop.controller or closed_loop.qft_artefact"),
    ("controller: {gain: 1}\n  loads_kg: [0, 245, 0]", "closed_loop.loads_kg: [0.0, 245.0, 0.0] repeats a value"),
    ("controller: {gain: 1}\n  qft_artefact: qft.h5", "give either qft_artefact or controller/prefilter"),
    ("qft_artefact: missing/qft.h5", "qft.h5: artefact not found"),
    ("controller: {gain: 1, zeros_rad_s: [1, 2], poles_rad_s: [3]}", "improper: 1 more zeros than poles"),
    ("controller: {gain: 1}\n  references_m_s: [0.03, 0]", "every reference step must be non-zero"),
    ("controller: {gain: 1}\n  sample_rate_hz: 3000", "whole number of integration steps"),
    ("controller: {gain: 1}\n  saturation_v: 20", "closed_loop.saturation_v"),
])
def test_bad_closed_loop_sections_exit_2(tmp_path, section, message):
    spec = tmp_path / "bad.yaml"
    spec.write_text(f"circuit: {{configuration: 1}}\nclosed_loop:\n  {section}\n")
    result = runner.invoke(app, ["closed-loop", str(spec), "--out", str(tmp_path / "o.h5")])
    assert result.exit_code == 2 and message in result.output, result.output
    assert not (tmp_path / "o.h5").exists()


# A small sampled QFT design: a given PI on two first-order plants, sampled
# at 1 kHz by Tustin prewarped at 1000 rad/s, unlike the closed-loop section's plain Tustin.
QFT = {"family": {"kind": "list", "plants": [{"num": [0.043], "den": [0.032, 1]}, {"num": [0.03], "den": [0.03, 1]}]},
       "controller": {"mode": "given", **PI}, "prefilter": {"mode": "given", "gain": 1.0},
       "analysis": {"points": 100}, "discretise": {"sample_time_s": 0.001, "prewarp_frequency_rad_s": 1000.0}}


@pytest.fixture(scope="module")
def qft_h5(tmp_path_factory):
    from hydrosize.qft import design_qft
    spec = CaseSpec.model_validate({"circuit": {"configuration": 2}, "qft": QFT})
    return design_qft(spec).write(tmp_path_factory.mktemp("qft") / "qft.h5")


def _loop_case(**section):
    return CaseSpec.model_validate({"circuit": {"configuration": 2}, "closed_loop": {
        "loads_kg": [0], "references_m_s": [0.03], "duration_s": 0.4, "workers": 1, **section}})


@pytest.fixture(scope="module")
def short_loop():
    """Two loads (not in alphabetical order), one step, run on a bare CaseSpec."""
    return run_closed_loop(_case(loads_kg=[41, 245], references_m_s=[0.03], duration_s=0.5))


def test_the_run_carries_its_spec_from_a_bare_spec_and_from_a_loaded_case(short_loop, tmp_path):
    assert short_loop.spec.closed_loop.loads_kg == [41, 245]
    case = LoadedCase(_loop_case(controller=PI), tmp_path / "case.yaml")
    calls = []
    result = run_closed_loop(case, progress=lambda done, total, detail: calls.append((done, total, detail)))
    assert result.spec == case.spec and result.sampled.source == "spec"
    assert calls[0][0] == 0 and calls[-1] == (1, 1, "0kg_+0.03m_s")


def test_the_artefact_reads_back_into_the_same_result_and_writes_the_same_file(short_loop, tmp_path):
    # One run marked diverged: its metrics are absent and the table holds NaN there.
    diverged = dataclasses.replace(short_loop.runs[1], status="diverged", metrics={}, message="diverged at t = 0.3 s")
    result = dataclasses.replace(short_loop, runs=[short_loop.runs[0], diverged])
    first = result.write(tmp_path / "a" / "closed_loop.h5")
    back = ClosedLoopResult.read(first)
    assert type(back) is ClosedLoopResult
    assert same_contents(first, back.write(tmp_path / "b" / "closed_loop.h5")) == []
    assert [r.name for r in back.runs] == [r.name for r in result.runs]  # run order, not alphabetical
    metrics = result.runs[0].metrics
    assert back.runs[0].metrics.keys() == metrics.keys() and back.runs[1].metrics == {}
    assert all(np.array_equal(back.runs[0].metrics[k], v, equal_nan=True) for k, v in metrics.items())
    assert np.array_equal(back.sampled.controller_discrete.sos, result.sampled.controller_discrete.sos)
    assert back.sampled.controller == result.sampled.controller and back.spec == result.spec
    assert back.summary() == result.summary() and back.report_lines() == result.report_lines()
    assert back.failures() == result.failures() == ["245kg_+0.03m_s: diverged at t = 0.3 s", "1 of 2 runs diverged"]
    assert back.metrics()["diverged"] == 1.0 and back.metrics()["runs"] == 2.0
    for name in back.figure_names():
        assert isinstance(back.plot(name), Figure)
    assert [p.name for p in back.save_figures(first)] == ["closed_loop.png"]


def test_summary_and_report_have_a_row_per_run(short_loop):
    lines = short_loop.summary()
    settled = sum(1 for r in short_loop.runs if np.isfinite(r.metrics["settling_time_s"]))
    assert lines[0] == f"{settled} of 2 runs settled" and len(lines) == 2 + 2
    assert lines[1].split()[:3] == ["load", "ref", "m/s"]
    assert short_loop.failures() == []
    report = short_loop.report_lines()
    assert report[0].startswith("| run | status | rise_time_s") and len(report) == 2 + 2
    assert report[3].startswith("| 245kg_+0.03m_s | ok | ")
    assert set(short_loop.metrics()) == {"runs", "diverged", "worst_settling_time_s", "worst_overshoot_pct",
                                         "worst_steady_state_error_m_s", "all_inside_envelope"}


def test_a_case_without_a_closed_loop_section_is_a_spec_error():
    with pytest.raises(SpecError, match="no closed_loop section; closed-loop needs one"):
        run_closed_loop(CaseSpec.model_validate({"circuit": {"configuration": 2}}))


def test_the_loop_runs_the_sampled_controller_the_qft_h5_stores(qft_h5, tmp_path):
    result = run_closed_loop(_loop_case(), inputs={"qft-design": qft_h5})
    path = result.write(tmp_path / "closed_loop.h5")
    with h5py.File(path) as loop, h5py.File(qft_h5) as design:
        for name in ("controller", "prefilter"):
            assert np.array_equal(loop[f"{name}/discrete/sos"][()], design[f"{name}/discrete/sos"][()]), name
        assert loop.attrs["controller_source"] == str(qft_h5)
        stored = loop["controller/discrete/sos"][()]
    # Not the section's own sampling of the same C(s): the design's.
    assert not np.allclose(stored, discretise(Zpk.from_form(**PI), 1e-3).sos)
    assert result.runs[0].status == "ok"


def test_a_qft_h5_sampled_at_another_rate_is_refused_naming_both(qft_h5):
    with pytest.raises(UserError, match=r"sample_rate_hz: 500 Hz, but .*qft.h5 holds a controller designed and "
                                        r"analysed at 1000 Hz"):
        run_closed_loop(_loop_case(sample_rate_hz=500), inputs={"qft-design": qft_h5})


@pytest.mark.parametrize("section", [{"controller": PI}, {"qft_artefact": "other/qft.h5"}])
def test_a_controller_in_the_section_and_a_qft_input_is_refused(qft_h5, section):
    with pytest.raises(UserError, match="both give the loop's C and F; give one or the other"):
        run_closed_loop(_loop_case(**section), inputs={"qft-design": qft_h5})


def test_the_runs_use_the_optimised_circuit_of_an_optimize_h5(tmp_path):
    from hydrosize.optimize import size_valves
    # The baseline pilot ratio, 3, is outside the range: the optimised circuit differs from it.
    sizing = CaseSpec.model_validate({
        "circuit": {"configuration": 1}, "signal": {"kind": "step", "amplitude_v": 2.0, "start_s": 0.05,
                                                    "duration_s": 0.3},
        "optimize": {"parameters": {"pocv_a.pilot_ratio": [4, 6]}, "max_evals": 4, "workers": 1}})
    sized = size_valves(sizing)
    optimize_h5 = sized.write(tmp_path / "optimize.h5")
    case = sizing.model_copy(update={"closed_loop": _loop_case(controller=PI).closed_loop})
    result = run_closed_loop(case, inputs={"optimize": optimize_h5})
    assert result.spec.circuit == sized.optimised_spec.circuit != sizing.circuit
    assert result.spec.closed_loop == case.closed_loop


def _reversal_runs(retraction_gain):
    """Configuration 2 at 0 kg: +0.03 m/s from 0.2 s, -0.03 m/s from 1.5 s; the PI alone, and
    scheduled with a retraction PI of ``retraction_gain``."""
    from hydrosize.circuits.parameters import initial_state, parameter_vector
    from hydrosize.closedloop.run import run_loop
    from hydrosize.sim.integrate import METHODS

    spec = CaseSpec.model_validate({"circuit": {"configuration": 2}, "load": {"attached_mass_kg": 0}})
    params, y0 = parameter_vector(spec.circuit, spec.load), initial_state(spec.circuit, spec.load, spec.initial)
    t = np.arange(3001) / 1000.0
    reference = np.where(t >= 1.5, -0.03, np.where(t >= 0.2, 0.03, 0.0))

    from hydrosize.specs.transfer_function import ProperTransferFunctionSpec

    def sampled(gain):
        return discretise(ProperTransferFunctionSpec(**{**PI, "gain": gain}).to_zpk(), 1e-3, "tustin").sos

    # Both directions behind the same smooth prefilter, as a QFT design has one: the error does not step.
    prefilter = discretise(ProperTransferFunctionSpec(gain=1.0, poles_rad_s=[4.0, 6.0], form="time_constant")
                           .to_zpk(), 1e-3, "tustin").sos
    common = (y0, params, reference, sampled(300), prefilter, spec.step_s, int(round(1e-3 / spec.step_s)), 10.0,
              spec.circuit.pump.input_dead_band_v, True, METHODS[spec.method], spec.rtol or 0.0)
    single = run_loop(*common)
    scheduled = run_loop(*common, sampled(retraction_gain), prefilter, True)
    return t, single, scheduled


def test_the_direction_scheduled_loop_switches_without_a_command_jump():
    # Issue 18: the retraction controller takes over where the reference turns negative, its
    # output continuing from the last command (it was conditioned on it throughout).
    t, single, scheduled = _reversal_runs(900)
    assert single[0] == scheduled[0] == 0
    active = scheduled[9]
    switch = int(np.argmax(active == 1))
    assert t[switch] == pytest.approx(1.5) and np.all(active[:switch] == 0) and np.all(active[switch:] == 1)
    command_single, command_scheduled = single[7], scheduled[7]
    # The switch's own step is no larger than one sample's change of the unscheduled loop's
    # command there, though the retraction PI's gain is three times the PI's.
    jump_scheduled = abs(command_scheduled[switch] - command_scheduled[switch - 1])
    step_single = np.max(np.abs(np.diff(command_single[switch - 5:switch + 5])))
    assert jump_scheduled <= step_single, (jump_scheduled, step_single)
    # Up to the switch the two runs are one run; after it the retraction controller acts.
    assert np.array_equal(command_single[:switch], command_scheduled[:switch])
    assert not np.allclose(command_single[switch + 5:], command_scheduled[switch + 5:])


def test_a_loop_scheduled_with_the_same_pair_twice_is_the_unscheduled_loop():
    t, single, scheduled = _reversal_runs(300)
    np.testing.assert_allclose(scheduled[7], single[7], rtol=0, atol=1e-9)
    np.testing.assert_allclose(scheduled[3], single[3], rtol=1e-9, atol=1e-12)


def test_a_closed_loop_section_scheduled_by_direction_runs_its_retraction_pair_where_the_step_is_negative(tmp_path):
    section = {"loads_kg": [0], "references_m_s": [0.03, -0.03], "duration_s": 1.0}
    single = run_closed_loop(_case(**section))
    scheduled = run_closed_loop(_case(**section, retraction={"controller": {**PI, "gain": 900}}))
    extension, retraction = (run for run in scheduled.runs)
    # Extending, the retraction controller only tracks the command: the run is the unscheduled one.
    assert np.array_equal(extension.command, single.runs[0].command)
    assert not np.allclose(retraction.command, single.runs[1].command)
    assert scheduled.retraction.controller.gain == pytest.approx(900) and scheduled.retraction.source == "spec"
    assert "scheduled by direction" in scheduled.summary()[0]
    back = ClosedLoopResult.read(scheduled.write(tmp_path / "closed_loop.h5"))
    assert np.array_equal(back.retraction.controller_discrete.sos, scheduled.retraction.controller_discrete.sos)
    with pytest.raises(Exception, match="closed_loop.retraction: give its controller"):
        _case(**section, retraction={"prefilter": {"gain": 1}})
