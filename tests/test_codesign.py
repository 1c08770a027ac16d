"""Valve sizing for the closed loop (issue 18 item 2): the objective is the closed-loop stage's
own metrics, weighted; the search never hands on a circuit worse than the baseline; bad
sections are one message and exit 2."""
import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from hydrosize.cli import app
from hydrosize.closedloop import run_closed_loop
from hydrosize.codesign import ClosedLoopSizingProblem
from hydrosize.optimize import size_valves
from hydrosize.errors import SpecError
from hydrosize.specs import CaseSpec

runner = CliRunner()
PI = {"gain": 300, "zeros_rad_s": [10], "integrators": 1}
WEIGHTS = {"envelope_violation_pct": 1.0, "overshoot_pct": 0.5, "settling_time_s": 0.2, "rms_jerk_m_s3": 0.001,
           "saturation_time_s": 1.0}


def _spec(**optimize):
    return CaseSpec.model_validate({
        "circuit": {"configuration": 2},
        "optimize": {"parameters": {"cbv_a.pilot_ratio": [0.5, 10]}, "objective": "closed_loop",
                     "closed_loop_weights": WEIGHTS, "workers": 1, **optimize},
        "closed_loop": {"controller": PI, "prefilter": {"gain": 1.0, "poles_rad_s": [4.0, 6.0]},
                        "loads_kg": [0, 245], "references_m_s": [0.03, -0.03], "duration_s": 1.5, "workers": 1}})


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


def test_the_objective_is_the_weighted_mean_of_the_closed_loop_stages_metrics():
    spec = _spec()
    problem = ClosedLoopSizingProblem(spec)
    x = np.array([4.0])
    loop = run_closed_loop(spec.model_copy(update={"circuit": problem.circuit_at(x)}))
    scores = []
    for run in loop.runs:
        m = run.metrics
        settling = m["settling_time_s"] if np.isfinite(m["settling_time_s"]) else 1.5
        scores.append(100 * m["envelope_violation_m_s"] / 0.03 + 0.5 * m["overshoot_pct"] + 0.2 * settling
                      + 0.001 * m["rms_jerk_m_s3"] + m["saturation_time_s"])
    assert problem(x) == pytest.approx(np.mean(scores), rel=1e-12)
    # Another circuit is another closed loop.
    assert problem(np.array([1.0])) != pytest.approx(problem(x))


def test_a_closed_loop_search_never_hands_on_a_worse_circuit_and_says_what_it_minimised(tmp_path):
    sized = size_valves(_spec(max_evals=12, method="pso", pso={"swarm_size": 6}))
    assert isinstance(sized.problem, ClosedLoopSizingProblem)  # the objective's own problem (PROBLEM_TYPES)
    assert sized.best_objective <= sized.baseline_objective and sized.result.nfev == 12
    assert sized.summary()[0].startswith(f"pso: closed-loop score {sized.baseline_objective:.5g} -> ")
    assert set(sized.metrics()) == {"baseline_closed_loop_score", "best_closed_loop_score", "ratio", "nfev"}
    # The optimised circuit's closed loop scores what the search says.
    rescored = ClosedLoopSizingProblem(sized.optimised_spec)(sized.best_x)
    assert rescored == pytest.approx(sized.best_objective, rel=1e-12)
    path = sized.write(tmp_path / "optimize.h5")
    with h5py.File(path) as f:
        assert f.attrs["objective_units"] == "1" and "closed_loop runs" in f.attrs["objective"]


@pytest.mark.parametrize("extra, message", [
    ("closed_loop: {loads_kg: [0]}\n", "optimize.objective: closed_loop needs a fixed controller"),
    ("", "no closed_loop section; optimize (objective: closed_loop) needs one"),
    ("closed_loop: {controller: {gain: 300}}\n", "optimize.target_rms_jerk_m_s3: the objective is closed_loop"),
])
def test_bad_closed_loop_objectives_exit_2(tmp_path, extra, message):
    target = "  target_rms_jerk_m_s3: 10\n" if "target" in message else ""
    spec = tmp_path / "bad.yaml"
    spec.write_text("circuit: {configuration: 2}\noptimize:\n  parameters: {cbv_a.pilot_ratio: [0.5, 10]}\n"
                    "  objective: closed_loop\n  max_evals: 4\n" + target + extra)
    code, output = invoke("optimize", spec, "--out", tmp_path / "o.h5")
    assert code == 2 and message in output and "Traceback" not in output, output
    assert not (tmp_path / "o.h5").exists()


def test_every_objective_names_a_problem_type_with_the_sizing_interface():
    from hydrosize.optimize.problem import OBJECTIVES, PROBLEM_TYPES, ValveSizingProblem, problem_type_of

    assert set(PROBLEM_TYPES) == set(OBJECTIVES)
    for objective in PROBLEM_TYPES:
        problem_type = problem_type_of(objective)
        assert issubclass(problem_type, ValveSizingProblem)
        assert (problem_type.objective_label, problem_type.objective_unit) == OBJECTIVES[objective][:2]


def test_the_pipeline_reruns_optimize_for_a_closed_loop_edit_only_when_it_sizes_for_the_closed_loop():
    from hydrosize.stages import BY_NAME

    optimize = BY_NAME["optimize"]
    assert "closed_loop" in optimize.reads_of(_spec())
    rms = _spec().model_copy(update={"optimize": _spec().optimize.model_copy(update={"objective": "rms_jerk"})})
    assert "closed_loop" not in optimize.reads_of(rms)


def test_a_candidate_worse_than_the_reference_anywhere_loses_to_every_one_worse_nowhere():
    from hydrosize.codesign.problem import EXCESS_WEIGHT, penalised_mean

    assert penalised_mean([1.0, 3.0]) == 2.0
    assert penalised_mean([1.0, 3.0], reference=[1.0, 3.0]) == 2.0   # at the reference: the plain mean
    # Worse at one run: charged from the reference's mean, so it loses to anything worse nowhere,
    # even where its own mean is far lower.
    assert penalised_mean([0.5, 3.1], reference=[1.0, 3.0]) == pytest.approx(2.0 + EXCESS_WEIGHT * 0.1)
    assert penalised_mean([0.0, 3.01], reference=[1.0, 3.0]) > penalised_mean([1.0, 3.0], reference=[1.0, 3.0])
    assert penalised_mean([0.0, 3.0005], reference=[1.0, 3.0]) == 1.50025   # within SCORE_TOLERANCE: not worse
    assert penalised_mean([0.5, np.inf], reference=[1.0, 3.0]) == np.inf   # a diverged run is never kept
    # On the loop: the runs' own scores as the reference give the plain mean; a lower reference
    # for one run charges exactly its excess.
    problem = ClosedLoopSizingProblem(_spec())
    x = problem.baseline()
    scores = problem.run_scores(x)
    assert scores.shape == (4,)
    assert ClosedLoopSizingProblem(_spec(), reference_scores=scores)(x) == pytest.approx(scores.mean())
    lower = scores.copy()
    lower[2] -= 0.25
    charged = ClosedLoopSizingProblem(_spec(), reference_scores=lower)(x)
    assert charged == pytest.approx(max(scores.mean(), lower.mean()) + EXCESS_WEIGHT * 0.25)
    with pytest.raises(ValueError, match="3 reference scores for 4 runs"):
        ClosedLoopSizingProblem(_spec(), reference_scores=scores[:3])(x)
