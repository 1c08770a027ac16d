"""calibrate: a synthetic rig with hidden parameter values, what the records
cannot see, bad input, a fit that cannot improve, and the stage's round trip.

The synthetic rig: configuration 1, records simulated at 200 Hz with hidden
values of five parameters (pump lag, line volumes tied A = B, pump leakage,
viscous friction, bulk modulus) and sensor noise of 50 um (x), 2 mm/s (v)
and 0.2 bar (p_A, p_B): two 16 s chirps (0 and 245 kg) and a 19 s multistep
at 245 kg.
"""
import numpy as np
import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

from hydrosize.artefacts import same_contents
from hydrosize.calibrate import CalibrationResult, calibrate, with_calibrated_circuit
from hydrosize.calibrate.fit import FitSpace, channel_metrics, statistics
from hydrosize.calibrate.records import write_record_csv
from hydrosize.cli import app
from hydrosize.errors import UserError
from hydrosize.simulation import simulate
from hydrosize.specs import CaseSpec, LoadedCase

runner = CliRunner()

HIDDEN = {"pump": {"time_constant_s": 0.12, "leakage_m3_s_per_pa": 3e-12},
          "lines": {"volume_a_m3": 2.5e-4, "volume_b_m3": 2.5e-4},
          "friction": {"viscous_n_s_per_m": 3000.0}, "fluid": {"bulk_modulus_pa": 0.9e9}}
HIDDEN_VALUES = {"pump.time_constant_s": 0.12, "lines.volume_a_m3": 2.5e-4, "pump.leakage_m3_s_per_pa": 3e-12,
                 "friction.viscous_n_s_per_m": 3000.0, "fluid.bulk_modulus_pa": 0.9e9}
NOISE = {"x": 5e-5, "v": 2e-3, "p_A": 2e4, "p_B": 2e4}
CHIRP = {"kind": "chirp", "amplitude_v": 3.0, "duration_s": 16, "omega_min_rad_s": 1.0, "omega_max_rad_s": 40.0,
         "noise_fraction": 0.0}
RECORDS = [(0.0, CHIRP), (245.0, CHIRP), (245.0, {"kind": "multistep"})]
FIVE = {"pump.time_constant_s": [0.005, 1.0], "lines.volume_a_m3": [2e-5, 2e-3],
        "lines.volume_b_m3": "same_as lines.volume_a_m3", "pump.leakage_m3_s_per_pa": [1e-13, 1e-10],
        "friction.viscous_n_s_per_m": [100, 3e4], "fluid.bulk_modulus_pa": [2e8, 3e9]}


def _write_records(folder, circuit, noise, seed=1, records=RECORDS):
    rng = np.random.default_rng(seed)
    paths = []
    for index, (mass, signal) in enumerate(records):
        spec = CaseSpec.model_validate({"circuit": {"configuration": 1, **circuit}, "load": {"attached_mass_kg": mass},
                                        "signal": signal, "solver": {"output_rate_hz": 200}})
        run = simulate(spec)
        channels = {c: getattr(run, c) + n * rng.standard_normal(run.t.size) for c, n in noise.items()}
        paths.append(str(write_record_csv(folder / f"record{index}.csv", run.t, run.u, channels)))
    return paths


def _case(paths, parameters, channels=NOISE, **fit):
    records = [{"path": p, "load_kg": m, "channels": {c: {"noise": n} for c, n in channels.items()}}
               for p, (m, _) in zip(paths, RECORDS)]
    return CaseSpec.model_validate({"name": "rig", "circuit": {"configuration": 1}, "calibrate": {
        "parameters": parameters, "records": records, "workers": 1, **fit}})


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    return _write_records(tmp_path_factory.mktemp("rig"), HIDDEN, NOISE)


@pytest.fixture(scope="module")
def five(rig):
    return calibrate(_case(rig, FIVE, max_nfev=60, workers=2))


