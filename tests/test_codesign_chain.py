"""`hydrosize codesign` (issue 18): the co-design chain against the sequential one on a
grid small enough for the suite, run as the pipeline's co-design option, with the report
side by side (the shipped cases' runs are in benchmarks/bench_codesign.py; the command
itself is in tests/test_stages.py).

On a verify grid that is the sizing's own (one load, one speed each way), the co-design
cannot score worse on the mean: it starts from the sequential chain's valves and design,
each direction keeps the better design, the sizing keeps the baseline unless it finds lower,
and the last choice includes the pair it sized with."""
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from conftest import CONFIGS, recording_writes
from hydrosize.cli import app
from hydrosize.codesign import CodesignResult

runner = CliRunner()


def _small_case(tmp_path):
    data = yaml.safe_load((CONFIGS / "cbv_codesign.yaml").read_text())
    data["optimize"].update(parameters={"cbv_b.pilot_ratio": [0.5, 10]}, max_evals=4,
                            loads=[{"attached_mass_kg": 245}])
    data["identify"].update(loads_kg=[245], chirp={"duration_s": 30.0})
    # A quick search: the chains' logic is under test here, not the QFT design's quality.
    data["qft"]["controller"].update(restarts=1, generations=40, max_rounds=2)
    data["qft"]["design_frequencies_rad_s"] = [0.1, 0.37, 1.5, 3, 7.5]
    data["qft"].pop("family_from")
    data["qft"]["family"] = {"kind": "list", "plants": [{"num": [0.1], "den": [1, 3]}]}  # replaced by each chain's
    data["closed_loop"].update(loads_kg=[245], references_m_s=[0.03, -0.03], duration_s=3.0)
    data["verify"] = {"loads_kg": [245], "speeds_m_s": [0.03]}
    data["codesign"] = {"mean_speed_m_s": 0.03, "rounds": 1, "workers": 2, "redesign": "candidate"}
    data["output"] = {"directory": str(tmp_path / "runs")}
    path = tmp_path / "codesign.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    folder = tmp_path_factory.mktemp("codesign")
    spec = _small_case(folder)
    with recording_writes() as written:
        result = runner.invoke(app, ["pipeline", str(spec), "--stages", "codesign", "--plot"])
    report = runner.invoke(app, ["report", str(spec)])
    assert report.exit_code == 0, result.output + report.output
    return result, folder / "runs" / "codesign.h5", written


def test_the_chains_run_in_memory_and_write_only_the_artefact_asked_for(ran):
    _, out, written = ran
    made = [p for p in written if not p.name.startswith(".hydrosize-write-test-")]  # the output check's probe
    assert [p for p in made if p.parent != out.parent] == []  # no temporary identify.h5 or qft.h5
    assert out in made and {p.name for p in made if p.suffix == ".h5"} == {"codesign.h5"}


def test_the_codesign_is_no_worse_than_the_sequential_chain_on_its_own_grid(ran):
    result, out, _ = ran
    assert result.exit_code in (0, 1), result.output
    codesigned = CodesignResult.read(out)
    ours, theirs = codesigned.chain("co-design"), codesigned.chain("sequential")
    assert ours.scores.shape == theirs.scores.shape == (2, 1, 1)
    assert np.all(np.isfinite(ours.scores)) and np.all(np.isfinite(theirs.scores))
    assert ours.mean_score <= theirs.mean_score * (1 + 1e-9)
    # It started where the sequential chain ended, and each direction says which design it kept.
    assert ours.steps[0] == "started from the sequential chain's valves and design"
    kept = [s for s in ours.steps if " takes the design on " in s]
    assert len(kept) == 4 and all("objective" in s for s in kept)
    assert [line.split(" (on ")[0] for line in ours.controllers] == ["extension", "retraction"]
    # The exit code follows the verdict: 1 exactly where a point is worse or leaves the envelope.
    assert (result.exit_code == 1) == bool(codesigned.failures())
    for line in codesigned.failures():
        assert line in result.output


