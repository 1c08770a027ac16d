"""Valve sizing on the nonlinear model: the thesis's trends, the result's
shape (spec, round trip, figures, hand-on of the circuit), the artefact, the
optimised spec, bad optimize sections, and interrupt/resume from the CLI."""
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

from conftest import CONFIGS, ROOT
from hydrosize.artefacts import same_contents
from hydrosize.cli import app
from hydrosize.errors import SpecError, UserError
from hydrosize.optimize import (ValveSizingProblem, ValveSizingResult, resumable_run, size_valves,
                                with_optimised_circuit)
from hydrosize.optimize.evaluator import request_stop
from hydrosize.specs import CaseSpec, LoadedCase, load_case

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
    # Never a design worse than the baseline: a search that finds nothing better keeps it, and
    # what is reported is what the written circuit scores when simulated again.
    assert sized.best_objective <= sized.baseline_objective
    assert sized.problem(sized.best_x) == pytest.approx(sized.best_objective, rel=1e-12)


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


# The smallest search that still has a local run and beats the baseline (its 8th evaluation does).
SHORT_BUDGET = 8


@pytest.fixture(scope="module")
def short_case(tmp_path_factory):
    path = tmp_path_factory.mktemp("short") / "short.yaml"
    path.write_text(SHORT.format(method="mnm", iterations=10))
    case = load_case(path)
    case.spec.optimize.max_evals = SHORT_BUDGET
    return case


@pytest.fixture(scope="module")
def short_run(short_case):
    calls = []
    sized = size_valves(short_case, progress=lambda *args: calls.append(args))
    return sized, calls


def test_size_valves_runs_a_loaded_case_or_a_bare_spec_and_the_result_carries_its_spec(short_case, short_run):
    sized, calls = short_run
    assert isinstance(sized, ValveSizingResult) and sized.spec == short_case.spec
    assert sized.optimised_spec.name == "short_optimised" and not sized.incomplete
    bare = size_valves(short_case.spec.model_copy(update={"name": None}))
    assert bare.spec.name is None and bare.optimised_spec.name == "case_optimised"
    assert np.array_equal(bare.result.history_f, sized.result.history_f)
    # One progress arity: (done, total, detail); the first call, done == 0, announces the search.
    assert calls[0] == (0, SHORT_BUDGET, f"optimizing 2 parameters of short by mnm from a baseline RMS jerk "
                                         f"of {sized.baseline_objective:.5g} m/s^3")
    assert all(total == SHORT_BUDGET and detail.startswith("best ") and "stage 1" in detail
               for _, total, detail in calls[1:])
    assert [done for done, _, _ in calls[1:]] == sorted({done for done, _, _ in calls[1:]})
    assert calls[-1][0] == sized.result.nfev == SHORT_BUDGET


def test_the_result_reads_back_as_the_same_artefact_and_writes_optimised_yaml_first(tmp_path, short_run):
    sized, _ = short_run
    first = sized.write(tmp_path / "a" / "optimize.h5")
    back = ValveSizingResult.read(first)
    assert type(back) is ValveSizingResult
    second = back.write(tmp_path / "b" / "optimize.h5")
    assert same_contents(first, second) == []
    assert back.spec == sized.spec and back.optimised_spec == sized.optimised_spec
    assert back.summary() == sized.summary() and back.metrics() == sized.metrics()
    assert back.report_lines() == sized.report_lines()
    assert np.array_equal(back.optimised_simulation.jerk, sized.optimised_simulation.jerk)
    assert back.optimised_simulation.spec == sized.optimised_simulation.spec
    for folder in ("a", "b"):
        written = (tmp_path / folder / "optimised.yaml").read_text()
        assert written.startswith(f"# Optimised by hydrosize optimize (mnm, {SHORT_BUDGET} evaluations)\n")
        assert load_case(tmp_path / folder / "optimised.yaml").spec == sized.optimised_spec