def test_the_synthetic_rig_fit_finds_the_pump_lag_and_leakage_from_the_shipped_defaults(five):
    assert five.improved and five.cost < 0.01 * five.start_cost
    for name in ("pump.time_constant_s", "pump.leakage_m3_s_per_pa"):
        assert abs(five.estimates[name] / HIDDEN_VALUES[name] - 1) < 0.10, name


@pytest.mark.xfail(strict=True, reason="issue 13's acceptance is not met yet: from the shipped defaults the fit "
                   "stops in a valley (viscous friction ~3700 vs 3000 N s/m, s^2 ~25) with intervals too narrow "
                   "to hold the hidden values; docs/calibrate.md, 'What is not built yet'")
def test_the_synthetic_rig_finds_what_it_can_and_says_why_not_for_the_rest(five):
    assert five.improved
    assert five.estimates["lines.volume_b_m3"] == five.estimates["lines.volume_a_m3"]
    for k, name in enumerate(five.names):
        if five.flags[k]:
            assert "correlates" in five.flags[k] or "interval" in five.flags[k] or "bound" in five.flags[k]
            continue
        assert abs(five.estimate[k] / HIDDEN_VALUES[name] - 1) < 0.10, (name, five.estimate[k])
        assert five.interval_low[k] <= HIDDEN_VALUES[name] <= five.interval_high[k], name


def test_a_parameter_the_records_cannot_move_is_flagged(rig):
    # Pressures never reach 15 MPa: the relief valves stay shut in every record.
    case = _case(rig[:1], {"pump.time_constant_s": [0.005, 1.0], "relief.setting_pa": [15e6, 30e6]},
                 channels={"v": 2e-3}, max_nfev=8)
    result = calibrate(case)
    assert result.flagged.get("relief.setting_pa", "").startswith("the records do not move it")
    assert "relief setting" in result.flagged["relief.setting_pa"]
    assert np.isnan(result.interval_low[1]) and np.isinf(result.std[1])


def test_correlated_parameters_are_flagged_in_pairs_with_the_experiment_that_separates_them():
    J = np.column_stack([np.linspace(0, 1, 50), np.linspace(0, 1, 50) * 2.0 + 1e-6 * np.sin(np.arange(50))])
    space = FitSpace(("fluid.bulk_modulus_pa", "lines.volume_a_m3"), np.array([1e8, 1e-5]),
                     np.array([1e10, 1e-2]), np.array([True, True]))
    from hydrosize.calibrate.fit import flags
    z = np.array([0.5, 0.5])
    stats = statistics(J, 0.1 * np.random.default_rng(0).standard_normal(50), z, space)
    reasons = flags(space, z, stats, 1.0, 0.95, has_pressure=False, n_loads=1)
    assert "correlates" in reasons[0] and "lines.volume_a_m3" in reasons[0]
    assert "a pressure channel" in reasons[0]


def test_channel_metrics_see_a_perfect_fit_and_white_residuals():
    y = np.sin(np.linspace(0, 10, 2000))
    noise = 0.01 * np.random.default_rng(3).standard_normal(2000)
    perfect, noisy = channel_metrics(y, y), channel_metrics(y, y + noise)
    assert perfect["nrmse"] == 0 and perfect["tic"] == 0
    assert abs(noisy["lag1"]) < 0.1 and noisy["nrmse"] < 0.01


def _bad_record(folder, rows, header="t,u,v"):
    path = folder / "bad.csv"
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


GOOD_ROWS = [f"{0.01 * i:.2f},1.0,0.0" for i in range(20)]


