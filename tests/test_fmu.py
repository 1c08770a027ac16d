"""``export-fmu`` (issue 31): the FMU fmpy validates, and simulates as ``simulate`` does.

fmpy runs each FMU in this process, as an importer would: the FMU's
pythonfmu wrapper calls the installed hydrosize. Every comparison is against
``simulate`` of the same case with the command the FMU was given.
"""
import numpy as np
import pytest
import yaml
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize import load_case
from hydrosize.cli import app
from hydrosize.fmu import FmuExport, export_fmu
from hydrosize.simulation import command_grid, simulate
from hydrosize.specs import CaseSpec
from hydrosize.specs.params import with_values

CASES = ["pocv_high_load", "cbv_high_load"]
CHANNELS = ("x", "v", "p_A", "p_B")
BAR = 1e-6      # issue 31: relative RMS against simulate
runner = CliRunner()


def _relative_rms(got, want):
    return float(np.sqrt(np.mean((got - want) ** 2)) / np.sqrt(np.mean(want ** 2)))


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Each case's FMU, written by the command line as a user would."""
    folder = tmp_path_factory.mktemp("fmu")
    paths = {}
    for name in CASES:
        path = folder / f"{name}.fmu"
        invoked = runner.invoke(app, ["export-fmu", str(CONFIGS / f"{name}.yaml"), "--out", str(path), "--quiet"])
        assert invoked.exit_code == 0, invoked.output
        paths[name] = path
    return paths


def _table(u, step_s, every):
    """fmpy's input table: the command at every ``every``-th step, with its rate up to the next; no F_ext."""
    knots = u[::every]
    rate = np.append(np.diff(knots) / (every * step_s), 0.0)
    signals = np.zeros(knots.size, dtype=[("time", float), ("u", float), ("u_rate", float), ("F_ext", float)])
    signals["time"] = np.arange(knots.size) * every * step_s
    signals["u"], signals["u_rate"] = knots, rate
    return signals


@pytest.mark.parametrize("name", CASES)
def test_fmpy_validates_the_fmu_and_finds_every_variable_with_its_unit(exported, name):
    assert validate_fmu(str(exported[name])) == []
    description = read_model_description(str(exported[name]))
    assert description.coSimulation.canGetAndSetFMUstate
    variables = {v.name: v for v in description.modelVariables}
    assert [v.name for v in description.modelVariables if v.causality == "input"] == ["u", "u_rate", "F_ext"]
    assert variables["u"].unit == "V" and variables["F_ext"].unit == "N"
    assert {"x", "v", "a", "p_A", "p_B", "p_a", "p_b", "Q_pump", "Q_charge", "F_load"} <= set(variables)
    assert variables["p_A"].unit == "Pa" and variables["Q_pump"].unit == "m^3/s"
    spec = load_case(CONFIGS / f"{name}.yaml").spec
    pressure = variables["circuit.charge_pressure_pa"]
    assert pressure.causality == "parameter" and pressure.unit == "Pa"
    assert float(pressure.start) == spec.circuit.charge_pressure_pa
    assert variables["load.law"].type == "String" and variables["load.law"].start == "position_spring"
    # Only the case's own circuit: no counterbalance valves in configuration 1.
    assert any(n.startswith("circuit.cbv_a.") for n in variables) == (spec.circuit.configuration == 2)


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("every", [1, 10], ids=["1ms", "10ms"])
def test_fmpy_cosimulating_the_cases_command_matches_simulate(exported, name, every, tmp_path):
    case = load_case(CONFIGS / f"{name}.yaml")
    spec = case.spec
    assert spec.step_s == 1e-3 and spec.record_every == 1
    u, n_steps = command_grid(spec.signal, spec.step_s)
    signals = _table(u, spec.step_s, every)
    got = simulate_fmu(str(exported[name]), stop_time=n_steps * spec.step_s, output_interval=every * spec.step_s,
                       input=signals, output=list(CHANNELS))
    if every == 1:
        reference = simulate(case)           # the case itself: its command is the table
    else:
        # The command as the importer gave it: linear between its 10 ms samples.
        np.savetxt(tmp_path / "command.csv", np.column_stack([signals["time"], signals["u"]]), delimiter=",",
                   header="t,u", comments="", fmt="%.17g")
        data = spec.model_dump(mode="json")
        data["signal"] = {"kind": "csv", "path": "command.csv"}
        reference = simulate(CaseSpec.model_validate(data), base_dir=tmp_path)
    assert got.size == n_steps // every + 1
    np.testing.assert_allclose(got["time"], reference.t[::every], rtol=0, atol=1e-9)
    for channel in CHANNELS:
        assert _relative_rms(got[channel], getattr(reference, channel)[::every]) < BAR, channel
        if every == 1:   # the command given at every step: the same run, bit for bit
            assert np.array_equal(got[channel], getattr(reference, channel)), channel
    # Not a comparison of two runs at rest: the case moves both ways.
    assert reference.v.max() > 0.02 and reference.v.min() < -0.02


