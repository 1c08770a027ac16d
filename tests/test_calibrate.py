"""calibrate: a synthetic rig with hidden parameter values, what the records
cannot see, bad input, a fit that cannot improve, and the stage's round trip.

The synthetic rig: configuration 1, records simulated at 200 Hz with hidden
values of five parameters (pump lag, line volumes tied A = B, pump leakage,
viscous friction, bulk modulus) and sensor noise of 50 um (x), 2 mm/s (v)
and 0.2 bar (p_A, p_B): two 16 s chirps (0 and 245 kg) and a 19 s multistep
at 245 kg. The multistep's retraction at -1.5 V limit-cycles at ~30 Hz for
1.5 s (9.7-11.2 s); the fit finds that window itself (no ``exclude_s``) and
leaves it out. The rig starts at rest at mid-stroke, which its case says
(``initial_position_m: 0``).
"""
import numpy as np
import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize.artefacts import same_contents
from hydrosize.calibrate import CalibrationResult, calibrate_model, with_calibrated_circuit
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
# The synthetic rigs and their fits stand on the first guesses (the hidden values are measured
# against them, and benchmarks/bench_calibrate.py's coverage was measured there).
RIG_PARAMETER_SET = "first_guess_2025"
NOISE = {"x": 5e-5, "v": 2e-3, "p_A": 2e4, "p_B": 2e4}
CHIRP = {"kind": "chirp", "amplitude_v": 3.0, "duration_s": 16, "omega_min_rad_s": 1.0, "omega_max_rad_s": 40.0,
         "noise_fraction": 0.0}
RECORDS = [(0.0, CHIRP), (245.0, CHIRP), (245.0, {"kind": "multistep"})]
# Where the multistep's retraction limit-cycles at the hidden values, per configuration and record, as an
# engineer reads it off the records figure (the fit finds it itself: no case below names it).
LIMIT_CYCLE_S = {1: {2: [[9.6, 11.4]]}, 2: {2: [[7.2, 9.0]]}}
FIVE = {"pump.time_constant_s": [0.005, 1.0], "lines.volume_a_m3": [2e-5, 2e-3],
        "lines.volume_b_m3": "same_as lines.volume_a_m3", "pump.leakage_m3_s_per_pa": [1e-13, 1e-10],
        "friction.viscous_n_s_per_m": [100, 3e4], "fluid.bulk_modulus_pa": [2e8, 3e9]}


def _write_records(folder, circuit, noise, seed=1, records=RECORDS, configuration=1, load=None):
    rng = np.random.default_rng(seed)
    paths = []
    for index, (mass, signal) in enumerate(records):
        spec = CaseSpec.model_validate({"parameter_set": RIG_PARAMETER_SET,
                                        "circuit": {"configuration": configuration, **circuit},
                                        "load": {**(load or {}), "attached_mass_kg": mass},
                                        "signal": signal, "solver": {"output_rate_hz": 200}})
        run = simulate(spec)
        channels = {c: getattr(run, c) + n * rng.standard_normal(run.t.size) for c, n in noise.items()}
        paths.append(str(write_record_csv(folder / f"c{configuration}record{index}.csv", run.t, run.u, channels)))
    return paths


def _case(paths, parameters, channels=NOISE, configuration=1, exclude=None, **fit):
    windows = exclude or {}
    records = [{"path": p, "load_kg": m, "initial_position_m": 0.0, "exclude_s": windows.get(index, []),
                "channels": {c: {"noise": n} for c, n in channels.items()}}
               for index, (p, (m, _)) in enumerate(zip(paths, RECORDS))]
    return CaseSpec.model_validate({"name": "rig", "parameter_set": RIG_PARAMETER_SET,
                                    "circuit": {"configuration": configuration}, "calibrate": {
        "parameters": parameters, "records": records, "workers": 1, **fit}})


