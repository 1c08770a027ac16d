"""Hostile input (issue 17): every case ends in one console line naming the field or
file and what is allowed, exit code 2, no traceback, and nothing written; and the
pre-flight memory estimate those refusals rest on."""
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize import preflight
from hydrosize.cli import app
from hydrosize.errors import UserError
from hydrosize.specs import load_case
from hydrosize.specs.loading import MAX_SPEC_BYTES
from hydrosize.stages import BY_NAME, Stage

runner = CliRunner()

ONE_CIRCUIT = "circuit: {configuration: 1}\n"
SHORT_STEP = "signal: {kind: step, duration_s: 0.2}\n"
# A two-evaluation search: were it to start, it would still end quickly.
TINY_OPTIMIZE = "optimize: {parameters: {pocv_a.pilot_ratio: [1, 5]}, method: mnm, max_evals: 2, workers: 1}\n"
# The memory a run may take in these tests, whatever the machine.
TEST_MEMORY_LIMIT_BYTES = 4_000_000_000
# What a message must not show: pydantic's error types, class names, its links.
INTERNALS = re.compile(r"[a-z]+_(parsing|type|error|forbidden)\b|\b[A-Z][a-z]+(?:[A-Z][a-z]+)+\b|pydantic|"
                       r"tuple\[|function-after|errors\.pydantic")


