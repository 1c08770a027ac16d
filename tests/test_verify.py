"""verify (issue 18 item 3): the closed loop over loads x speeds x directions, each point
the closed-loop stage's own run, passed or failed against the envelope; the map in the
artefact and figures; exit 1 naming the worst points when any fails; sweeps locally and on Dask."""
import csv

import h5py
import numpy as np
import pytest
from scipy import signal
from typer.testing import CliRunner

from conftest import sweep_locally_and_on_dask
from hydrosize.cli import app
from hydrosize.closedloop import run_closed_loop
from hydrosize.specs import CaseSpec, load_case
from hydrosize.sweep import SweepAxis
from hydrosize.verify import VerificationResult, verify_design

runner = CliRunner()
# T_L and T_U of eqs. 6.16-6.17 (closed_loop's defaults) as scipy systems.
ENVELOPE = [signal.lti([], [-15, -3, -4, -5, -60, -20000], 15 * 3 * 4 * 5 * 60 * 20000),
            signal.lti([30], [1, 10.95, 30])]
PI = {"gain": 300, "zeros_rad_s": [10], "integrators": 1}
# A PI with a two-pole prefilter: inside the envelope extending, outside retracting by 0.02 m/s.
PREFILTER = {"gain": 1.0, "poles_rad_s": [4.0, 6.0], "form": "time_constant"}
LOOP = {"controller": PI, "prefilter": PREFILTER, "workers": 1, "duration_s": 2.0, "loads_kg": [7],
        "references_m_s": [0.01]}
GRID = {"loads_kg": [0, 245], "speeds_m_s": [0.02, 0.045], "directions": ["extension", "retraction"], "workers": 2}


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


def _spec(loop=None, grid=None):
    return CaseSpec.model_validate({"circuit": {"configuration": 2}, "closed_loop": {**LOOP, **(loop or {})},
                                    "verify": {**GRID, **(grid or {})}})


@pytest.fixture(scope="module")
def checked():
    return verify_design(_spec())


def test_every_point_is_the_closed_loop_stages_own_run_and_the_map_follows_its_metrics(checked):
    assert checked.shape == (2, 2, 2) and len(checked.closed_loop.runs) == 8
    # The closed-loop stage at one grid point gives the same run, bit for bit.
    alone = run_closed_loop(CaseSpec.model_validate({"circuit": {"configuration": 2},
                                                     "closed_loop": {**LOOP, "loads_kg": [245],
                                                                     "references_m_s": [-0.045]}}))
    run = checked.run_at("retraction", 245, 0.045)
    assert np.array_equal(run.v, alone.runs[0].v) and run.metrics == alone.runs[0].metrics
    passed = checked.passed
    assert 0 < passed.sum() < passed.size  # the map has both verdicts
    assert passed[0].all() and not passed[1, :, 0].any()  # extension passes; retracting by 0.02 m/s fails
    for i, direction in enumerate(checked.directions):
        for j, load in enumerate(checked.loads_kg):
            for k, speed in enumerate(checked.speeds_m_s):
                r = checked.run_at(direction, load, speed)
                assert r.direction == direction and abs(r.reference_step_m_s) == speed
                # The verdict from the run's own samples: the velocity against the T_L/T_U step
                # responses, recomputed here with scipy after the step.
                after = r.t >= 0.2
                t = r.t[after] - 0.2
                bounds = [speed * np.sign(r.reference_step_m_s) *
                          signal.step(sos_pair, T=t)[1] for sos_pair in ENVELOPE]
                lower, upper = np.minimum(*bounds), np.maximum(*bounds)
                violation = max(0.0, float(np.max(np.maximum(lower - r.v[after], r.v[after] - upper))))
                assert violation == pytest.approx(r.metrics["envelope_violation_m_s"], abs=2e-5)
                assert passed[i, j, k] == (violation <= checked.settling_band * speed + 2e-5)
    # The worst run is ranked first by its violation relative to its step.
    ranked = checked.worst_runs()
    scores = [r.metrics["envelope_violation_m_s"] / abs(r.reference_step_m_s) for r in ranked]
    assert scores == sorted(scores, reverse=True)


def test_the_artefact_reads_back_and_draws_both_figures(checked, tmp_path):
    path = checked.write(tmp_path / "verify.h5")
    back = VerificationResult.read(path)
    assert np.array_equal(back.passed, checked.passed)
    np.testing.assert_array_equal(back.grid("envelope_violation_m_s"), checked.grid("envelope_violation_m_s"))
    with h5py.File(path) as f:
        assert f.attrs["kind"] == "verification" and f["grid/passed"].shape == (2, 2, 2)
        assert [n.decode() if isinstance(n, bytes) else n for n in f["grid/worst_runs"][()]][0] == \
            checked.worst_runs(1)[0].name
    assert [p.name for p in back.save_figures(path)] == ["verify_map.png", "verify_worst.png"]


def test_a_failing_point_is_named_and_the_command_exits_1(tmp_path):
    # A gain far too low: the loop is slow and leaves the envelope at every point.
    spec = tmp_path / "slow.yaml"
    spec.write_text("circuit: {configuration: 2}\n"
                    "closed_loop: {controller: {gain: 20, zeros_rad_s: [10], integrators: 1}, duration_s: 1.0}\n"
                    "verify: {loads_kg: [0], speeds_m_s: [0.03], directions: [extension], workers: 1}\n")
    code, output = invoke("verify", spec, "--out", tmp_path / "v.h5")
    assert code == 1, output
    assert "verify: 0 of 1 points inside the T_L/T_U envelope" in output
    assert "verify: 0kg_+0.03m_s (extension): outside the envelope by" in output
    assert "verify: 1 of 1 points fail the envelope" in output and "Traceback" not in output
    assert (tmp_path / "v.h5").is_file()  # the map is written: a failure is a finding