@pytest.mark.parametrize("rows, header, message", [
    (["nan,1.0,0.0"] + GOOD_ROWS[1:], "t,u,v", "column 't' has NaN .* data row 1"),
    (GOOD_ROWS[:5] + ["0.02,1.0,0.0"] + GOOD_ROWS[6:], "t,u,v", "not strictly increasing .* data row 6"),
    (GOOD_ROWS, "t,u,vel", "missing column.*'v'"),
    (GOOD_ROWS[:3] + ["0.03,12.5,0.0"] + GOOD_ROWS[4:], "t,u,v", "12.5 V at data row 4, beyond"),
], ids=["nan-time", "non-monotonic-time", "misspelt-column", "command-beyond-10V"])
def test_a_bad_record_is_one_clear_message_and_the_command_writes_nothing(tmp_path, rows, header, message):
    path = _bad_record(tmp_path, rows, header)
    spec = {"circuit": {"configuration": 1}, "calibrate": {
        "parameters": {"pump.time_constant_s": [0.01, 1.0]},
        "records": [{"path": path.name, "load_kg": 0, "channels": {"v": {"noise": 1e-3}}}], "workers": 1}}
    with pytest.raises(UserError, match=message):
        calibrate(LoadedCase(CaseSpec.model_validate(spec), tmp_path / "case.yaml"))
    import yaml
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "out" / "calibrate.h5"
    invoked = runner.invoke(app, ["calibrate", str(tmp_path / "case.yaml"), "--out", str(out), "--quiet"])
    assert invoked.exit_code == 2 and "error:" in invoked.output and str(path.name) in invoked.output
    assert not out.parent.exists() or not any(out.parent.iterdir())


@pytest.mark.parametrize("parameters, message", [
    ({"pump.time_constant": [0.01, 1.0]}, "calibrate.parameters.pump.time_constant: not a numeric parameter"),
    ({"pump.time_constant_s": [1.0, 0.01]}, "pump.time_constant_s: lower bound 1 must be below upper bound 0.01"),
    ({"pump.time_constant_s": [0.01, 1.0], "lines.volume_b_m3": "same_as lines.volume_c_m3"},
     "lines.volume_b_m3: tied to 'lines.volume_c_m3', which is not a parameter fitted"),
    ({"pump.time_constant_s": [0.05, 1.0]}, "the circuit's value 0.03 .* outside the bounds"),
    ({"pump.time_constant_s": [0.01, 20.0]}, "leave the physical range"),
    ({"pump.time_constant_s": {"bounds": [-1, 1], "scale": "log"}}, "leave the physical range|log scale"),
], ids=["unknown-path", "reversed-bounds", "tie-to-unknown", "start-outside", "outside-physical", "log-negative"])
def test_a_bad_parameter_is_one_message_naming_the_field(tmp_path, parameters, message):
    import yaml
    spec = {"circuit": {"configuration": 1}, "calibrate": {
        "parameters": parameters, "records": [{"path": "r.csv", "load_kg": 0, "channels": {"v": {"noise": 1e-3}}}]}}
    with pytest.raises(ValueError, match=message):
        CaseSpec.model_validate(spec)
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(spec))
    invoked = runner.invoke(app, ["calibrate", str(tmp_path / "case.yaml"), "--out", str(tmp_path / "c.h5")])
    assert invoked.exit_code == 2 and "calibrate.parameters" in invoked.output
    assert not (tmp_path / "c.h5").exists()


def test_a_channel_needs_noise_or_weight():
    with pytest.raises(ValueError, match="either noise or weight"):
        CaseSpec.model_validate({"circuit": {"configuration": 1}, "calibrate": {
            "parameters": {"pump.time_constant_s": [0.01, 1.0]},
            "records": [{"path": "r.csv", "load_kg": 0, "channels": {"v": {}}}]}})


def test_a_fit_that_cannot_improve_says_so_and_exits_1_with_its_artefact(rig, tmp_path):
    import yaml
    case = _case(rig[:1], {"pump.time_constant_s": [0.005, 1.0]}, channels={"v": 2e-3}, max_nfev=1)
    result = calibrate(case)
    assert not result.improved and not result.incomplete
    assert "did not improve on its start" in result.failures()[0]
    (tmp_path / "case.yaml").write_text(case.to_yaml())
    out = tmp_path / "calibrate.h5"
    invoked = runner.invoke(app, ["calibrate", str(tmp_path / "case.yaml"), "--out", str(out), "--quiet"])
    assert invoked.exit_code == 1 and "did not improve" in invoked.output
    assert out.is_file() and (tmp_path / "calibrated.yaml").is_file()
    with pytest.raises(UserError, match="did not improve on its start"):
        with_calibrated_circuit(case, out)


