"""The parameter space: one path getter, one setter, one Parameter record, and
every stage that moves spec values (optimize, calibrate, sweep --over,
parameter sets) taking ``load.arm_mass_kg`` and a valve parameter through them."""
import ast
import csv
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from pydantic import ValidationError
from typer.testing import CliRunner

import hydrosize
from hydrosize.calibrate import calibrate_model, with_calibrated_circuit
from hydrosize.calibrate.records import write_record_csv
from hydrosize.cli import app
from hydrosize.optimize import ValveSizingProblem, with_optimised_circuit
from hydrosize.simulation import simulate
from hydrosize.specs import CaseSpec, LoadedCase, load_case
from hydrosize.specs.parameter_sets import PARAMETER_SETS, SetValue
from hydrosize.specs.params import (PathError, full_path, parameter, set_value, unit_of, value_at,
                                    with_values)

runner = CliRunner()
PACKAGE = Path(hydrosize.__file__).parent


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


@pytest.fixture(scope="module")
def cbv():
    return CaseSpec.model_validate({"circuit": {"configuration": 2}, "load": {"arm_mass_kg": 40}})


def test_the_getter_reads_a_spec_and_its_raw_mapping_alike(cbv):
    assert value_at(cbv, "load.arm_mass_kg") == 40.0
    assert value_at(cbv, "circuit.cbv_a.screw_turns") == cbv.circuit.cbv_a.screw_turns
    assert value_at(cbv.model_dump(), "circuit.cbv_a.screw_turns") == cbv.circuit.cbv_a.screw_turns
    assert value_at(cbv, "circuit.pump") is cbv.circuit.pump


def test_a_missing_name_is_one_path_error_naming_what_is_there():
    pocv = CaseSpec.model_validate({"circuit": {"configuration": 1}})
    with pytest.raises(PathError, match=r"circuit.cbv_a.screw_turns: no field 'cbv_a' in circuit; fields there: .*pocv_a"):
        value_at(pocv, "circuit.cbv_a.screw_turns")
    with pytest.raises(PathError, match="optimize.max_evals: the spec gives no optimize section"):
        value_at(pocv, "optimize.max_evals")
    with pytest.raises(PathError, match="not a dotted path"):
        value_at(pocv, "load..arm_mass_kg")
    with pytest.raises(PathError, match="not a section"):
        value_at(pocv, "load.arm_mass_kg.more")


def test_the_setter_makes_absent_sections_fills_only_absent_values_and_refuses_a_value_as_a_section():
    data = {"load": {"arm_mass_kg": 10.0}}
    set_value(data, "circuit.cbv_a.screw_turns", 3.0)
    set_value(data, "load.arm_mass_kg", 99.0, if_absent=True)
    set_value(data, "load.attached_mass_kg", 41.0, if_absent=True)
    assert data == {"load": {"arm_mass_kg": 10.0, "attached_mass_kg": 41.0}, "circuit": {"cbv_a": {"screw_turns": 3.0}}}
    with pytest.raises(PathError, match="load.arm_mass_kg is 10.0, not a section"):
        set_value(data, "load.arm_mass_kg.x", 1.0)


def test_with_values_sets_checks_and_validates_without_touching_the_spec(cbv):
    moved = with_values(cbv, {"load.arm_mass_kg": 60.0, "circuit.cbv_a.screw_turns": 3.0})
    assert (moved.load.arm_mass_kg, moved.circuit.cbv_a.screw_turns) == (60.0, 3.0)
    assert moved.model_copy(update={"load": cbv.load, "circuit": cbv.circuit}) == cbv and cbv.load.arm_mass_kg == 40
    assert with_values(cbv, {"load.arm_mass_kg": 60.0}, whole=True) == with_values(cbv, {"load.arm_mass_kg": 60.0})
    with pytest.raises(PathError, match="no field 'arm_mass'"):
        with_values(cbv, {"load.arm_mass": 1.0})
    with pytest.raises(ValidationError, match="arm_mass_kg"):
        with_values(cbv, {"load.arm_mass_kg": -1.0})


def test_a_parameter_carries_its_path_unit_box_and_scale(cbv):
    arm = parameter(cbv, "load.arm_mass_kg", [0, 200], where="p")
    assert (arm.path, arm.unit, arm.scale, arm.log) == ("load.arm_mass_kg", "kg", "linear", False)
    screw = parameter(cbv, "cbv_a.screw_turns", [1, 4], where="p")
    assert (screw.path, screw.unit, screw.scale, screw.lower, screw.upper) == (
        "circuit.cbv_a.screw_turns", "turns", "log", 1.0, 4.0)
    assert full_path("pump.time_constant_s", cbv) == "circuit.pump.time_constant_s"
    assert unit_of("circuit.pump.leakage_m3_s_per_pa") == "m^3/(s Pa)" and unit_of("circuit.pocv_a.pilot_ratio") == "-"