def test_the_result_summarises_reports_and_plots_itself(tmp_path, short_run):
    sized, _ = short_run
    r = sized.result
    assert sized.summary()[0] == (f"mnm: RMS jerk {sized.baseline_objective:.5g} -> {sized.best_objective:.5g} "
                                  f"m/s^3 (ratio {sized.improvement_ratio:.3f}) after {SHORT_BUDGET} evaluations "
                                  f"in {r.wall_time_s:.1f} s; {r.message}")
    assert sized.summary()[-2:] == [f"  {name} = {value:.6g}" for name, value in sized.best_parameters.items()]
    assert sized.best_objective == min(r.fun, sized.baseline_objective)
    assert sized.failures() == []
    assert sized.metrics() == {"baseline_rms_jerk_m_s3": sized.baseline_objective,
                               "best_rms_jerk_m_s3": sized.best_objective,
                               "ratio": sized.improvement_ratio, "nfev": SHORT_BUDGET}
    lines = sized.report_lines()
    assert lines[0].startswith("- mnm: RMS jerk ") and "(**incomplete**)" not in lines[0]
    assert lines[2:4] == ["| parameter | baseline | optimised |", "|---|---|---|"]
    assert lines[4] == f"| `pocv_a.pilot_ratio` | 3 | {sized.best_x[0]:.4g} |"
    assert sized.figure_names() == ["history", "before_after"]
    for name in sized.figure_names():
        assert isinstance(sized.plot(name), Figure)
    saved = sized.save_figures(tmp_path / "optimize.h5")
    assert [p.name for p in saved] == ["optimize_history.png", "optimize_before_after.png"]


def test_a_missing_optimize_section_is_a_spec_error_naming_it(tmp_path):
    spec = CaseSpec.model_validate({"circuit": {"configuration": 1}})
    with pytest.raises(SpecError, match="no optimize section; optimize needs one"):
        size_valves(spec)
    with pytest.raises(SpecError, match=r"plain\.yaml: no optimize section"):
        size_valves(LoadedCase(spec, tmp_path / "plain.yaml"))


def test_an_interrupted_run_writes_no_optimised_yaml_reads_back_and_resumes_to_the_same_end(
        tmp_path, short_case, short_run):
    def stop_at_once(done, total, detail):
        if done == 0:
            request_stop()

    cut = size_valves(short_case, progress=stop_at_once)
    assert cut.incomplete and cut.result.nfev == 0
    assert "rerun with --resume" in cut.failures()[0]
    path = cut.write(tmp_path / "cut" / "optimize.h5")
    assert not (tmp_path / "cut" / "optimised.yaml").exists()
    back = ValveSizingResult.read(path)
    assert same_contents(path, back.write(tmp_path / "again" / "optimize.h5")) == []
    assert "(**incomplete**)" in back.report_lines()[0]
    for name in back.figure_names():
        assert isinstance(back.plot(name), Figure)
    with pytest.raises(UserError, match="interrupted; finish it first"):
        with_optimised_circuit(short_case, path)
    # Only optimize.workers may differ from the stored spec.
    more_workers = short_case.spec.model_copy(deep=True)
    more_workers.optimize.workers = 2
    previous = resumable_run(path, more_workers)
    assert previous.incomplete
    other_budget = short_case.spec.model_copy(deep=True)
    other_budget.optimize.max_evals = SHORT_BUDGET + 1
    with pytest.raises(UserError, match="different spec"):
        resumable_run(path, other_budget)
    resumed = size_valves(short_case, resume=previous)
    whole, _ = short_run
    assert np.array_equal(resumed.result.history_f, whole.result.history_f)
    assert np.array_equal(resumed.result.x, whole.result.x)
    with pytest.raises(UserError, match="complete; nothing to resume"):
        resumable_run(whole.write(tmp_path / "whole" / "optimize.h5"), short_case.spec)