def test_the_result_reads_back_draws_and_hands_on_its_circuit(five, rig, tmp_path):
    path = five.write(tmp_path / "calibrate.h5")
    back = CalibrationResult.read(path)
    assert type(back) is CalibrationResult
    assert same_contents(path, back.write(tmp_path / "again" / "calibrate.h5")) == []
    assert back.summary() == five.summary()
    for name in back.figure_names():
        assert isinstance(back.plot(name), Figure)
    handed = with_calibrated_circuit(_case(rig, FIVE), path)
    assert handed.spec.circuit.pump.time_constant_s == pytest.approx(five.estimates["pump.time_constant_s"])
    assert handed.spec.circuit.lines.volume_b_m3 == handed.spec.circuit.lines.volume_a_m3
    written = CaseSpec.model_validate(__import__("yaml").safe_load((tmp_path / "calibrated.yaml").read_text()))
    assert written.circuit == handed.spec.circuit


def test_the_library_takes_a_loaded_case_with_relative_record_paths(rig, tmp_path):
    from pathlib import Path
    folder = Path(rig[0]).parent
    spec = _case([Path(rig[0]).name], {"pump.time_constant_s": [0.005, 1.0]}, channels={"v": 2e-3}, max_nfev=3)
    result = calibrate(LoadedCase(spec, folder / "rig.yaml"))
    assert result.records[0].record.source == str(folder / "record0.csv")
    with pytest.raises(UserError, match="record0.csv: measured record not found"):
        calibrate(LoadedCase(spec, tmp_path / "rig.yaml"))


def test_the_pipeline_runs_calibrate_first_and_later_stages_on_the_calibrated_circuit(tmp_path):
    import h5py
    import yaml

    from hydrosize.pipeline import run_pipeline
    from hydrosize.specs import load_case

    # One record of a rig whose pump lags 0.12 s; the case starts from the shipped 0.03 s.
    (path,) = _write_records(tmp_path, {"pump": {"time_constant_s": 0.12}}, {"v": 2e-3},
                             records=[(245.0, {"kind": "multistep"})])
    spec = tmp_path / "rig.yaml"
    spec.write_text(yaml.safe_dump({
        "name": "rig", "circuit": {"configuration": 1}, "output": {"directory": str(tmp_path / "runs")},
        "calibrate": {"parameters": {"pump.time_constant_s": [0.005, 1.0]}, "max_nfev": 20, "workers": 1,
                      "records": [{"path": path, "load_kg": 245, "channels": {"v": {"noise": 2e-3}}}]},
        "identify": {"loads_kg": [0], "amplitudes_v": [2.68], "asymmetric": None, "workers": 1,
                     "chirp": {"duration_s": 20, "omega_min_rad_s": 1.0}}}))
    case = load_case(spec)
    first = run_pipeline(case)
    assert [(o.stage, o.action) for o in first.outcomes] == [("calibrate", "ran"), ("identify", "ran")]
    result = CalibrationResult.read(tmp_path / "runs" / "calibrate.h5")
    calibrated = result.estimates["pump.time_constant_s"]
    # The wiring, not the fit's quality (a single multistep leaves valleys in the pump lag: docs/calibrate.md).
    assert result.improved and calibrated != 0.03
    with h5py.File(tmp_path / "runs" / "identify.h5") as f:
        ran_on = yaml.safe_load(f.attrs["spec_yaml"])["circuit"]["pump"]["time_constant_s"]
    assert ran_on == calibrated
    assert [o.action for o in run_pipeline(case).outcomes] == ["skipped", "skipped"]