def test_a_parameter_set_through_fmpy_changes_the_result_as_the_same_override_does_in_simulate(exported):
    case = load_case(CONFIGS / "cbv_high_load.yaml")
    u, n_steps = command_grid(case.spec.signal, case.spec.step_s)
    change = {"circuit.cbv_a.screw_turns": 3.0, "circuit.cbv_b.pilot_ratio": 2.5}
    got = simulate_fmu(str(exported["cbv_high_load"]), stop_time=n_steps * 1e-3, output_interval=1e-3,
                       input=_table(u, 1e-3, 1), output=list(CHANNELS), start_values=change)
    changed = simulate(with_values(case.spec, change, whole=True))
    unchanged = simulate(case)
    for channel in CHANNELS:
        assert _relative_rms(got[channel], getattr(changed, channel)) < BAR, channel
    assert _relative_rms(changed.p_A, unchanged.p_A) > 1e-2     # the settings do change the run


def test_the_external_force_with_no_load_law_is_the_constant_load_law(exported):
    # F_ext is a load on the rod like the load law's: 3 kN given through the input, the case's
    # law set to none through its parameter, against the case with law constant at 3 kN.
    case = load_case(CONFIGS / "pocv_high_load.yaml")
    u, n_steps = command_grid(case.spec.signal, case.spec.step_s)
    signals = _table(u, 1e-3, 1)
    signals["F_ext"] = 3000.0
    got = simulate_fmu(str(exported["pocv_high_load"]), stop_time=n_steps * 1e-3, output_interval=1e-3,
                       input=signals, output=[*CHANNELS, "F_load"],
                       start_values={"load.law": "none", "initial.pressures": "charge"})
    constant = simulate(with_values(case.spec, {"load.law": "constant", "load.force_n": 3000.0,
                                                "initial.pressures": "charge"}, whole=True))
    for channel in CHANNELS:
        assert _relative_rms(got[channel], getattr(constant, channel)) < BAR, channel
    np.testing.assert_allclose(got["F_load"], 3000.0)


def _slave(path, name="a"):
    description = read_model_description(str(path))
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(path)), instanceName=name,
                    modelIdentifier=description.coSimulation.modelIdentifier)
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in description.modelVariables}


def test_a_saved_state_restored_gives_the_same_steps_again(exported):
    fmu, refs = _slave(exported["cbv_high_load"])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    outputs = [refs[c] for c in CHANNELS]
    fmu.setReal([refs["u"]], [3.0])
    t = 0.0
    for _ in range(300):
        fmu.doStep(t, 1e-3)
        t += 1e-3
    state = fmu.getFMUstate()

    def onwards():
        history = []
        for k in range(200):
            fmu.setReal([refs["u"]], [3.0 - 0.03 * k])
            fmu.doStep(0.3 + k * 1e-3, 1e-3)
            history.append(fmu.getReal(outputs))
        return np.array(history)

    first = onwards()
    fmu.setFMUstate(state)
    again = onwards()
    assert np.array_equal(first, again) and np.ptp(first[:, 1]) > 0.01
    fmu.freeFMUstate(state)
    fmu.terminate()
    fmu.freeInstance()