# Noise seeds of the two rigs. A 95 % interval misses one time in twenty, so three unflagged
# parameters are all inside theirs in ~86 % of seeds: these are seeds where they are (seed 1 of
# configuration 1 has the friction 0.2 % off, just outside). The coverage over seeds is measured
# by benchmarks/bench_calibrate.py (docs/benchmarks.md).
RIG_SEED = {1: 2, 2: 2}


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    return _write_records(tmp_path_factory.mktemp("rig"), HIDDEN, NOISE, seed=RIG_SEED[1])


@pytest.fixture(scope="module")
def rig2(tmp_path_factory):
    return _write_records(tmp_path_factory.mktemp("rig2"), HIDDEN, NOISE, seed=RIG_SEED[2], configuration=2)


@pytest.fixture(scope="module")
def five2(rig2):
    return calibrate_model(_case(rig2, FIVE, configuration=2, **FIT))


# The fit of the acceptance: the section's defaults (a global pass of 64 Sobol points, then local fits
# from the first guesses and the best two), no window named.
FIT = {"workers": 2}


@pytest.fixture(scope="module")
def five(rig):
    return calibrate_model(_case(rig, FIVE, **FIT))


@pytest.mark.long
def test_the_synthetic_rig_fit_finds_the_pump_lag_and_leakage_from_the_shipped_defaults(five):
    assert five.improved and five.cost < 0.01 * five.start_cost
    for name in ("pump.time_constant_s", "pump.leakage_m3_s_per_pa"):
        assert abs(five.estimates[name] / HIDDEN_VALUES[name] - 1) < 0.10, name


@pytest.mark.long
def test_the_synthetic_rig_finds_what_it_can_and_says_why_not_for_the_rest(five):
    # Issue 13's acceptance on configuration 1: within 10 % and inside its own 95 % interval, or flagged
    # with a reason; the residual variance near 1 (the noise levels are the records' own).
    assert five.improved and 0.8 < five.s2 < 1.3
    assert five.estimates["lines.volume_b_m3"] == five.estimates["lines.volume_a_m3"]
    unflagged = [name for name in five.names if not five.flagged.get(name)]
    assert {"pump.time_constant_s", "pump.leakage_m3_s_per_pa", "friction.viscous_n_s_per_m"} <= set(unflagged)
    for k, name in enumerate(five.names):
        if five.flags[k]:
            assert "correlates" in five.flags[k] or "interval" in five.flags[k] or "bound" in five.flags[k]
            continue
        assert abs(five.estimate[k] / HIDDEN_VALUES[name] - 1) < 0.10, (name, five.estimate[k])
        assert five.interval_low[k] <= HIDDEN_VALUES[name] <= five.interval_high[k], name
    # The line volume and the bulk modulus set the oil's stiffness together: flagged as a pair.
    assert "fluid.bulk_modulus_pa" in five.flagged.get("lines.volume_a_m3", "fluid.bulk_modulus_pa")
    _found_the_cycle(five, 1)


def _found_the_cycle(fit, configuration):
    """The multistep's limit cycle found and left out, where an engineer would name it; nothing else."""
    (named,) = LIMIT_CYCLE_S[configuration][2]
    windows = [fit.records[i].record.windows_s for i in range(3)]
    assert windows[0] == windows[1] == [] and len(windows[2]) == 1, windows
    assert abs(windows[2][0][0] - named[0]) < 0.3 and abs(windows[2][0][1] - named[1]) < 0.3, windows
    assert fit.records[2].record.exclude_s == []


@pytest.mark.long
def test_the_counterbalance_rig_finds_all_five(five2):
    # Configuration 2's chirps limit-cycle briefly in every lobe, which separates the line volume
    # from the bulk modulus: nothing is flagged and all five are within 10 % and inside their intervals.
    assert five2.improved and 0.8 < five2.s2 < 1.3 and not five2.flagged and five2.model_adequate
    for k, name in enumerate(five2.names):
        assert abs(five2.estimate[k] / HIDDEN_VALUES[name] - 1) < 0.10, (name, five2.estimate[k])
        assert five2.interval_low[k] <= HIDDEN_VALUES[name] <= five2.interval_high[k], name
    _found_the_cycle(five2, 2)