def _read_only_folder(tmp_path: Path) -> Path:
    """A folder this process cannot write into (root writes through permission bits: then /sys)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    for candidate in (folder, Path("/sys")):
        try:
            (candidate / "probe").touch()
        except OSError:
            return candidate
        (candidate / "probe").unlink()
    pytest.skip("no folder here refuses this process's writes")


def _alias_bomb() -> str:
    # 1100 aliases of one 1000-coefficient plant: 1.1 million values from 12 kB of text.
    numbers = ", ".join(["1"] * 1000)
    return (ONE_CIRCUIT + f"qft:\n  family: {{kind: list, plants: [&p {{num: [{numbers}], den: [1, 1]}}, "
            + ", ".join(["*p"] * 1099) + "]}\n")


# id: (command, spec text (tmp is the test's folder), extra arguments, fragments the message must hold)
CASES = {
    # 1. the spec file itself
    "nested 600 lists deep": ("simulate", ONE_CIRCUIT + "a: " + "[" * 600 + "]" * 600 + "\n", [],
                              ["case.yaml", "nested deeper than 32 levels"]),
    "nested 600 mappings deep": ("simulate", ONE_CIRCUIT + "a: " + "{a: " * 600 + "1" + "}" * 600 + "\n", [],
                                 ["case.yaml", "nested deeper than 32 levels"]),
    "spec file above the size limit": ("simulate", ONE_CIRCUIT + "description: " + "x" * MAX_SPEC_BYTES + "\n", [],
                                       ["case.yaml", "at most 2,000,000", "2 MB"]),
    "aliases expanding to a million values": ("qft-design", _alias_bomb(), [],
                                              ["case.yaml", "aliases", "1,000,000 values"]),
    # 2. frequencies the step, the output rate or the chirp's noise cannot represent
    "chirp above its noise's Nyquist": ("simulate", ONE_CIRCUIT + "signal: {kind: chirp, omega_max_rad_s: 700}\n", [],
                                        ["signal.omega_max_rad_s", "below 628.3 rad/s"]),
    "chirp above the output Nyquist": (
        "simulate", ONE_CIRCUIT + "signal: {kind: chirp, omega_max_rad_s: 2000, noise_fraction: 0, duration_s: 1}\n"
        "solver: {output_rate_hz: 500}\n", [], ["signal.omega_max_rad_s", "below 1571 rad/s"]),
    "identify chirp above its noise's Nyquist": (
        "identify", ONE_CIRCUIT + "identify: {loads_kg: [0], amplitudes_v: [1], asymmetric: null, workers: 1, "
        "chirp: {omega_max_rad_s: 700, duration_s: 5}}\n", [], ["identify.chirp.omega_max_rad_s", "628.3 rad/s"]),
    "square wave shorter than two samples": (
        "simulate", ONE_CIRCUIT + "signal: {kind: square, period_s: 1.0e-4, duration_s: 0.2}\n", [],
        ["signal.period_s", "at least two samples", "0.002 s"]),
    # 3. output paths, refused before any work
    "--out into a read-only folder": ("simulate", ONE_CIRCUIT + SHORT_STEP, ["--out", "{read_only}/sim.h5"],
                                      ["--out", "cannot write into"]),
    "--out under a regular file": ("simulate", ONE_CIRCUIT + SHORT_STEP, ["--out", "{tmp}/file.txt/x.h5"],
                                   ["--out", "file.txt is a file, not a folder"]),
    "--out onto a folder": ("simulate", ONE_CIRCUIT + SHORT_STEP, ["--out", "{tmp}/folder"],
                            ["--out", "is a folder; give the artefact's file path"]),
    "--out onto the spec itself": ("simulate", ONE_CIRCUIT + SHORT_STEP, ["--out", "{tmp}/case.yaml"],
                                   ["--out", "case.yaml: is a file that is no artefact (not HDF5)"]),
    "optimize --out onto a CSV": ("optimize", ONE_CIRCUIT + SHORT_STEP + TINY_OPTIMIZE, ["--out", "{tmp}/rig.csv"],
                                  ["--out", "rig.csv: is a file that is no artefact"]),
    "optimize --out onto a folder": ("optimize", ONE_CIRCUIT + SHORT_STEP + TINY_OPTIMIZE, ["--out", "{tmp}/folder"],
                                     ["--out", "is a folder"]),
    "pipeline output.directory under a file": (
        "pipeline", ONE_CIRCUIT + SHORT_STEP + TINY_OPTIMIZE + "output: {directory: '{tmp}/file.txt/run'}\n", [],
        ["output.directory", "file.txt is a file, not a folder"]),
    # 4. names that are no folder under runs/
    "NUL in the name": ("simulate", ONE_CIRCUIT + SHORT_STEP + 'name: "a\\0b"\n', [], ["name:", "not a folder name"]),
    "name climbing out of runs/": ("simulate", ONE_CIRCUIT + SHORT_STEP + "name: ../../x\n", [],
                                   ["name:", "no '/'"]),
    "absolute name": ("simulate", ONE_CIRCUIT + SHORT_STEP + "name: '{tmp}/abs'\n", [], ["name:", "no '/'"]),
    "name ..": ("simulate", ONE_CIRCUIT + SHORT_STEP + "name: '..'\n", [], ["name:", "not '.' or '..'"]),
    "name with a separator": ("simulate", ONE_CIRCUIT + SHORT_STEP + "name: a/b\n", [], ["name:", "no '/'"]),
    "output.directory past PATH_MAX": (
        "simulate", ONE_CIRCUIT + SHORT_STEP + "output: {directory: " + "/".join(["d" * 200] * 25) + "}\n", [],
        ["output.directory", "file name too long"]),
    "output.directory with a name past NAME_MAX": (
        "simulate", ONE_CIRCUIT + SHORT_STEP + "output: {directory: " + "d" * 5000 + "}\n", [],
        ["output.directory", "is longer than this file system's"]),
    "a YAML merge key": ("simulate", "circuit:\n  <<: {configuration: 1}\n", [],
                         ["case.yaml", "line 2", "merge key (<<) is not supported"]),
    "blank name": ("simulate", ONE_CIRCUIT + SHORT_STEP + "name: '   '\n", [], ["name:", "not blank"]),
    "name with blanks around it": ("simulate", ONE_CIRCUIT + SHORT_STEP + "name: ' run'\n", [],
                                   ["name:", "no blanks around it"]),
    "name with a bidi override": ("simulate", ONE_CIRCUIT + SHORT_STEP + 'name: "run\\u202Eexe.txt"\n', [],
                                  ["name:", "invisible formatting characters"]),
    "output.directory with a bidi override": (
        "simulate", ONE_CIRCUIT + SHORT_STEP + 'output: {directory: "r\\u202Es"}\n', [],
        ["output.directory", "bidi override"]),
    "output.directory with a NUL": ("simulate", ONE_CIRCUIT + SHORT_STEP + 'output: {directory: "r\\0s"}\n', [],
                                    ["output.directory", "no control characters"]),
    # 5. runs too large for memory
    "a 1 ns step": ("simulate", ONE_CIRCUIT + "solver: {method: rk4, step_s: 1.0e-9}\n", [],
                    ["solver.step_s", "GB of memory", "signal (its levels"]),
    "a CSV command of 1e5 s": ("simulate", ONE_CIRCUIT + "signal: {kind: csv, path: long.csv}\n", [],
                               ["signal.path", "100000 s", "GB of memory"]),
    "a 1 MHz output rate": ("simulate", ONE_CIRCUIT + "solver: {output_rate_hz: 1.0e6}\n"
                            "signal: {kind: step, duration_s: 600}\n", [],
                            ["solver.output_rate_hz", "GB of memory"]),
    "calibrate on a 1 ns step": ("calibrate", ONE_CIRCUIT + "solver: {method: rk4, step_s: 1.0e-9}\n"
                                 "calibrate:\n  parameters: {pump.time_constant_s: [0.005, 1.0]}\n"
                                 "  records: [{path: rig.csv, load_kg: 0, channels: {v: {noise: 0.002}}}]\n", [],
                                 ["calibrate.records[0]", "rig.csv", "solver.step_s", "GB of memory"]),
    "a sweep point on a 1 ns step": ("sweep", ONE_CIRCUIT + "solver: {method: rk4}\n",
                                     ["--over", "solver.step_s=1e-3,1e-9"],
                                     ["sweep point step_s-1e-09", "solver.step_s", "GB of memory"]),
    # 6. identification loads beyond load.attached_mass_kg's range
    "identify load of 150 t": ("identify", ONE_CIRCUIT + "identify: {loads_kg: [0, 150000]}\n", [],
                               ["identify.loads_kg[1]", "less than or equal to 100000"]),
    # 7. infinite coefficients of a QFT family
    "inf in a QFT interval family": (
        "qft-design", ONE_CIRCUIT + "qft:\n  family: {kind: intervals, numerator: [.inf], denominator: [1, [1, 2]]}\n",
        [], ["qft.family.numerator[0]", "finite number"]),
    "inf in a QFT list family": (
        "qft-design", ONE_CIRCUIT + "qft:\n  family: {kind: list, plants: [{num: [1], den: [1, -.inf]}]}\n", [],
        ["qft.family.plants[0].den[1]", "finite number"]),
    "inf in a QFT frd family": (
        "qft-design", ONE_CIRCUIT + "qft:\n  family: {kind: frd, frequency_rad_s: [1, 2], "
        "plants: [{magnitude_db: [0, .inf], phase_deg: [0, 0]}]}\n", [],
        ["qft.family.plants[0].magnitude_db[1]", "finite number"]),
    # 8. no pydantic internals in a message
    "a section that is no mapping": ("simulate", ONE_CIRCUIT + "load: 5\n", [], ["load:", "mapping"]),
    "a coefficient that is no number": (
        "qft-design", ONE_CIRCUIT + "qft:\n  family: {kind: intervals, numerator: [abc], denominator: [1, 1]}\n", [],
        ["qft.family.numerator[0]", "valid number"]),
    "a signal without its kind": ("simulate", ONE_CIRCUIT + "signal: {amplitude_v: 1}\n", [],
                                  ["signal:", "kind is missing", "chirp"]),
}


def _files(folder: Path) -> set:
    return {p.relative_to(folder) for p in folder.rglob("*")}


@pytest.fixture
def case_folder(tmp_path, monkeypatch):
    """The test's folder with the inputs cases name; the command runs two levels down,
    so runs/ would be created there and runs/../../x would still land inside."""
    (tmp_path / "file.txt").write_text("a regular file\n")
    (tmp_path / "folder").mkdir()
    (tmp_path / "long.csv").write_text("t,u\n0,0\n100000,1\n")
    (tmp_path / "rig.csv").write_text("t,u,v\n" + "".join(f"{k / 100:g},0,0\n" for k in range(1001)))
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(preflight, "memory_limit_bytes", lambda: TEST_MEMORY_LIMIT_BYTES)
    monkeypatch.setattr(Stage, "run_function", _no_stage_may_start)
    return tmp_path


def _no_stage_may_start(stage):
    raise AssertionError(f"{stage.name} started: a hostile input must be refused before any work")


@pytest.mark.parametrize("case", list(CASES))
def test_hostile_input_gives_one_line_exit_2_and_writes_nothing(case_folder, case):
    command, text, extra, expected = CASES[case]
    places = {"tmp": str(case_folder)}
    if "{read_only}" in " ".join(extra):
        places["read_only"] = str(_read_only_folder(case_folder))
    spec = case_folder / "case.yaml"
    spec.write_text(text.replace("{tmp}", places["tmp"]))
    before = _files(case_folder)
    result = runner.invoke(app, [command, str(spec), *[a.format(**places) for a in extra]])
    message = result.stdout + (result.stderr if result.stderr_bytes is not None else "")
    assert result.exit_code == 2, message
    assert "Traceback" not in message
    lines = message.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), message
    for fragment in expected:
        assert fragment in message, (fragment, message)
    assert not INTERNALS.search(message), message
    assert _files(case_folder) == before, "something was written"


# The memory estimate.

def test_run_memory_counts_steps_and_samples_in_float64():
    # 1000 steps of 1 ms and 11 samples at 10 Hz: 1001 grid points x 6, 11 samples x 40.
    assert preflight.run_memory_bytes(1.0, 1e-3, 10.0, values_per_sample=40) == 8 * (1001 * 6 + 11 * 40)
    assert preflight.run_memory_bytes(1.0, 1e-3, 10.0, values_per_sample=40, values_per_step=0) == 8 * 11 * 40


def test_run_memory_grows_as_the_step_shrinks_and_the_rate_grows():
    base = preflight.run_memory_bytes(10.0, 1e-3, 1000.0, 44)
    # A tenth of the step: ten times the grid, the same stored samples.
    assert preflight.run_memory_bytes(10.0, 1e-4, 1000.0, 44) - base == 8 * 6 * (100_001 - 10_001)
    # A tenth of the step and ten times the rate: ten times everything.
    assert preflight.run_memory_bytes(10.0, 1e-4, 10000.0, 44) == pytest.approx(10 * base, rel=1e-3)
    # The sizes of the hostile cases: terabytes, not gigabytes.
    assert preflight.run_memory_bytes(19.0, 1e-9, 1000.0, 44) > 1e11


def test_the_memory_limit_is_a_share_of_the_machine():
    import os

    limit = preflight.memory_limit_bytes()
    physical = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    assert 0 < limit <= preflight.MEMORY_SHARE * physical


def _case(tmp_path, text):
    spec = tmp_path / "case.yaml"
    spec.write_text(text)
    return load_case(spec)


def test_planned_runs_are_sized_by_the_fields_each_stage_reads(tmp_path):
    (tmp_path / "u.csv").write_text("t,u\n0,0\n12.5,1\n")
    case = _case(tmp_path, ONE_CIRCUIT + "signal: {kind: csv, path: u.csv}\nsolver: {output_rate_hz: 500}\n"
                 "identify: {chirp: {duration_s: 30}}\nclosed_loop: {sample_rate_hz: 250, duration_s: 2}\n")
    (simulate,) = preflight.planned_runs(case, BY_NAME["simulate"])
    assert (simulate.duration_s, simulate.step_s, simulate.sample_rate_hz) == (12.5, case.spec.step_s, 500.0)
    assert preflight.planned_runs(case, BY_NAME["optimize"]) == [simulate]
    (identify,) = preflight.planned_runs(case, BY_NAME["identify"])
    assert identify.duration_s == 30.0 and identify.duration_field == "identify.chirp.duration_s"
    (loop,) = preflight.planned_runs(case, BY_NAME["closed-loop"])
    assert (loop.sample_rate_hz, loop.values_per_step) == (250.0, 0)
    assert preflight.planned_runs(case, BY_NAME["qft-design"]) == []


def test_check_memory_names_the_fields_and_both_sizes(tmp_path):
    # 1e5 steps of 1 ms and 1e5 samples of 44 values (configuration 1): 40 MB.
    case = _case(tmp_path, ONE_CIRCUIT + "signal: {kind: step, duration_s: 100}\n")
    preflight.check_memory(case, BY_NAME["simulate"], limit_bytes=10 ** 9)
    with pytest.raises(UserError) as raised:
        preflight.check_memory(case, BY_NAME["simulate"], limit_bytes=10 ** 6)
    message = str(raised.value)
    for fragment in ("case.yaml", "solver.step_s = 0.001 s", "signal.duration_s = 100 s",
                     "solver.output_rate_hz = 1000 Hz", "about 0.04 GB", "0.001 GB"):
        assert fragment in message, (fragment, message)


@pytest.mark.parametrize("config", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.stem)
def test_no_shipped_case_comes_near_the_limit(config):
    case = load_case(config)
    for stage in ("simulate", "optimize", "identify", "closed-loop"):
        preflight.check_memory(case, BY_NAME[stage], limit_bytes=500_000_000)


def test_the_spec_and_the_signals_agree_on_the_chirp_noise_rate():
    from hydrosize.sim import signals
    from hydrosize.specs import signal

    assert signal.CHIRP_NOISE_RATE_HZ == signals.CHIRP_NOISE_RATE_HZ