def test_with_optimised_circuit_hands_the_circuit_on_and_keeps_the_rest_of_the_case(tmp_path, short_case,
                                                                                     short_run):
    sized, _ = short_run
    path = sized.write(tmp_path / "optimize.h5")
    optimised = with_optimised_circuit(short_case, path)
    assert isinstance(optimised, LoadedCase) and optimised.path == short_case.path
    assert optimised.spec.circuit == sized.optimised_spec.circuit != short_case.spec.circuit
    assert optimised.spec.model_copy(update={"circuit": short_case.spec.circuit}) == short_case.spec
    with pytest.raises(UserError, match="artefact not found"):
        with_optimised_circuit(short_case, tmp_path / "missing.h5")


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
        assert set(f["runs/kind"].asstr()[()]) <= {"nelder-mead", "projection", "line"}
        assert {"nelder-mead", "projection"} <= set(f["runs/kind"].asstr()[()])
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
    ("parameters: [pocv_a.pilot]", "optimize.parameters.pocv_a.pilot: not a number field of this case's circuit"),
    ("parameters: [cbv_a.screw_turns]", "optimize.parameters.cbv_a.screw_turns: not a number field of this case's circuit (configuration 1)"),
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


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The run both signals cut short, run whole once (about 5 s on two workers; a serial run,
    as the one cut short is, lasts well past the signal's 1.5 s)."""
    folder = tmp_path_factory.mktemp("whole")
    spec = folder / "short.yaml"
    spec.write_text(SHORT.format(method="pso", iterations=300))
    whole = folder / "whole" / "optimize.h5"
    code, text = invoke("optimize", spec, "--out", whole, "--quiet", "--workers", "2")
    assert code == 0, text
    return spec, whole


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "ctrl-c"])
def test_an_interrupted_run_saves_the_best_so_far_and_resumes_to_the_same_answer(tmp_path, stop, uninterrupted):
    # The signal comes 1.5 s into the search.
    spec, whole = uninterrupted
    cut = tmp_path / "cut" / "optimize.h5"
    process = _hydrosize("optimize", spec, "--out", cut, "--quiet")
    assert process.stdout.readline().startswith("optimizing 2 parameters")
    time.sleep(1.5)
    process.send_signal(stop)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 128 + stop, err  # 130 for Ctrl-C, 143 for SIGTERM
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


def test_a_search_that_cannot_beat_the_baseline_keeps_it(tmp_path):
    # Three evaluations of MNM's first simplex, around the box's centroid: all worse than the case's
    # own values (57.2 m/s^3 against 66.3 at best on this case).
    path = tmp_path / "short.yaml"
    path.write_text(SHORT.format(method="mnm", iterations=10).replace("  workers: 1", "  workers: 1\n  max_evals: 3"))
    case = load_case(path)
    sized = size_valves(case)
    assert sized.result.fun > sized.baseline_objective and sized.kept_baseline
    assert np.array_equal(sized.best_x, sized.baseline_x) and sized.improvement_ratio == 1.0
    assert sized.optimised_spec.circuit == case.spec.circuit
    assert "no candidate beat the baseline" in "\n".join(sized.summary())
    out = tmp_path / "runs" / "optimize.h5"
    code, output = invoke("optimize", path, "--out", out, "--quiet")
    assert code == 0 and "no candidate beat the baseline" in output
    written = load_case(tmp_path / "runs" / "optimised.yaml").spec
    assert written.circuit == case.spec.circuit
    with h5py.File(out) as f:
        assert f.attrs["kept_baseline"] and f.attrs["optimised_objective"] == sized.baseline_objective
        assert np.array_equal(f["parameters/optimised"][()], sized.baseline_x)
    back = ValveSizingResult.read(out)
    assert back.kept_baseline and back.summary() == sized.summary()


def test_a_baseline_outside_the_box_is_no_candidate():
    from hydrosize.optimize.core import OptimizeResult
    from hydrosize.optimize.result import optimised_x
    searched = OptimizeResult(x=np.array([4.5]), fun=80.0, nfev=4, nit=1, success=True, message="", method="mnm")
    # Lower than the search's best, but outside [4, 6]: the box is a constraint.
    assert optimised_x(searched, [3.0], 50.0, np.array([4.0]), np.array([6.0])) == 4.5
    assert optimised_x(searched, [5.0], 50.0, np.array([4.0]), np.array([6.0])) == 5.0