def _logged(messages):
    return lambda *args: messages.append(args[-1].decode() if isinstance(args[-1], bytes) else str(args[-1]))


def test_a_communication_step_that_is_no_multiple_of_the_cases_step_ends_the_run_with_its_reason(exported):
    # pythonfmu's wrapper passes messages on with the importer's logging on; the step is
    # discarded and the run ends there (fmi2Discard, terminate), with no step taken.
    messages = []
    got = simulate_fmu(str(exported["pocv_high_load"]), stop_time=0.01, output_interval=1.5e-3, debug_logging=True,
                       logger=_logged(messages))
    assert got["time"][-1] == 0.0
    assert any("not a whole number of the case's 0.001 s steps" in m for m in messages), messages


def test_a_parameter_its_field_refuses_ends_the_run_at_its_first_step_naming_the_field(exported):
    messages = []
    got = simulate_fmu(str(exported["cbv_high_load"]), stop_time=0.01, output_interval=1e-3,
                       start_values={"circuit.cbv_a.screw_turns": -1.0}, debug_logging=True,
                       logger=_logged(messages))
    assert got["time"][-1] == 0.0
    assert any("screw_turns" in m and "greater than or equal to 0" in m for m in messages), messages


def _logging_slave(path, messages):
    """An FMU2Slave of ``path`` whose log goes into ``messages``, and its value references."""
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE, calloc, free)

    description = read_model_description(str(path))
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda *args: messages.append(args[-1].decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(path)), instanceName="logged",
                    modelIdentifier=description.coSimulation.modelIdentifier)
    fmu.instantiate(callbacks=callbacks, loggingOn=True)
    fmu._callbacks_kept = callbacks     # the C side holds pointers to them
    return fmu, {v.name: v.valueReference for v in description.modelVariables}


def test_a_parameter_set_after_initialisation_is_refused_and_the_run_keeps_its_value(exported):
    messages = []
    fmu, refs = _logging_slave(exported["pocv_high_load"], messages)
    spec = load_case(CONFIGS / "pocv_high_load.yaml").spec
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([refs["circuit.pocv_a.pilot_ratio"]], [4.99])
    assert fmu.getReal([refs["circuit.pocv_a.pilot_ratio"]]) == [spec.circuit.pocv_a.pilot_ratio]
    assert any("circuit.pocv_a.pilot_ratio is fixed once initialisation has ended" in m for m in messages), messages
    from hydrosize.fmu import CoSimulation

    unchanged = CoSimulation(spec)
    unchanged.start(0.0)
    for k in range(300):      # the run is the case's, pilot ratio and all
        fmu.setReal([refs["u"]], [-2.0])
        fmu.doStep(k * 1e-3, 1e-3)
        unchanged.advance(k * 1e-3, 1e-3, -2.0)
    assert fmu.getReal([refs["x"], refs["p_A"]]) == [unchanged.outputs()["x"], unchanged.outputs()["p_A"]]
    fmu.terminate()
    fmu.freeInstance()


def test_an_importers_mistakes_are_said_in_the_log_and_never_raised_inside_the_fmu(exported):
    # pythonfmu releases the slave twice after a call raised; so no call may raise.
    from fmpy.fmi1 import FMICallException

    messages = []
    fmu, refs = _logging_slave(exported["cbv_high_load"], messages)
    before = fmu.getFMUstate()                               # saved before initialisation
    assert fmu.getInteger([refs["x"]]) == [0]                # a Real read as an Integer
    assert any("value references" in m and "not of type Integer" in m for m in messages), messages
    fmu.setReal([refs["x"]], [1.0])                          # an output set
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):                    # fmi2Discard, said
        fmu.doStep(0.0, float("inf"))
    assert any("give a finite multiple" in m for m in messages), messages
    fmu.setFMUstate(before)
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 1e-3)
    assert any("no run to step" in m for m in messages), messages
    fmu.freeFMUstate(before)
    fmu.terminate()
    fmu.freeInstance()