@pytest.mark.parametrize("name, bounds, message", [
    ("circuit.configuration", [1, 2], "chooses the circuit"),
    ("load.attached_mass_kg", [0, 300], "the loads are the experiment's"),
    ("signal.amplitude_v", [1, 3], "signal is not the rig's physics .*hydrosize sweep --over signal.amplitude_v"),
    ("load.law", [0, 1], "not a number field of this case's load"),
    ("load.arm_mass_kg", [-5, 100], r"leave the physical range \[0, 100000\]"),
])
def test_a_search_refuses_what_is_not_the_rigs_unknown_and_says_why(cbv, name, bounds, message):
    with pytest.raises(ValueError, match=f"p: .*{message}"):
        parameter(cbv, name, bounds, where="p")


def _calls_on_a_dot(tree):
    """Calls ``x.split('.')``, ``x.rsplit('.')`` and ``x.partition('.')``: a dotted path taken apart by hand."""
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("split", "rsplit", "partition", "rpartition") and node.args
                and isinstance(node.args[0], ast.Constant) and node.args[0].value == "."):
            yield node.lineno


def test_one_getter_and_one_setter_walk_dotted_paths_in_the_package():
    walkers = {f"{path.relative_to(PACKAGE)}:{line}" for path in PACKAGE.rglob("*.py")
               for line in _calls_on_a_dot(ast.parse(path.read_text()))}
    assert {w.partition(":")[0] for w in walkers} == {"specs/params.py"}, walkers
    assert len(walkers) == 1  # parts_of, which the getter and the setter share


OPTIMIZE = """
name: arm
circuit: {configuration: 2}
load: {attached_mass_kg: 245}
signal: {kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 0.6}
optimize:
  parameters: {load.arm_mass_kg: [0, 160], cbv_a.screw_turns: [1, 4]}
  max_evals: 6
  workers: 1
"""


def test_optimize_moves_the_arm_mass_and_a_valve_parameter_and_hands_both_on(tmp_path):
    spec_path = tmp_path / "arm.yaml"
    spec_path.write_text(OPTIMIZE)
    problem = ValveSizingProblem(load_case(spec_path).spec)
    assert problem.paths == ("load.arm_mass_kg", "circuit.cbv_a.screw_turns")
    assert np.allclose(problem.baseline(), [80.0, 2.0])
    at = problem.spec_at([20.0, 3.0])
    assert (at.load.arm_mass_kg, at.circuit.cbv_a.screw_turns) == (20.0, 3.0)
    assert problem([20.0, 2.0]) != problem([140.0, 2.0])  # the arm's weight is in the position load
    out = tmp_path / "run" / "optimize.h5"
    code, text = invoke("optimize", spec_path, "--out", out, "--quiet")
    assert code == 0, text
    with h5py.File(out) as f:
        best = f["parameters/optimised"][()]
    optimised = yaml.safe_load((out.parent / "optimised.yaml").read_text())
    assert (optimised["load"]["arm_mass_kg"], optimised["circuit"]["cbv_a"]["screw_turns"]) == pytest.approx(tuple(best))
    handed = with_optimised_circuit(load_case(spec_path), out).spec
    assert (handed.load.arm_mass_kg, handed.circuit.cbv_a.screw_turns) == pytest.approx(tuple(best))


NOISE = {"x": 5e-5, "v": 2e-3, "p_A": 2e4, "p_B": 2e4}
CHIRP = {"kind": "chirp", "amplitude_v": 3.0, "duration_s": 8, "omega_min_rad_s": 1.0, "omega_max_rad_s": 40.0,
         "noise_fraction": 0.0}


