"""The command line: the artefact it writes, and every bad-input path
(exit 2, one message naming the field or file, no traceback, no file)."""
import re
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from conftest import CONFIGS
from hydrosize.cli import app

runner = CliRunner()

EXPECTED_DATASETS = {"t", "u", "x", "v", "a", "jerk", "p_A", "p_B", "p_a", "p_b", "Q_pump", "quadrant"}


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


def write(tmp_path, text, name="case.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_version():
    code, out = invoke("--version")
    assert code == 0 and out.startswith("hydrosize ")


@pytest.mark.parametrize("name", ["pocv_high_load", "cbv_low_load"])
def test_simulate_writes_a_self_describing_artefact_and_figure(tmp_path, name):
    out = tmp_path / "sim.h5"
    code, text = invoke("simulate", CONFIGS / f"{name}.yaml", "--out", out, "--plot")
    assert code == 0, text
    assert out.with_suffix(".png").stat().st_size > 10_000
    with h5py.File(out) as f:
        for attr in ("kind", "schema_version", "hydrosize_version", "created_utc", "spec_yaml",
                     "spec_sha256", "rms_jerk"):
            assert attr in f.attrs, attr
        assert f.attrs["kind"] == "simulation"
        assert EXPECTED_DATASETS <= set(f)
        for dataset in [f[n] for n in EXPECTED_DATASETS] + list(f["valves"].values()):
            assert "units" in dataset.attrs, dataset.name
        assert {"pocv_a", "pocv_b"} <= set(f["valves"])
        if "cbv" in name:
            assert {"cbv_a_pilot", "cbv_a_check", "cbv_b_pilot", "cbv_b_check"} <= set(f["valves"])
        assert set(np.unique(f["quadrant"][()])) <= {0, 1, 2, 3, 4}
        assert f.attrs["rms_jerk"] == pytest.approx(np.sqrt(np.mean(f["jerk"][()] ** 2)))
        assert f["jerk"].attrs["sample_rate_hz"] == 1000.0
        assert "cutoff_hz" in f["jerk"].attrs
        # The stored spec reproduces itself.
        from hydrosize.specs import CaseSpec, parse_yaml_text
        spec = CaseSpec.model_validate(parse_yaml_text(f.attrs["spec_yaml"], "artefact"))
        assert spec.to_yaml() == f.attrs["spec_yaml"]


def test_simulate_default_path_is_runs_spec_stem(tmp_path, monkeypatch):
    spec = write(tmp_path, "circuit: {configuration: 1}\nsignal: {kind: step, duration_s: 0.2}\n", "mine.yaml")
    monkeypatch.chdir(tmp_path)
    code, text = invoke("simulate", spec)
    assert code == 0, text
    assert (tmp_path / "runs" / "mine" / "sim.h5").is_file()


def test_validate_prints_the_resolved_spec(tmp_path):
    spec = write(tmp_path, "circuit:\n  configuration: 2\n  cbv_b: {pilot_ratio: 2}\nload: {attached_mass_kg: 1e2}\n")
    code, text = invoke("validate", spec)
    assert code == 0, text
    assert "attached_mass_kg: 100.0" in text          # 1e5-style numbers are floats
    assert "screw_turns: 1.5" in text                 # side B keeps its own defaults
    assert "pilot_ratio: 2.0" in text
    assert "bulk_modulus_pa: 1200000000.0" in text


def test_schema_is_json_with_the_sections():
    code, text = invoke("schema")
    assert code == 0
    schema = json.loads(text)
    assert {"circuit", "load", "signal", "solver", "output"} <= set(schema["properties"])


BAD_INPUTS = {
    "unknown key": ("circuit: {configuration: 1, pump: {flow_gain: 1}}\n",
                    ["circuit.pump.flow_gain", "unknown key", "flow_gain_m3_s_per_v"]),
    "unknown section": ("circuit: {configuration: 1}\nsolvr: {}\n", ["solvr", "allowed here", "solver"]),
    "wrong type": ("circuit: {configuration: 1}\nload: {attached_mass_kg: heavy}\n",
                   ["load.attached_mass_kg", "valid number", "heavy"]),
    "out of range": ("circuit: {configuration: 2, cbv_a: {screw_turns: 7}}\n",
                     ["circuit.cbv_a.screw_turns", "less than or equal to 5"]),
    "bad configuration": ("circuit: {configuration: 3}\n", ["circuit", "1, 2"]),
    "missing circuit": ("load: {attached_mass_kg: 10}\n", ["no circuit section", "simulate needs one"]),
    "bad signal kind": ("circuit: {configuration: 1}\nsignal: {kind: sine}\n", ["signal", "chirp"]),
    "step does not divide output": ("circuit: {configuration: 1}\nsolver: {step_s: 3.0e-4}\n",
                                    ["solver", "whole number of steps"]),
    "not YAML": ("circuit: [configuration: 1\n", ["not valid YAML", "line"]),
    "not a mapping": ("- just\n- a list\n", ["YAML mapping"]),
    "missing CSV": ("circuit: {configuration: 1}\nsignal: {kind: csv, path: nothere.csv}\n",
                    ["signal.path", "nothere.csv", "not found"]),
    "NaN": ("circuit: {configuration: 1}\ninitial: {position_m: .nan}\n",
            ["initial.position_m", "finite number"]),
    "NaN in a list": ("circuit: {configuration: 1}\nsignal: {kind: multistep, levels: [0, .nan, 1]}\n",
                      ["signal.levels[1]", "finite number"]),
    "infinite gain": ("circuit: {configuration: 1}\nclosed_loop: {controller: {gain: .inf}}\n",
                      ["closed_loop.controller.gain", "finite number"]),
    "true as a number": ("circuit: {configuration: 1}\nload: {attached_mass_kg: true}\n",
                         ["load", "attached_mass_kg", "true/false is not a number"]),
    "a key twice": ("circuit: {configuration: 1}\nload:\n  attached_mass_kg: 10\n  attached_mass_kg: 20\n",
                    ["not valid YAML at line 4", "'attached_mass_kg' is given twice (lines 3 and 4)"]),
    "diverged run": ("circuit: {configuration: 2, lines: {volume_a_m3: 1.3e-4, volume_b_m3: 1.3e-4}}\n"
                     "solver: {method: rk4, step_s: 1.0e-3}\n",
                     ["diverged at t =", "state", "step_s"]),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_exits_2_with_one_clear_message_and_writes_nothing(tmp_path, case):
    text, expected = BAD_INPUTS[case]
    spec = write(tmp_path, text)
    out = tmp_path / "out" / "sim.h5"
    code, message = invoke("simulate", spec, "--out", out)
    assert code == 2, message
    assert "Traceback" not in message
    for fragment in expected:
        assert fragment in message, (fragment, message)
    assert not out.exists()
    assert not any((tmp_path / "out").glob("*")) if (tmp_path / "out").exists() else True


@pytest.mark.parametrize("loader", range(2), ids=["libyaml", "pure-python"])
def test_both_yaml_loaders_read_a_spec_alike_and_keep_its_rules(monkeypatch, loader):
    # The spec rules (1e5 a float, a key given twice, the nesting limit) on libyaml's events and
    # on PyYAML's own scanner, which a PyYAML built without libyaml falls back to.
    from hydrosize.errors import SpecError
    from hydrosize.specs import loading

    if loader >= len(loading._LOADERS):
        pytest.skip("PyYAML is built without libyaml here")
    reference = loading._LOADERS[-1]
    monkeypatch.setattr(loading, "_Loader", loading._LOADERS[loader])
    for path in sorted(CONFIGS.glob("*.yaml")):
        text = path.read_text()
        assert loading.parse_yaml_text(text, path.name) == yaml.load(text, Loader=reference), path.name
    assert loading.parse_yaml_text("a: 1e5\nb: [2E-3]\n", "x") == {"a": 1e5, "b": [2e-3]}
    for text, words in (("a:\n  b: 1\n  b: 2\n", "'b' is given twice (lines 2 and 3)"),
                        ("a: " + "[" * 40 + "]" * 40 + "\n", "line 1: nested deeper than 32 levels"),
                        ("a: [1\n", "not valid YAML at line 2")):
        with pytest.raises(SpecError, match=re.escape(words)):
            loading.parse_yaml_text(text, "x.yaml")


def test_missing_spec_file(tmp_path):
    code, message = invoke("simulate", tmp_path / "nope.yaml")
    assert code == 2 and "nope.yaml" in message and "not found" in message


def test_validate_reports_bad_input_the_same_way(tmp_path):
    spec = write(tmp_path, "circuit: {configuration: 1, pocv_a: {pilot_ratio: -1}}\n")
    code, message = invoke("validate", spec)
    assert code == 2 and "circuit.pocv_a.pilot_ratio" in message and "greater than 0" in message


def test_console_script_exits_2_without_traceback(tmp_path):
    # The real entry point, not the test runner: stderr carries one message.
    spec = write(tmp_path, "circuit: {configuration: 1}\nload: {attached_mass_kg: -5}\n")
    proc = subprocess.run([sys.executable, "-m", "hydrosize", "validate", str(spec)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "load.attached_mass_kg" in proc.stderr


@pytest.mark.parametrize("name, method, step", [("pocv_high_load", "rkc", 1e-3), ("cbv_high_load", "trbdf2", 1e-3)])
def test_validate_shows_the_solver_defaults_in_force(tmp_path, name, method, step):
    import yaml
    code, text = invoke("validate", CONFIGS / f"{name}.yaml")
    assert code == 0
    solver = yaml.safe_load(text)["solver"]
    assert solver["method"] == method and solver["step_s"] == pytest.approx(step)
    resolved = tmp_path / "resolved.yaml"
    resolved.write_text(text)
    assert invoke("validate", resolved)[0] == 0  # the resolved spec is itself a valid spec


def test_a_spec_without_a_circuit_is_refused_only_by_what_simulates(tmp_path):
    from hydrosize.specs import CaseSpec

    # A pure QFT problem and a rig identification simulate nothing: no circuit needed.
    qft_only = CaseSpec.model_validate({"qft": {"family": {"kind": "list", "plants": [
        {"num": [1.0], "den": [1.0, 1.0]}]}, "controller": {"mode": "given", "gain": 1.0},
        "prefilter": {"mode": "given", "gain": 1.0}}})
    assert qft_only.circuit is None
    measured = CaseSpec.model_validate({"identify": {"measured": {"files": [{"path": "rig.csv"}]}}})
    assert measured.circuit is None
    for sections, named in (({"optimize": {"parameters": {"pocv_a.pilot_ratio": [1, 5]}}}, "the optimize section"),
                            ({"identify": {"loads_kg": [0]}}, "the identify (on the model"),
                            ({"closed_loop": {"loads_kg": [0], "references_m_s": [0.03]}, "optimize": {}},
                             "the optimize, closed_loop sections simulate")):
        with pytest.raises(ValueError, match=rf"circuit: missing; {re.escape(named)}"):
            CaseSpec.model_validate(sections)


@pytest.mark.parametrize("text, message", [
    ("circuit: {configuration: 1}\nsignal: {kind: csv, path: nothere.csv}\n", "nothere.csv not found"),
    ("identify: {measured: {files: [{path: rig.csv}]}}\n", "identify.measured.files[0].path: "),
])
def test_validate_checks_the_data_files_a_spec_names(tmp_path, text, message):
    spec = tmp_path / "case.yaml"
    spec.write_text(text)
    result = runner.invoke(app, ["validate", str(spec)])
    assert result.exit_code == 2 and message in result.output and "Traceback" not in result.output


def test_signals_during_a_write_are_held_and_end_the_command_after_it():
    import os
    import signal

    import typer

    from hydrosize.cli import _exit_if_signalled, _signals_held

    before = signal.getsignal(signal.SIGTERM)
    with _signals_held() as received:
        os.kill(os.getpid(), signal.SIGTERM)  # without the hold this would end the test run
        assert received == [signal.SIGTERM]
    assert signal.getsignal(signal.SIGTERM) is before
    with pytest.raises(typer.Exit) as stopped:
        _exit_if_signalled(received, "runs/x/optimize.h5")
    assert stopped.value.exit_code == 143
    _exit_if_signalled([], "runs/x/optimize.h5")  # nothing came: nothing happens