def test_one_case_exported_twice_gives_one_model_description(exported, tmp_path):
    again = export_fmu(load_case(CONFIGS / "pocv_high_load.yaml")).write(tmp_path / "again.fmu")
    import zipfile

    with zipfile.ZipFile(again) as a, zipfile.ZipFile(exported["pocv_high_load"]) as b:
        assert a.read("modelDescription.xml") == b.read("modelDescription.xml")
    other = read_model_description(str(exported["cbv_high_load"]))
    assert read_model_description(str(again)).guid != other.guid


def test_the_fmu_reads_back_with_its_check_and_the_case_it_was_built_from(exported):
    back = FmuExport.read(exported["cbv_high_load"])
    assert back.spec.circuit.configuration == 2 and not back.failures()
    assert back.worst_relative_rms < BAR
    assert back.archive == exported["cbv_high_load"].read_bytes()
    assert "circuit.cbv_a.screw_turns" in back.parameters


def test_a_damaged_fmu_is_refused(exported, tmp_path):
    from hydrosize.errors import UserError

    data = bytearray(exported["pocv_high_load"].read_bytes())
    data[len(data) // 3: len(data) // 3 + 64] = bytes(64)
    damaged = tmp_path / "damaged.fmu"
    damaged.write_bytes(bytes(data))
    with pytest.raises(UserError, match="damaged.fmu"):
        FmuExport.read(damaged)
    (tmp_path / "plain.fmu").write_text("not a zip")
    with pytest.raises(UserError, match="not an FMU"):
        FmuExport.read(tmp_path / "plain.fmu")


def test_a_csv_command_is_refused_in_one_line_with_exit_2_and_nothing_written(tmp_path):
    (tmp_path / "command.csv").write_text("t,u\n0,0\n1,1\n")
    spec = tmp_path / "csv.yaml"
    spec.write_text(yaml.safe_dump({"circuit": {"configuration": 1}, "signal": {"kind": "csv",
                                                                                "path": "command.csv"}}))
    out = tmp_path / "out.fmu"
    invoked = runner.invoke(app, ["export-fmu", str(spec), "--out", str(out), "--quiet"])
    assert invoked.exit_code == 2
    lines = invoked.output.strip().splitlines()
    assert len(lines) == 1 and "signal.kind: csv" in lines[0] and "Traceback" not in invoked.output
    assert not out.exists()


def test_an_fmu_is_written_again_over_the_last_one_but_a_foreign_file_is_not_replaced(exported, tmp_path):
    out = tmp_path / "circuit.fmu"
    out.write_bytes(exported["pocv_high_load"].read_bytes())
    again = runner.invoke(app, ["export-fmu", str(CONFIGS / "pocv_high_load.yaml"), "--out", str(out), "--quiet"])
    assert again.exit_code == 0, again.output
    import zipfile

    foreign = tmp_path / "other.fmu"
    with zipfile.ZipFile(foreign, "w") as archive:
        archive.writestr("notes.txt", "someone else's")
    refused = runner.invoke(app, ["export-fmu", str(CONFIGS / "pocv_high_load.yaml"), "--out", str(foreign),
                                  "--quiet"])
    assert refused.exit_code == 2 and "is a file that is no artefact" in refused.output
    assert zipfile.ZipFile(foreign).namelist() == ["notes.txt"]


def test_a_malformed_case_is_refused_with_exit_2(tmp_path):
    spec = tmp_path / "bad.yaml"
    spec.write_text("circuit:\n  configuration: 2\n  cbv_a:\n    screw_turns: -3\n")
    out = tmp_path / "out.fmu"
    invoked = runner.invoke(app, ["export-fmu", str(spec), "--out", str(out), "--quiet"])
    assert invoked.exit_code == 2 and "Traceback" not in invoked.output
    lines = invoked.output.strip().splitlines()
    assert len(lines) == 1 and "screw_turns" in lines[0], invoked.output
    assert not out.exists()


def test_the_library_export_checks_itself_against_simulate_with_dynamic_valves_too():
    case = load_case(CONFIGS / "pocv_low_load.yaml")
    dynamic = with_values(case.spec, {"circuit.pocv_a.dynamics.model": "second_order",
                                      "circuit.pocv_b.dynamics.model": "second_order",
                                      "signal.hold_s": 0.5}, whole=True)
    result = export_fmu(dynamic)
    assert result.worst_relative_rms < BAR and not result.failures()
    assert "circuit.pocv_a.dynamics.natural_frequency_hz" in result.parameters


def test_a_run_that_diverges_says_when_and_in_which_state_as_simulate_does():
    from hydrosize.errors import SimulationDiverged
    from hydrosize.fmu import CoSimulation

    spec = CaseSpec.model_validate({"circuit": {"configuration": 2, "lines": {"volume_a_m3": 1.3e-4,
                                                                               "volume_b_m3": 1.3e-4}},
                                    "solver": {"method": "rk4", "step_s": 1.0e-3}})
    with pytest.raises(SimulationDiverged) as simulated:
        simulate(spec)
    u, n_steps = command_grid(spec.signal, spec.step_s)
    run = CoSimulation(spec)
    run.start(float(u[0]))
    with pytest.raises(SimulationDiverged) as cosimulated:
        for k in range(n_steps):
            run.advance(k * 1e-3, 1e-3, float(u[k]), float((u[k + 1] - u[k]) / 1e-3))
    assert str(cosimulated.value) == str(simulated.value)


def test_a_force_that_changes_between_steps_is_felt_from_the_step_it_changes_at():
    # RKC and TR-BDF2 carry the derivative from a step's end into the next: a new F_ext must
    # not be integrated with the old force's. Against RK4 at a hundredth of the step. RKC's run
    # was 9.4e-3 off with the stale derivative; TR-BDF2's Newton iterations absorb most of it
    # (8.5e-4 against 8.2e-4), so its half guards the bar, it does not tell the two apart.
    from hydrosize.fmu import CoSimulation

    for name in CASES:
        spec = load_case(CONFIGS / f"{name}.yaml").spec
        fine = with_values(spec, {"solver.method": "rk4", "solver.step_s": 1e-5}, whole=True)
        runs = {}
        for label, case in (("case", spec), ("fine", fine)):
            run = CoSimulation(case)
            run.start(1.0)
            velocity = []
            for k in range(600):
                run.advance(k * 1e-3, 1e-3, 1.0, 0.0, 0.0 if k < 200 else 20e3)
                velocity.append(run.outputs()["v"])
            runs[label] = np.array(velocity)
        assert _relative_rms(runs["case"], runs["fine"]) < 2e-3, name
        assert np.ptp(runs["fine"][200:]) > 0.2 * np.abs(runs["fine"][199])     # the force does move it


def test_a_diverged_run_refuses_to_go_on_until_a_saved_state_is_restored():
    from hydrosize.errors import SimulationDiverged
    from hydrosize.fmu import CoSimulation

    spec = CaseSpec.model_validate({"circuit": {"configuration": 2, "lines": {"volume_a_m3": 1.3e-4,
                                                                               "volume_b_m3": 1.3e-4}},
                                    "solver": {"method": "rk4", "step_s": 1.0e-3}})
    u, n_steps = command_grid(spec.signal, spec.step_s)
    run = CoSimulation(spec)
    run.start(float(u[0]))
    saved = run.snapshot()
    k = 0
    with pytest.raises(SimulationDiverged):
        for k in range(n_steps):
            run.advance(k * 1e-3, 1e-3, float(u[k]), 0.0)
    with pytest.raises(ValueError, match="diverged"):
        run.advance(k * 1e-3, 1e-3, float(u[k]), 0.0)
    run.restore(saved)
    run.advance(0.0, 1e-3, float(u[0]), 0.0)
    assert run.time_s == pytest.approx(1e-3)