def test_a_parameter_the_records_cannot_move_is_flagged(rig):
    # Pressures never reach 15 MPa: the relief valves stay shut in every record.
    case = _case(rig[:1], {"pump.time_constant_s": [0.005, 1.0], "relief.setting_pa": [15e6, 30e6]},
                 channels={"v": 2e-3}, max_nfev=8)
    result = calibrate_model(case)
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
    (["nan,1.0,0.0"] + GOOD_ROWS[1:], "t,u,v", "column 't' has a NaN or missing value at data row 1"),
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
        calibrate_model(LoadedCase(CaseSpec.model_validate(spec), tmp_path / "case.yaml"))
    import yaml
    (tmp_path / "case.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "out" / "calibrate.h5"
    invoked = runner.invoke(app, ["calibrate", str(tmp_path / "case.yaml"), "--out", str(out), "--quiet"])
    assert invoked.exit_code == 2 and "error:" in invoked.output and str(path.name) in invoked.output
    assert not out.parent.exists() or not any(out.parent.iterdir())


@pytest.mark.parametrize("parameters, message", [
    ({"pump.time_constant": [0.01, 1.0]}, "calibrate.parameters.pump.time_constant: not a number field of this case"),
    ({"pump.time_constant_s": [1.0, 0.01]}, "pump.time_constant_s: lower bound 1 must be below upper bound 0.01"),
    ({"pump.time_constant_s": [0.01, 1.0], "lines.volume_b_m3": "same_as lines.volume_c_m3"},
     "lines.volume_b_m3: tied to 'lines.volume_c_m3', which is not a parameter fitted"),
    ({"pump.time_constant_s": [0.4, 1.0]}, "the case's value 0.3 .* outside the bounds"),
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
    case = _case(rig[:1], {"pump.time_constant_s": [0.005, 1.0]}, channels={"v": 2e-3}, max_nfev=1, starts=1)
    result = calibrate_model(case)
    assert not result.improved and not result.incomplete
    assert "did not improve on its start" in result.failures()[0]
    (tmp_path / "case.yaml").write_text(case.to_yaml())
    out = tmp_path / "calibrate.h5"
    invoked = runner.invoke(app, ["calibrate", str(tmp_path / "case.yaml"), "--out", str(out), "--quiet"])
    assert invoked.exit_code == 1 and "did not improve" in invoked.output
    assert out.is_file() and (tmp_path / "calibrated.yaml").is_file()
    for given in (out, result):   # the artefact, or the fit in memory (a chain's)
        with pytest.raises(UserError, match="did not improve on its start"):
            with_calibrated_circuit(case, given)


@pytest.mark.long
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
    result = calibrate_model(LoadedCase(spec, folder / "rig.yaml"))
    assert result.records[0].record.source == str(folder / "c1record0.csv")
    with pytest.raises(UserError, match="c1record0.csv: measured record not found"):
        calibrate_model(LoadedCase(spec, tmp_path / "rig.yaml"))


def test_the_pipeline_runs_calibrate_first_and_later_stages_on_the_calibrated_circuit(tmp_path):
    import h5py
    import yaml

    from hydrosize.pipeline import run_pipeline
    from hydrosize.specs import load_case

    # One record of a rig whose pump lags 0.12 s; the case starts from the shipped 0.03 s, on the rig's
    # parameter set, with the multistep's retracting limit cycle (9.7-12.1 s) left out as an engineer
    # would: a cycle's phase is no model error the verdict should take it for.
    (path,) = _write_records(tmp_path, {"pump": {"time_constant_s": 0.12}}, {"v": 2e-3},
                             records=[(245.0, {"kind": "multistep"})])
    spec = tmp_path / "rig.yaml"
    spec.write_text(yaml.safe_dump({
        "name": "rig", "parameter_set": RIG_PARAMETER_SET, "circuit": {"configuration": 1},
        "output": {"directory": str(tmp_path / "runs")},
        "calibrate": {"parameters": {"pump.time_constant_s": [0.005, 1.0]}, "max_nfev": 20, "workers": 1,
                      "records": [{"path": path, "load_kg": 245, "channels": {"v": {"noise": 2e-3}},
                                   "exclude_s": [[9.6, 12.2]]}]},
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


def _record(t, u=None, x=None, exclude=()):
    from hydrosize.calibrate.records import Record
    u = np.zeros_like(t) if u is None else u
    return Record(name="r", source="r.csv", load_kg=0.0, initial_position_m=0.0, t_s=t, u_v=u,
                  measured={"x": np.zeros_like(t) if x is None else x}, scales={"x": 1.0},
                  exclude_s=list(exclude))


def test_the_band_limit_keeps_white_noise_white_with_unit_variance():
    from hydrosize.calibrate.model import band_limit
    t = np.arange(40_000) / 200.0
    band = band_limit(_record(t), 5.0)
    noise = np.random.default_rng(7).standard_normal(t.size)
    compared = band(noise)
    assert compared.var() == pytest.approx(1.0, rel=0.1)
    lag1 = np.corrcoef(compared[1:], compared[:-1])[0, 1]
    assert abs(lag1) < 0.1
    # A 2 Hz wave passes, a 30 Hz limit cycle does not.
    assert np.ptp(band(np.sin(2 * np.pi * 2 * t))) * band.noise_gain > 1.9
    assert np.ptp(band(np.sin(2 * np.pi * 30 * t))[50:-50]) * band.noise_gain < 1e-3


def test_an_excluded_window_drops_its_samples_and_starts_a_new_x_segment():
    from hydrosize.calibrate.model import band_limit
    t = np.arange(2000) / 200.0
    band = band_limit(_record(t, exclude=[(4.0, 5.0)]), None)
    kept = t[band.keep]
    assert not np.any((kept >= 4.0) & (kept <= 5.0)) and kept.size == t.size - 201
    assert set(band.segment[kept < 4.0]) == {0} and set(band.segment[kept > 5.0]) == {1}
    widened = band_limit(_record(t, exclude=[(4.0, 5.0)]), 5.0)
    assert not np.any((t[widened.keep] > 3.6) & (t[widened.keep] < 5.4))


@pytest.mark.parametrize("t, bandwidth, message", [
    (np.r_[np.arange(100) * 0.005, 0.6 + np.arange(100) * 0.005], 5.0, "sampling interval .* data row 101"),
    (np.arange(200) * 0.005, 100.0, "at or above the record's Nyquist frequency 100 Hz"),
])
def test_a_record_the_band_limit_cannot_take_is_one_message(t, bandwidth, message):
    from hydrosize.calibrate.model import band_limit
    with pytest.raises(UserError, match=message):
        band_limit(_record(t), bandwidth)


def test_a_window_must_run_forwards():
    with pytest.raises(ValueError, match=r"exclude_s: window \[5, 4\]"):
        CaseSpec.model_validate({"circuit": {"configuration": 1}, "calibrate": {
            "parameters": {"pump.time_constant_s": [0.01, 1.0]},
            "records": [{"path": "r.csv", "load_kg": 0, "exclude_s": [[5, 4]], "channels": {"v": {"noise": 1e-3}}}]}})


def test_a_held_command_is_no_rest_and_a_low_bandwidth_is_cheap():
    import time

    from hydrosize.calibrate.model import band_limit
    from hydrosize.calibrate.records import rest_position
    t = np.arange(400) / 200.0
    # A step already applied at the first sample: the piston moves, so the start is the first sample.
    assert rest_position(t, np.full(t.size, 2.0), 0.05 * t + 0.01) == pytest.approx(0.01)
    started = time.perf_counter()
    band = band_limit(_record(np.arange(20_000) / 1000.0), 0.05)  # 20 s at 1 kHz, a 0.05 Hz band
    assert time.perf_counter() - started < 5.0 and band.keep.size >= 1
    with pytest.raises(UserError, match="too short for calibrate.bandwidth_hz"):
        band_limit(_record(np.arange(80) / 1000.0), 5.0)


def _one_parameter_case(paths, configuration, arm_mass_kg=None, **parameters):
    # The hidden circuit but its pump lag, which is fitted (with any more ``parameters``); the arm's
    # weight as the records had it (the rig's parameter set: none) unless given.
    circuit = {section: dict(values) for section, values in HIDDEN.items()}
    circuit["pump"].pop("time_constant_s")
    records = [{"path": p, "load_kg": m, "initial_position_m": 0.0,
                "channels": {c: {"noise": n} for c, n in NOISE.items()}}
               for p, (m, _) in zip(paths, RECORDS)]
    load = {} if arm_mass_kg is None else {"arm_mass_kg": arm_mass_kg}
    return CaseSpec.model_validate({"name": "rig", "parameter_set": RIG_PARAMETER_SET,
                                    "circuit": {"configuration": configuration, **circuit}, "load": load,
                                    "calibrate": {"parameters": {"pump.time_constant_s": [0.005, 1.0], **parameters},
                                                  "records": records, "workers": 1, "max_nfev": 10,
                                                  # One or two parameters: the case's values and the
                                                  # global pass's best point are enough.
                                                  "starts": 2}})


@pytest.mark.parametrize("configuration", [1, 2])
def test_a_fit_on_the_wrong_model_says_so_names_the_records_exits_1_and_hands_nothing_on(tmp_path, configuration):
    paths = _write_records(tmp_path, HIDDEN, NOISE, seed=2, configuration=configuration)
    right = calibrate_model(_one_parameter_case(paths, configuration))
    assert right.model_adequate and right.failures() == [], right.summary()
    assert right.estimate[0] == pytest.approx(0.12, rel=0.01)
    assert right.verdict.s2 < 1.5 and not right.verdict.structured
    # The records were made without the arm's weight in the load; the model counts 80 kg of it.
    wrong_case = _one_parameter_case(paths, configuration, arm_mass_kg=80.0)
    (tmp_path / "case.yaml").write_text(wrong_case.to_yaml())
    out = tmp_path / "calibrate.h5"
    invoked = runner.invoke(app, ["calibrate", str(tmp_path / "case.yaml"), "--out", str(out), "--quiet"])
    assert invoked.exit_code == 1, invoked.output
    assert "the model does not fit the records" in invoked.output
    assert f"c{configuration}record1 x (lag-1" in invoked.output      # the records and channels named
    wrong = CalibrationResult.read(out)
    assert not wrong.model_adequate and wrong.verdict.s2 > 100
    import h5py
    with h5py.File(out) as f:
        assert not f.attrs["model_adequate"]
    for given in (out, wrong):
        with pytest.raises(UserError, match="the model does not fit its records"):
            with_calibrated_circuit(wrong_case, given)
    assert "MODEL DOES NOT FIT" in (tmp_path / "calibrated.yaml").read_text().splitlines()[0]


@pytest.mark.parametrize("configuration", [1, 2])
def test_the_value_the_model_got_wrong_is_fitted_through_its_path_and_the_fit_then_passes(tmp_path, configuration):
    # Records of a rig whose arm weighs 40 kg; a model that counts 80 does not fit them.
    paths = _write_records(tmp_path, HIDDEN, NOISE, seed=2, configuration=configuration, load={"arm_mass_kg": 40.0})
    fixed = calibrate_model(_one_parameter_case(paths, configuration, arm_mass_kg=80.0))
    assert not fixed.model_adequate
    free_arm = {"load.arm_mass_kg": {"bounds": [0.0, 200.0], "scale": "linear"}}
    case = _one_parameter_case(paths, configuration, arm_mass_kg=80.0, **free_arm)
    freed = calibrate_model(case)
    assert freed.model_adequate and freed.failures() == [], freed.summary()
    assert freed.estimates["load.arm_mass_kg"] == pytest.approx(40.0, rel=0.1)
    assert freed.estimates["pump.time_constant_s"] == pytest.approx(0.12, rel=0.1)
    low, high = freed.interval_low[1], freed.interval_high[1]
    assert low < 40.0 < high
    handed = with_calibrated_circuit(_one_parameter_case(paths, configuration, arm_mass_kg=80.0), freed)
    assert handed.spec.load.arm_mass_kg == pytest.approx(freed.estimates["load.arm_mass_kg"])


@pytest.mark.long
@pytest.mark.parametrize("configuration", [1, 2])
def test_the_shipped_example_finds_its_rigs_values_and_passes_its_verdict(tmp_path, configuration):
    # `make calibrate-demo`: the demo's records, the shipped case as it is but for where the records are.
    import yaml

    from hydrosize.calibrate import demo
    from hydrosize.specs import load_case
    from hydrosize.specs.params import value_at

    demo.write_demo_records(tmp_path / "runs" / "calibrate_demo", configuration)
    (tmp_path / "configs").mkdir()
    shipped = (CONFIGS / f"calibrate_rig{configuration}.yaml").read_text()
    (tmp_path / "configs" / "rig.yaml").write_text(shipped)
    case = load_case(tmp_path / "configs" / "rig.yaml")         # ../runs/calibrate_demo/... from there
    result = calibrate_model(case, workers=2)
    assert result.model_adequate and result.failures() == [], result.summary()
    for path, hidden in demo.HIDDEN.items():
        assert result.estimates[path.removeprefix("circuit.")] == pytest.approx(hidden, rel=0.1), path
        assert value_at(result.calibrated_spec, path) == pytest.approx(hidden, rel=0.1)
    assert yaml.safe_load(shipped)["calibrate"]["records"][0]["path"].startswith("../runs/calibrate_demo/")


@pytest.mark.parametrize("configuration", [1, 2])
def test_the_limit_cycle_of_each_rig_is_found_where_an_engineer_would_name_it(rig, rig2, configuration):
    from hydrosize.calibrate.cycles import find_record_cycles
    from hydrosize.calibrate.records import read_records

    case = _case(rig if configuration == 1 else rig2, {"pump.time_constant_s": [0.005, 1.0]},
                 configuration=configuration)
    records = read_records(case.calibrate)
    floors = find_record_cycles(records, case.calibrate.bandwidth_hz)
    (named,) = LIMIT_CYCLE_S[configuration][2]
    assert [r.cycles_s for r in records[:2]] == [[], []]      # the chirps' valve chatter is no cycle
    (found,) = records[2].cycles_s
    assert abs(found[0] - named[0]) < 0.3 and abs(found[1] - named[1]) < 0.3, found
    # The floors are the sensors' noise in the band (white noise above 20 Hz of a 200 Hz record keeps
    # sqrt(0.6) of its standard deviation), within the spread of a median.
    for channel, sigma in NOISE.items():
        assert floors[2][channel] == pytest.approx(sigma * np.sqrt(0.6), rel=0.2), channel


def test_the_shipped_example_without_its_records_says_how_to_make_them(tmp_path):
    (tmp_path / "configs").mkdir()
    spec = tmp_path / "configs" / "rig.yaml"
    spec.write_text((CONFIGS / "calibrate_rig1.yaml").read_text())
    invoked = runner.invoke(app, ["calibrate", str(spec), "--quiet"])
    assert invoked.exit_code == 2 and "Traceback" not in invoked.output
    assert "rig1_chirp_0kg.csv: measured record not found" in invoked.output
    assert "make calibrate-demo" in invoked.output
    assert not (tmp_path / "runs").exists()
