"""A new stage is its own package and its registry entry, nothing else: a toy stage
(tests/data/toy_stage/toy: an entry, a section, a runner, a result, a layout) put in
hydrosize's package path is seen by the registry, the case spec, the command line, the
pipeline, sweeps, the report, the preflight checks, the top-level exports and the README check.

It runs in a fresh process: the registry and the command line are built at import."""
import csv
import io
import json
import subprocess
import sys
import textwrap

from conftest import ROOT

SCRIPT = textwrap.dedent('''
    import json, sys
    import hydrosize
    hydrosize.__path__.append(sys.argv[1])      # the toy package, as if it were shipped
    sys.path.insert(0, "tests")
    from pathlib import Path
    from typer.main import get_command
    from typer.testing import CliRunner
    from hydrosize import preflight
    from hydrosize.cli import app
    from hydrosize.specs import load_case
    from hydrosize.stages import BY_NAME, PIPELINE, STAGES
    from test_architecture import stage_problems

    folder = Path(sys.argv[2])
    spec = folder / "toy.yaml"
    spec.write_text("name: toy\\ncircuit: {configuration: 2}\\nsignal: {kind: step, amplitude_v: 2.0, "
                    "start_s: 0.05, duration_s: 0.4}\\ntoy: {gain: 2.0}\\noutput: {directory: "
                    + str(folder / "runs") + "}\\n")
    runner = CliRunner()
    seen = {"registry": [s.name for s in STAGES], "pipeline": [s.name for s in PIPELINE],
            "section": load_case(spec).spec.toy.gain,
            "command": "toy" in get_command(app).commands}
    command = runner.invoke(app, ["toy", str(spec), "--out", str(folder / "one" / "toy.h5")])
    seen["command_run"] = [command.exit_code, command.output]
    pipeline = runner.invoke(app, ["pipeline", str(spec)])
    seen["pipeline_run"] = [pipeline.exit_code, pipeline.output, sorted(p.name for p in (folder / "runs").iterdir())]
    report = runner.invoke(app, ["report", str(spec)])
    seen["report"] = [report.exit_code, (folder / "runs" / "report.md").read_text()]
    sweep = runner.invoke(app, ["sweep", str(spec), "--stage", "toy", "--over", "toy.gain=1,3", "--workers", "1",
                                "--out", str(folder / "sweep"), "--quiet"])
    seen["sweep"] = [sweep.exit_code, sweep.output, (folder / "sweep" / "summary.csv").read_text()]
    seen["preflight"] = [run.duration_s for run in preflight.planned_runs(load_case(spec), BY_NAME["toy"])]
    seen["exported"] = [hydrosize.run_toy is BY_NAME["toy"].run_function(), "ToyResult" in hydrosize.__all__]
    seen["readme"] = stage_problems(STAGES, get_command(app).commands, (Path("README.md")).read_text())
    print(json.dumps(seen))
''')


def test_a_toy_stage_is_a_package_and_its_entry_and_every_orchestrator_sees_it(tmp_path):
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT / "tests" / "data" / "toy_stage"), str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout.splitlines()[-1])
    assert seen["registry"][-1] == "toy" and seen["pipeline"][-1] == "toy"
    assert seen["section"] == 2.0 and seen["command"]
    code, output = seen["command_run"]
    assert code == 0 and "toy: scaled peak velocity" in output, output
    code, output, files = seen["pipeline_run"]
    assert code == 0 and "toy.h5" in files, output
    code, report = seen["report"]
    assert code == 0 and "Toy" in report and "toy: scaled peak velocity" in report, report
    code, output, summary = seen["sweep"]
    rows = list(csv.DictReader(io.StringIO(summary)))
    assert code == 0 and [row["toy.gain"] for row in rows] == ["1", "3"], output
    first, second = (float(row["scaled_peak_m_s"]) for row in rows)
    assert abs(second / first - 3.0) < 1e-12  # the gain, and nothing else, changed between the points
    assert seen["exported"] == [True, True]  # the top-level package exports its runner and result
    assert seen["preflight"] == [0.4]  # the toy's entry names the command's run as what it simulates
    assert seen["readme"] == ["README has no row for toy", "no user guide docs/toy.md",
                              "README does not link docs/toy.md"]