def test_calibrate_finds_a_hidden_arm_mass_and_cbv_screw_setting_and_hands_both_on(tmp_path):
    hidden = CaseSpec.model_validate({"parameter_set": "first_guess_2025",
                                      "circuit": {"configuration": 2, "cbv_a": {"screw_turns": 2.6}},
                                      "load": {"attached_mass_kg": 122, "arm_mass_kg": 60}, "signal": CHIRP,
                                      "solver": {"output_rate_hz": 200}})
    run = simulate(hidden)
    rng = np.random.default_rng(3)
    record = write_record_csv(tmp_path / "r.csv", run.t, run.u,
                              {c: getattr(run, c) + n * rng.standard_normal(run.t.size) for c, n in NOISE.items()})
    case = LoadedCase(CaseSpec.model_validate({
        "name": "rig", "parameter_set": "first_guess_2025", "circuit": {"configuration": 2},
        "calibrate": {"parameters": {"load.arm_mass_kg": [0, 200], "cbv_a.screw_turns": [1, 4]},
                      "records": [{"path": str(record), "load_kg": 122, "initial_position_m": 0.0,
                                   "channels": {c: {"noise": n} for c, n in NOISE.items()}}],
                      "workers": 1, "starts": 1, "max_nfev": 40}}), tmp_path / "case.yaml")
    fit = calibrate_model(case)
    assert fit.improved
    found = dict(zip(fit.names, fit.estimate))
    assert found["load.arm_mass_kg"] == pytest.approx(60.0, rel=0.03)  # from the first guess's 0 kg
    assert found["cbv_a.screw_turns"] == pytest.approx(2.6, rel=0.003)
    path = fit.write(tmp_path / "calibrate.h5")
    handed = with_calibrated_circuit(case, path).spec
    assert handed.load.arm_mass_kg == pytest.approx(found["load.arm_mass_kg"])
    assert handed.circuit.cbv_a.screw_turns == pytest.approx(found["cbv_a.screw_turns"])
    assert handed.load.attached_mass_kg == case.spec.load.attached_mass_kg  # the records' loads stay theirs


SWEEP = """
name: base
circuit: {configuration: 2}
load: {attached_mass_kg: 245}
signal: {kind: step, amplitude_v: -2.0, start_s: 0.05, duration_s: 0.5}
solver: {output_rate_hz: 100, method: rk4}
metrics: {jerk_cutoff_hz: 20}
"""


def test_sweep_over_the_arm_mass_and_a_cbv_screw_setting(tmp_path):
    spec_path = tmp_path / "base.yaml"
    spec_path.write_text(SWEEP)
    code, text = invoke("sweep", spec_path, "--over", "load.arm_mass_kg=0,160",
                        "--over", "circuit.cbv_b.screw_turns=1.5,3", "--out", tmp_path / "sweep", "--quiet")
    assert code == 0, text
    with open(tmp_path / "sweep" / "summary.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [(float(r["load.arm_mass_kg"]), float(r["circuit.cbv_b.screw_turns"])) for r in rows] == [
        (0, 1.5), (0, 3), (160, 1.5), (160, 3)]
    assert all(r["status"] == "ok" for r in rows) and len({r["rms_jerk_m_s3"] for r in rows}) == 4
    with h5py.File(tmp_path / "sweep" / "arm_mass_kg-160__screw_turns-3" / "sim.h5") as f:
        spec = yaml.safe_load(f.attrs["spec_yaml"])
    assert (spec["load"]["arm_mass_kg"], spec["circuit"]["cbv_b"]["screw_turns"]) == (160, 3)
    code, text = invoke("sweep", spec_path, "--over", "circuit.cbv_c.screw_turns=1,2", "--out", tmp_path / "bad")
    assert code == 2 and "--over circuit.cbv_c.screw_turns: no field 'cbv_c' in circuit" in text, text


def test_a_parameter_set_fills_the_arm_mass_and_a_valve_parameter_only_where_the_circuit_has_it(monkeypatch):
    values = PARAMETER_SETS["first_guess_2025"].values
    monkeypatch.setitem(values, "circuit.cbv_a.screw_turns", SetValue(2.7, "test"))
    monkeypatch.setitem(values, "load.arm_mass_kg", SetValue(33.0, "test"))
    cbv = CaseSpec.model_validate({"parameter_set": "first_guess_2025", "circuit": {"configuration": 2}})
    assert (cbv.load.arm_mass_kg, cbv.circuit.cbv_a.screw_turns) == (33.0, 2.7)
    own = CaseSpec.model_validate({"parameter_set": "first_guess_2025", "load": {"arm_mass_kg": 5},
                                   "circuit": {"configuration": 2, "cbv_a": {"screw_turns": 1.5}}})
    assert (own.load.arm_mass_kg, own.circuit.cbv_a.screw_turns) == (5.0, 1.5)  # the spec's own values win
    pocv = CaseSpec.model_validate({"parameter_set": "first_guess_2025", "circuit": {"configuration": 1}})
    assert pocv.load.arm_mass_kg == 33.0 and not hasattr(pocv.circuit, "cbv_a")
