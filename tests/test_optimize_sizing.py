"""Valve sizing on the nonlinear model: the thesis's trends, the artefact,
the optimised spec, bad optimize sections, and interrupt/resume from the CLI."""
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import CONFIGS, ROOT
from hydrosize.cli import app
from hydrosize.optimize.sizing import ValveSizingProblem, size_valves
from hydrosize.simulation import simulate
from hydrosize.specs import load_case

runner = CliRunner()


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


def _case(name, **optimize):
    case = load_case(CONFIGS / f"{name}.yaml")
    for key, value in optimize.items():
        setattr(case.spec.optimize, key, value)
    return case


@pytest.fixture(scope="module")
def pilot_ratio_sizing():
    case = _case("pocv_pilot_ratio")
    case.spec.optimize.mnm.max_restarts = 3
    return size_valves(case, workers=2)


def test_two_parameter_pilot_ratio_search_lowers_rms_jerk_from_the_baseline(pilot_ratio_sizing):
    sized = pilot_ratio_sizing
    assert np.allclose(sized.baseline_x, [3.0, 3.0])
    assert sized.result.fun < 0.95 * sized.baseline_objective
    # The objective is the RMS jerk of the optimised circuit's own simulation.
    assert sized.optimised_simulation.rms_jerk == pytest.approx(sized.result.fun, rel=1e-12)
    assert sized.baseline_simulation.rms_jerk == pytest.approx(sized.baseline_objective, rel=1e-12)


def test_ten_parameter_search_lowers_it_further(pilot_ratio_sizing):
    # A budget-limited 10-parameter MNM (its first local run from Table 5.1's
    # centroid); docs/optimize.md has the full 15-restart numbers.
    case = _case("pocv_high_load", max_evals=400)
    sized = size_valves(case, workers=2)
    assert len(sized.problem.names) == 10
    assert sized.result.fun < pilot_ratio_sizing.result.fun


def test_configuration_2_four_parameter_search_does_not_raise_rms_jerk():
    case = _case("cbv_high_load", max_evals=10)
    sized = size_valves(case, workers=2)
    assert sized.problem.names == ("cbv_a.pilot_ratio", "cbv_b.pilot_ratio", "cbv_a.screw_turns",
                                   "cbv_b.screw_turns")
    assert np.allclose(sized.baseline_x, [1.0, 1.0, 2.0, 1.5])
    assert sized.result.fun <= sized.baseline_objective


def test_weighted_loads_average_the_rms_jerk():
    case = _case("pocv_pilot_ratio")
    case.spec.optimize.loads = [{"attached_mass_kg": 41, "weight": 1}, {"attached_mass_kg": 245, "weight": 3}]
    problem = ValveSizingProblem(case.spec)
    x = np.array([2.0, 4.0])
    by_load = [problem.simulate_at(x, mass).rms_jerk for mass in (41, 245)]
    assert problem(x) == pytest.approx((by_load[0] + 3 * by_load[1]) / 4, rel=1e-12)


SHORT = """
circuit: {{configuration: 1}}
load: {{attached_mass_kg: 245}}
signal: {{kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 0.6}}
optimize:
  parameters: {{pocv_a.pilot_ratio: [1, 5], pocv_b.cracking_pressure_pa: [0.3e5, 7e5]}}
  method: {method}
  workers: 1
  pso: {{swarm_size: 12, max_iter: {iterations}, patience: 1000}}
  mnm: {{max_restarts: 3}}
"""


def test_optimize_writes_the_artefact_and_an_optimised_spec_that_simulate_accepts(tmp_path):
    spec = tmp_path / "short.yaml"
    spec.write_text(SHORT.format(method="mnm", iterations=10))
    out = tmp_path / "run" / "optimize.h5"
    code, text = invoke("optimize", spec, "--out", out, "--plot", "--quiet")
    assert code == 0, text
    with h5py.File(out) as f:
        for attr in ("kind", "schema_version", "hydrosize_version", "created_utc", "spec_yaml", "spec_sha256",
                     "best_objective", "nfev", "wall_time_s", "baseline_objective"):
            assert attr in f.attrs, attr
        assert f.attrs["kind"] == "optimization" and not f.attrs["incomplete"]
        names = [n.decode() for n in f["parameters/names"][()]]
        assert names == ["pocv_a.pilot_ratio", "pocv_b.cracking_pressure_pa"]
        objective = f["history/objective"][()]
        assert objective.size == f.attrs["nfev"] and objective.min() == f.attrs["best_objective"]
        x = f["history/x"][()]
        assert np.all(x >= f["parameters/lower"][()]) and np.all(x <= f["parameters/upper"][()])
        assert np.allclose(f["parameters/baseline"][()], [3.0, 2.0e5])
        assert set(f["runs/kind"].asstr()[()]) == {"nelder-mead", "projection"}
        for group in ("baseline", "optimised"):
            assert {"t", "v", "jerk", "p_A", "valves"} <= set(f[group])
            assert "units" in f[group]["v"].attrs
        best = f.attrs["best_objective"]
        assert f["optimised"].attrs["rms_jerk"] == pytest.approx(best)
    for figure in ("optimize_history.png", "optimize_before_after.png"):
        assert (out.parent / figure).stat().st_size > 10_000
    optimised = out.parent / "optimised.yaml"
    code, text = invoke("simulate", optimised, "--out", tmp_path / "sim.h5")
    assert code == 0, text
    with h5py.File(tmp_path / "sim.h5") as f:
        assert f.attrs["rms_jerk"] == pytest.approx(best, rel=1e-9)