@pytest.mark.parametrize("section, message", [
    ("verify: {speeds_m_s: [0.03, 0.03]}", "verify.speeds_m_s: a value is listed twice"),
    ("verify: {speeds_m_s: [-0.03]}", "verify.speeds_m_s"),
    ("verify: {directions: [up]}", "verify.directions"),
])
def test_bad_verify_sections_exit_2_with_the_field(tmp_path, section, message):
    spec = tmp_path / "bad.yaml"
    spec.write_text("circuit: {configuration: 2}\nclosed_loop: {controller: {gain: 300}}\n" + section + "\n")
    code, output = invoke("verify", spec)
    assert code == 2 and message in output and "Traceback" not in output, output
    assert not (tmp_path / "runs").exists()


def test_verify_needs_the_closed_loop_section(tmp_path):
    spec = tmp_path / "no_loop.yaml"
    spec.write_text("circuit: {configuration: 2}\nverify: {loads_kg: [0]}\n")
    code, output = invoke("verify", spec)
    assert code == 2 and "no closed_loop section; verify needs one (see docs/verify.md)" in output, output


def _table(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


def test_a_verify_sweep_gives_the_same_summary_locally_and_on_a_dask_local_cluster(tmp_path):
    path = tmp_path / "base.yaml"
    path.write_text("circuit: {configuration: 2}\n"
                    "closed_loop: {controller: {gain: 300, zeros_rad_s: [10], integrators: 1}, duration_s: 1.5,\n"
                    "  prefilter: {gain: 1, poles_rad_s: [4, 6], form: time_constant}}\n"
                    "verify: {loads_kg: [0], speeds_m_s: [0.03], directions: [extension], workers: 1}\n")
    base = load_case(path)
    local, dask = sweep_locally_and_on_dask(base, [SweepAxis.parse("circuit.cbv_a.pilot_ratio=1,3")], "verify",
                                            tmp_path)
    rows_local, rows_dask = _table(local.summary_csv), _table(dask.summary_csv)
    assert len(rows_local) == 2 and all(row["status"] == "ok" for row in rows_local)
    assert {"points", "passed", "worst_violation_mm_s"} <= set(rows_local[0])
    assert [row["passed"] for row in rows_local] == ["1", "1"]
    for a, b in zip(rows_local, rows_dask):
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == {k: v for k, v in b.items() if k != "wall_time_s"}


def test_verify_without_an_envelope_exits_2_before_running(tmp_path):
    spec = tmp_path / "no_envelope.yaml"
    spec.write_text("circuit: {configuration: 2}\nclosed_loop: {controller: {gain: 300}, tracking_upper: null}\n"
                    "verify: {loads_kg: [0]}\n")
    code, output = invoke("verify", spec, "--out", tmp_path / "v.h5")
    assert code == 2 and "closed_loop.tracking_lower and tracking_upper are the envelope" in output, output
    assert not (tmp_path / "v.h5").exists()


def test_the_pipeline_gives_verify_the_qft_design_only_where_closed_loop_names_no_controller(tmp_path):
    from hydrosize.pipeline import stage_inputs
    from hydrosize.specs import LoadedCase
    from hydrosize.stages import BY_NAME

    (tmp_path / "qft.h5").write_bytes(b"")
    qft = {"family": {"kind": "list", "plants": [{"num": [1], "den": [1, 1]}]},
           "controller": {"mode": "given", "gain": 1}, "prefilter": {"mode": "given", "gain": 1}}
    own = LoadedCase(CaseSpec.model_validate({"circuit": {"configuration": 2}, "qft": qft,
                                              "closed_loop": {"controller": PI}, "verify": {}}))
    assert stage_inputs(own, BY_NAME["verify"], tmp_path) == {}
    given = LoadedCase(CaseSpec.model_validate({"circuit": {"configuration": 2}, "qft": qft,
                                                "closed_loop": {}, "verify": {}}))
    assert stage_inputs(given, BY_NAME["verify"], tmp_path) == {"qft-design": tmp_path / "qft.h5"}


def test_the_map_never_draws_a_failing_cell_green_however_far_the_worst_cell_fails(checked):
    from types import SimpleNamespace

    from hydrosize.verify.plots import map_figure

    # The grid as run, and one whose worst cell fails by 19x its tolerance beside one failing by 1.3x
    # (on a scale from 0 to the worst, 1.3 was drawn green), and one failing inside its tolerance.
    speeds = np.asarray(checked.speeds_m_s)
    ratio = np.array([[[0.5, 1.3]], [[19.0, 0.8]]])
    passed = np.array([[[True, False]], [[False, False]]])
    crafted = SimpleNamespace(speeds_m_s=speeds, settling_band=checked.settling_band, loads_kg=[0],
                              directions=checked.directions, passed=passed, spec=checked.spec,
                              grid=lambda name: ratio * checked.settling_band * speeds[None, None, :])
    for result in (checked, crafted):
        figure = map_figure(result)
        images = [ax.images[0] for ax in figure.axes if ax.images]
        assert len(images) == len(result.directions)
        for i, image in enumerate(images):
            colours = image.cmap(image.norm(image.get_array()))
            for j in range(len(result.loads_kg)):
                for k in range(len(result.speeds_m_s)):
                    red, green = colours[j, k, 0], colours[j, k, 1]
                    if result.passed[i, j, k]:
                        assert green > red, (i, j, k, colours[j, k])
                    else:
                        assert red >= green, (i, j, k, colours[j, k])   # yellow at worst, never green
        # The case is named (issue 30: the map had no case name).
        assert figure._suptitle.get_text().startswith(f"{result.spec.name or 'case'}: ")
