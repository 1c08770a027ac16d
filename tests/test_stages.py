"""Every registered stage has one shape: the library call on a bare CaseSpec
and the command line on the same spec write the same artefact; reading it
back gives the same type, which writes the same artefact again and draws a
Figure for each of its figures."""
import pytest
import yaml
from matplotlib.figure import Figure
from typer.testing import CliRunner

from hydrosize.artefacts import same_contents
from hydrosize.cli import app
from hydrosize.specs import CaseSpec, parse_yaml_text
from hydrosize.stages import STAGES

runner = CliRunner()

# Every section, tiny budgets; calibrate's one record is written by the fixture
# (an absolute path: the library call takes a bare CaseSpec).
CASE = """
name: shape
circuit: {configuration: 1}
load: {attached_mass_kg: 245}
signal: {kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 0.5}
calibrate:
  parameters: {pump.time_constant_s: [0.01, 1.0]}
  records: [{path: RECORD, load_kg: 245, channels: {v: {noise: 0.002}}}]
  max_nfev: 2
  starts: 1
  workers: 1
optimize:
  parameters: {pocv_a.pilot_ratio: [1, 5]}
  max_evals: 4
  workers: 1
identify:
  loads_kg: [0]
  amplitudes_v: [2.68]
  asymmetric: null
  chirp: {duration_s: 20, omega_min_rad_s: 1.0}
  band_rad_s: [1.0, 7.5]
  workers: 1
qft:
  family: {kind: list, plants: [{num: [0.3, 1.0], den: [1, 6, 40]}, {num: [0.2, 0.8], den: [1, 4, 30]}]}
  controller: {mode: given, gain: 300, zeros_rad_s: [10], integrators: 1}
  prefilter: {mode: given, gain: 1}
  analysis: {points: 200, step_points: 201}
  discretise: {sample_time_s: 0.001}
closed_loop:
  controller: {gain: 300, zeros_rad_s: [10], integrators: 1}
  loads_kg: [0]
  references_m_s: [0.03]
  duration_s: 0.6
  workers: 1
verify: {loads_kg: [0], speeds_m_s: [0.03], directions: [extension], workers: 1}
codesign: {rounds: 1, max_evals: 2, workers: 1}
"""


@pytest.fixture(scope="module")
def case_text(tmp_path_factory):
    """CASE with its calibrate record: the case's own step response, 1 s at 200 Hz."""
    from hydrosize.calibrate.records import write_record_csv
    from hydrosize.simulation import simulate

    folder = tmp_path_factory.mktemp("record")
    spec = CaseSpec.model_validate({"circuit": {"configuration": 1}, "solver": {"output_rate_hz": 200},
                                    "signal": {"kind": "step", "amplitude_v": 2.0, "start_s": 0.05, "duration_s": 1}})
    run = simulate(spec)
    record = write_record_csv(folder / "record.csv", run.t, run.u, {"v": run.v})
    return CASE.replace("RECORD", str(record))


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory, case_text):
    path = tmp_path_factory.mktemp("shape") / "shape.yaml"
    path.write_text(case_text)
    return path


@pytest.mark.parametrize("stage", STAGES, ids=[s.name for s in STAGES])
def test_library_and_command_line_write_the_same_artefact_which_reads_back(stage, spec_file, case_text, tmp_path):
    spec = CaseSpec.model_validate(parse_yaml_text(case_text, "shape"))
    result = stage.run_function()(spec)
    assert result.spec == spec
    library = result.write(tmp_path / "library" / stage.artefact)

    command = tmp_path / "cli" / stage.artefact
    options = ["--workers", "1"] if stage.parallel else []
    invoked = runner.invoke(app, [stage.name, str(spec_file), "--out", str(command), "--quiet", *options])
    # A run that fails in part (verify's points outside the envelope) is written and exits 1.
    assert invoked.exit_code == (1 if result.failures() else 0), invoked.output
    assert same_contents(library, command, timings=False) == []

    back = stage.result_type().read(library)
    assert type(back) is type(result)
    again = back.write(tmp_path / "again" / stage.artefact)
    assert same_contents(library, again) == []
    for name in back.figure_names():
        assert isinstance(back.plot(name), Figure)
    assert back.summary() == result.summary()
    assert yaml.safe_load(back.spec.to_yaml()) == yaml.safe_load(spec.to_yaml())


def test_no_stage_module_switches_the_matplotlib_backend():
    import subprocess
    import sys

    code = ("import importlib, pkgutil, matplotlib, hydrosize; matplotlib.use('svg')\n"
            "for m in pkgutil.walk_packages(hydrosize.__path__, 'hydrosize.'): importlib.import_module(m.name)\n"
            "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "svg"


def test_an_artefact_of_another_schema_is_refused_by_its_reader_and_stale_to_the_pipeline(spec_file, case_text,
                                                                                           tmp_path):
    import h5py

    from hydrosize.errors import UserError
    from hydrosize.pipeline import recorded, stamp
    from hydrosize.stages import BY_NAME

    spec = CaseSpec.model_validate(parse_yaml_text(case_text, "shape"))
    stage = BY_NAME["simulate"]
    path = stage.run_function()(spec).write(tmp_path / stage.artefact, stamp("abc", {}))
    assert recorded(path) == ("abc", {})
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 1
    with pytest.raises(UserError, match="schema_version 1 is not supported .* run its stage again"):
        stage.result_type().read(path)
    assert recorded(path) is None