BAD_SECTIONS = [
    ("parameters: [pocv_a.pilot]", "optimize.parameters.pocv_a.pilot: not a numeric parameter"),
    ("parameters: [cbv_a.screw_turns]", "optimize.parameters.cbv_a.screw_turns: not a numeric parameter"),
    ("parameters: {pocv_a.pilot_ratio: [5, 1]}", "lower bound 5 must be below upper bound 1"),
    ("parameters: {pocv_a.max_area_m2: [-1e-5, 2e-5]}", "leave the physical range (0, 0.01]"),
    ("parameters: {pump.time_constant_s: null}", "Table 5.1 gives no bounds"),
    ("max_evals: 0", "optimize.max_evals: Input should be greater than or equal to 1"),
    ("mnm: {max_restarts: 0}", "optimize.mnm.max_restarts"),
    ("workers: 0", "optimize.workers: workers must be a positive number"),
    ("method: bfgs", "optimize.method"),
    ("budget: 10", "optimize.budget: unknown key"),
]


@pytest.mark.parametrize("section, message", BAD_SECTIONS)
def test_bad_optimize_sections_fail_validation_with_exit_2(tmp_path, section, message):
    spec = tmp_path / "bad.yaml"
    spec.write_text(f"circuit: {{configuration: 1}}\noptimize:\n  {section}\n")
    code, text = invoke("optimize", spec, "--out", tmp_path / "o.h5")
    assert code == 2 and message in text, text
    assert "Traceback" not in text
    assert not list(tmp_path.glob("*.h5"))


def test_optimize_needs_an_optimize_section(tmp_path):
    spec = tmp_path / "plain.yaml"
    spec.write_text("circuit: {configuration: 2}\n")
    code, text = invoke("optimize", spec, "--out", tmp_path / "o.h5")
    assert code == 2 and "no optimize section" in text


def _hydrosize(*args):
    return subprocess.Popen([sys.executable, "-m", "hydrosize", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _read(path):
    with h5py.File(path) as f:
        return (f.attrs["incomplete"], f.attrs["nfev"], f.attrs["best_objective"], f["parameters/best"][()],
                f["history/objective"][()])


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "ctrl-c"])
def test_an_interrupted_run_saves_the_best_so_far_and_resumes_to_the_same_answer(tmp_path, stop):
    # The uninterrupted run takes about 5 s; the signal comes 1.5 s into the search.
    spec = tmp_path / "short.yaml"
    spec.write_text(SHORT.format(method="pso", iterations=150))
    whole = tmp_path / "whole" / "optimize.h5"
    code, text = invoke("optimize", spec, "--out", whole, "--quiet", "--workers", "2")
    assert code == 0, text
    cut = tmp_path / "cut" / "optimize.h5"
    process = _hydrosize("optimize", spec, "--out", cut, "--quiet")
    assert process.stdout.readline().startswith("optimizing 2 parameters")
    time.sleep(1.5)
    process.send_signal(stop)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "rerun with --resume" in err and "Traceback" not in err
    incomplete, nfev, *_ = _read(cut)
    assert incomplete and 0 < nfev < _read(whole)[1]
    assert not (cut.parent / "optimised.yaml").exists()
    code, text = invoke("optimize", spec, "--out", cut, "--resume", "--quiet")
    assert code == 0, text
    resumed, finished = _read(cut), _read(whole)
    assert not resumed[0]
    assert resumed[1] == finished[1] and resumed[2] == finished[2]
    assert np.array_equal(resumed[3], finished[3]) and np.array_equal(resumed[4], finished[4])


def test_resume_refuses_a_changed_spec_or_a_complete_run(tmp_path):
    spec = tmp_path / "short.yaml"
    spec.write_text(SHORT.format(method="pso", iterations=3))
    out = tmp_path / "optimize.h5"
    assert invoke("optimize", spec, "--out", out, "--quiet")[0] == 0
    code, text = invoke("optimize", spec, "--out", out, "--resume")
    assert code == 2 and "complete; nothing to resume" in text
    spec.write_text(SHORT.format(method="pso", iterations=4))
    code, text = invoke("optimize", spec, "--out", out, "--resume")
    assert code == 2 and "different spec" in text
    code, text = invoke("optimize", spec, "--out", tmp_path / "missing.h5", "--resume")
    assert code == 2 and "artefact not found" in text