def test_the_pipeline_option_writes_the_artefact_the_figure_and_the_report_side_by_side(ran):
    result, out, _ = ran
    again = CodesignResult.read(out)
    assert again.summary()[0].startswith("codesign: 2 chain(s) on the verify grid (2 points")
    assert (out.parent / "codesign_comparison.png").stat().st_size > 10_000
    report = (out.parent / "report.md").read_text()
    assert "## Co-design against the sequential chain" in report
    assert "| direction | load (kg) | speed (m/s) | co-design score | sequential score |" in report
    for direction in ("extension", "retraction"):
        row = next(line for line in report.splitlines() if line.startswith(f"| {direction} | 245 | 0.03 |"))
        i = 0 if direction == "extension" else 1
        assert f"| {again.chain('co-design').scores[i, 0, 0]:.4g} | {again.chain('sequential').scores[i, 0, 0]:.4g} |" in row


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("verify"), "no verify section; codesign needs one"),
    (lambda d: d["identify"].update(measured={"files": [{"path": "rig.csv"}]}),
     "identify.measured: codesign identifies each circuit it sizes"),
    (lambda d: d["identify"].update(linearised=True), "identify.linearised: the sequential chain is the thesis's"),
    (lambda d: d["closed_loop"].update(tracking_lower=None), "closed_loop.tracking_lower and tracking_upper are the"),
])
def test_a_case_the_chains_cannot_run_exits_2_before_any_work(tmp_path, edit, message):
    data = yaml.safe_load((CONFIGS / "cbv_codesign.yaml").read_text())
    edit(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    result = runner.invoke(app, ["codesign", str(path), "--out", str(tmp_path / "x.h5")])
    assert result.exit_code == 2 and message in result.output and "Traceback" not in result.output, result.output
    assert not (tmp_path / "x.h5").exists()


def test_the_sizing_designs_the_controllers_for_every_candidate(ran):
    _, out, _ = ran
    steps = CodesignResult.read(out).chain("co-design").steps
    assert any(s.startswith("round 1: sizing for the closed loop (a design per candidate)") for s in steps), steps


def test_a_candidates_redesign_is_its_own_circuits_design_started_from_the_rounds(tmp_path):
    # CandidateRedesign: the candidate's family identified on its own circuit, the QFT search
    # started from the round's pair (one polished start, not the global search), certified.
    from hydrosize.codesign.chain import CandidateRedesign, _replaced, design
    from hydrosize.specs import load_case

    case = load_case(_small_case(tmp_path))
    qft = case.spec.qft.model_dump(mode="json")
    qft["controller"].update(restarts=4, max_rounds=8)       # the default search, cold
    spec = _replaced(case.spec, qft=qft)
    round_design, _ = design(case, spec, "round1", "extension")
    circuit = spec.circuit.model_dump(mode="json")
    circuit["cbv_b"]["pilot_ratio"] = 6.0          # the candidate: another CBV_B
    candidate = _replaced(spec, circuit=circuit)
    redesign = CandidateRedesign(case.path, {"extension": "linearised", "retraction": None},
                                 {"extension": (round_design.controller, round_design.prefilter)})
    made = redesign.designs(candidate)["extension"]
    cold, _ = design(case, candidate, "cold", "extension")
    assert len(made.search.starts_cost_db) == 1 and len(cold.search.starts_cost_db) == 4   # warm: one start
    assert made.search.converged and made.all_specs_met == cold.all_specs_met
    # The candidate's own family (not the round's), and a design no worse than a cold one's by more
    # than the search's own spread.
    assert not np.allclose(made.analysis_family.den[0], round_design.analysis_family.den[0])
    assert made.noise_band.gain_db <= cold.noise_band.gain_db + 0.5
    pair = redesign(candidate)
    assert pair is not None and pair[1] is None                # one design runs both ways
    np.testing.assert_allclose(pair[0].controller_discrete.sos, made.controller_discrete.sos)


def test_the_comparison_figure_says_each_directions_own_mean_and_draws_failures_open(ran):
    # Issue 30's figure defects: the unit read "(1)", and every panel's legend gave the overall mean.
    from hydrosize.codesign.plots import comparison_figure

    _, out, _ = ran
    result = CodesignResult.read(out)
    figure = comparison_figure(result)
    for i, ax in enumerate(figure.axes):
        assert "(1)" not in ax.get_ylabel() and "lower is better" in ax.get_ylabel()
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        direction = result.chain("co-design").verification.directions[i]
        for chain, label in zip(result.chains, labels):
            assert f"{direction} mean {float(np.mean(chain.scores[i])):.3g}" in label, label
        # A bar per point and chain, open (no face) exactly where that run left the envelope.
        bars = [p for p in ax.patches]
        passed = np.concatenate([chain.verification.passed[i].ravel() for chain in result.chains])
        assert len(bars) == passed.size
        assert [b.get_facecolor()[3] > 0 for b in bars] == list(passed)
